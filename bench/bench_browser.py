"""The browser editor's speed, measured in the real page (headless Chromium through Playwright)
against a real hub on loopback, on skimage's coffee at a 1024-px working size:

    .venv/bin/python -m bench.bench_browser [--side 1024] [--repeat 15]

1. λ preview: one slider ``input`` event handled and the frame drawn (the local threshold, the
   Path2D of the visible edges as fitted curves, the canvas repaint, rasterized: a 1-px
   ``getImageData`` read waits for it), timed in the page with ``performance.now()`` over a
   sweep of λ values. Target: <= 16 ms per frame.
2. Release to server-confirmed repaint: from the intent leaving the page (what a pointer or
   slider release does) to the end of the first canvas repaint after the hub's broadcast of
   that event arrived, for λ and for each brush (Add edges, Remove edges, Smooth) on edges
   picked from the document itself. Target: <= 50 ms median. ``server`` is the hub's own
   ``timing.server_ms`` (receipt to broadcast, the engine's apply and the durable append in it).
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import sys
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from tests.browser_support import ARGS, CHROMIUM  # noqa: E402
from tests.hub_support import hub_process  # noqa: E402

# Wraps the view's draw and the channel's message handler to time, in the page, from an
# intent sent to the first repaint after its broadcast arrived.
INSTRUMENT = """() => {
  const b = window.brushgraph, v = b.view;
  const draw = v.draw.bind(v);
  v.draw = () => { draw(); v.lastDrawAt = performance.now(); };
  const on = b.channel.onMessage;
  b.arrived = new Map();
  b.channel.onMessage = (m) => {
    const t = performance.now();
    if (m.type === 'event' && m.event) b.arrived.set(m.event.event_id, [t, m.timing]);
    on(m);
  };
  b.confirmed = (id, t0) => new Promise((resolve) => {
    const check = () => {
      const got = b.arrived.get(id);
      if (got && v.lastDrawAt >= got[0] && !v.dirty) {
        const server = got[1] ? got[1].server_ms : null;
        resolve({total: v.lastDrawAt - t0, arrived: got[0] - t0, server});
      } else requestAnimationFrame(check);
    };
    requestAnimationFrame(check);
  });
}"""

PREVIEW = """(values) => {
  const b = window.brushgraph, v = b.view, el = document.getElementById('lambda');
  const out = {frame: [], handler: [], draw: []};
  for (const lam of values) {
    const t0 = performance.now();
    el.value = String(lam);
    el.dispatchEvent(new Event('input'));
    const t1 = performance.now();
    v.draw();
    v.ctx.getImageData(0, 0, 1, 1); // waits for the rasterizer: the frame as shown
    const t2 = performance.now();
    out.frame.push(t2 - t0);
    out.handler.push(t1 - t0);
    out.draw.push(t2 - t1);
  }
  return out;
}"""

SEND = """async ([type, payload]) => {
  const b = window.brushgraph;
  const t0 = performance.now();
  const id = b.sendEvent(type, payload);
  return await b.confirmed(id, t0);
}"""

# Strokes along edges of the document: hidden ones just below λ (Add edges), visible ones
# (Remove edges, Smooth); `i` picks the i-th candidate, spread over the picture.
STROKE = """([kind, i]) => {
  const b = window.brushgraph, base = b.base, m = b.live, lam = m.lambda;
  const ok = [];
  for (let k = 0; k < base.nEdges; k++) {
    const n = base.offsets[k + 1] - base.offsets[k];
    if (n < 12 || !Number.isFinite(base.strength[k])) continue;
    const vis = m.visible[k] === 1;
    if (kind === 'split' ? (!vis && base.strength[k] > lam * 0.5) : vis) ok.push(k);
  }
  const k = ok[Math.floor((i * 7919) % ok.length)];
  const a = base.offsets[k], n = base.offsets[k + 1] - a, pts = [];
  for (let j = 0; j < 8; j++) {
    const p = a + Math.round((j * (n - 1)) / 7);
    pts.push([base.points[2 * p], base.points[2 * p + 1]]);
  }
  return pts;
}"""


def coffee_png(side: int) -> bytes:
    import skimage.data  # noqa: PLC0415

    img = Image.fromarray(skimage.data.coffee())  # 600 x 400: scaled up to `side`
    w, h = img.size
    s = side / max(w, h)
    img = img.resize((round(w * s), round(h * s)), Image.LANCZOS)
    buf = io.BytesIO()
    img.save(buf, "PNG")
    return buf.getvalue()


def stats(values) -> str:
    a = np.asarray(values, dtype=float)
    return f"median {np.median(a):6.1f} ms  p90 {np.percentile(a, 90):6.1f} ms  (n={a.size})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--side", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    import tempfile  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        db = f"sqlite:///{Path(tmp) / 'hub.db'}"
        with hub_process(db, Path(tmp) / "cache", poll=2.0) as (_, url):
            run(url, args)
    return 0


def run(url: str, args) -> None:
    from playwright.sync_api import sync_playwright  # noqa: PLC0415

    if True:
        req = urllib.request.Request(
            f"{url}/api/documents?max_side={args.side}&title=coffee",
            data=coffee_png(args.side),
            method="POST",
        )
        with urllib.request.urlopen(req, timeout=300) as r:
            doc = json.loads(r.read())
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            ctx = browser.new_context(viewport={"width": 1400, "height": 900})
            ctx.add_init_script("localStorage.setItem('bg:intro-seen', '1')")
            page = ctx.new_page()
            page.goto(f"{url}/#doc={doc['doc_id']}&token={doc['edit_token']}&name=bench")
            page.wait_for_selector("body[data-ready='1']", timeout=120_000)
            page.evaluate(INSTRUMENT)
            n_edges = page.evaluate("window.brushgraph.base.nEdges")
            print(f"coffee {doc['width']}x{doc['height']}, {n_edges} edges")

            sweep = [round(0.05 + 0.9 * i / 59, 4) for i in range(60)]
            page.evaluate(PREVIEW, sweep[:5])  # warm up
            frames = page.evaluate(PREVIEW, sweep)
            print(f"λ preview, one input event + repaint:  {stats(frames['frame'])}")
            print(f"  the input handler (threshold, path):  {stats(frames['handler'])}")
            print(f"  the repaint, rasterized:              {stats(frames['draw'])}")
            page.evaluate("document.getElementById('lambda').dispatchEvent(new Event('input'))")

            rows = {}
            lam = [0.3, 0.5] * (args.repeat // 2 + 1)
            rows["λ (threshold.set)"] = [
                page.evaluate(SEND, ["threshold.set", {"lambda": x}]) for x in lam[: args.repeat]
            ]
            for kind, type_, name in [
                ("split", "split.stroke", "Add edges"),
                ("merge", "merge.stroke", "Remove edges"),
                ("smooth", "smooth.stroke", "Smooth"),
            ]:
                got = []
                for i in range(args.repeat):
                    pts = page.evaluate(STROKE, [kind, i])
                    payload = {"points": pts, "radius": 4}
                    if type_ == "split.stroke":
                        payload["shift"] = False
                    got.append(page.evaluate(SEND, [type_, payload]))
                rows[name] = got
            print("release -> server-confirmed repaint (total; the hub's server_ms within it):")
            for name, got in rows.items():
                total = [g["total"] for g in got]
                server_ms = [g["server"] for g in got if g["server"] is not None]
                srv = statistics.median(server_ms) if server_ms else float("nan")
                arrived = statistics.median(g["arrived"] for g in got)
                print(
                    f"  {name:18s} {stats(total)}  broadcast in {arrived:6.1f} ms,"
                    f" server {srv:6.1f} ms"
                )
            browser.close()


if __name__ == "__main__":
    raise SystemExit(main())
