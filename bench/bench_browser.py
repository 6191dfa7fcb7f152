"""The browser editor's speed, measured in the real page (headless Chromium through Playwright)
against a real hub on loopback, on skimage's coffee at a 1024-px working size:

    .venv/bin/python -m bench.bench_browser [--side 1024] [--repeat 15] [--web-dir DIR]

1. λ preview: one slider ``input`` event handled and the frame drawn (the local threshold, the
   Path2D of the visible edges as fitted curves, the canvas repaint, rasterized: a 1-px
   ``getImageData`` read waits for it), timed in the page with ``performance.now()`` over a
   sweep of λ values. Target: <= 16 ms per frame.
2. Release to server-confirmed repaint: from the intent leaving the page (what a pointer or
   slider release does) to the end of the first canvas repaint after the hub's broadcast of
   that event arrived, for λ and for each brush (Add edges, Remove edges, Smooth) on edges
   picked from the document itself. Target: <= 50 ms median. ``server`` is the hub's own
   ``timing.server_ms`` (receipt to broadcast, the engine's apply and the durable append in it).

Wall times on a loaded machine are mostly waiting for a core, so each row also gives the CPU
time spent per frame or per event by the browser's processes (all of Chromium's: renderer,
GPU, browser) and by the hub process (``psutil``), and the page's own work measured inside it
(``page``: the message handler plus the repaint after it). ``--web-dir`` serves another copy of
``clients/web`` to the page (``git archive REV clients/web | tar -x -C DIR``), to compare.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import urllib.request
from pathlib import Path

import numpy as np
import psutil
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.chromium import ARGS, CHROMIUM  # noqa: E402
from bench.hub_servers import hub_process  # noqa: E402

# Wraps the view's draw and the channel's message handler to time, in the page, from an
# intent sent to the first repaint after its broadcast arrived.
INSTRUMENT = """() => {
  const b = window.brushgraph, v = b.view;
  const draw = v.draw.bind(v);
  v.draw = () => {
    const t = performance.now();
    draw();
    v.lastDrawAt = performance.now();
    v.lastDrawMs = v.lastDrawAt - t;
  };
  const on = b.channel.onMessage;
  b.arrived = new Map();
  b.channel.onMessage = (m) => {
    const t = performance.now();
    const before = b.live.stateHash;
    on(m);
    if (m.type === 'event' && m.event) {
      const changed = m.event.state_hash !== before;
      b.arrived.set(m.event.event_id, [t, m.timing, performance.now() - t, changed]);
    }
  };
  b.confirmed = (id, t0) => new Promise((resolve) => {
    const check = () => {
      const got = b.arrived.get(id);
      if (got && v.lastDrawAt >= got[0] && !v.dirty) {
        const server = got[1] ? got[1].server_ms : null;
        const page = got[2] + v.lastDrawMs;
        resolve({total: v.lastDrawAt - t0, arrived: got[0] - t0, server, page, changed: got[3]});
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

# Strokes along edges of the document: hidden ones just below λ whose both ends meet visible
# edges, so that showing them closes a region (Add edges), visible ones (Remove edges,
# Smooth); `i` picks the i-th candidate, spread over the picture.
STROKE = """([kind, i]) => {
  const b = window.brushgraph, base = b.base, m = b.live, lam = m.lambda;
  const end = (k, last) => {
    const p = last ? base.offsets[k + 1] - 1 : base.offsets[k];
    return base.points[2 * p] + ',' + base.points[2 * p + 1];
  };
  const shown = new Set();
  for (let k = 0; k < base.nEdges; k++) {
    if (m.visible[k] === 1) { shown.add(end(k, false)); shown.add(end(k, true)); }
  }
  const ok = [];
  for (let k = 0; k < base.nEdges; k++) {
    const n = base.offsets[k + 1] - base.offsets[k];
    if (n < 12 || !Number.isFinite(base.strength[k])) continue;
    const vis = m.visible[k] === 1;
    const closes = shown.has(end(k, false)) && shown.has(end(k, true));
    if (kind === 'split' ? (!vis && closes && base.strength[k] > lam * 0.5) : vis) ok.push(k);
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
    import skimage.data

    img = Image.fromarray(skimage.data.coffee())  # 600 x 400: scaled up to `side`
    w, h = img.size
    s = side / max(w, h)
    img = img.resize((round(w * s), round(h * s)), Image.LANCZOS)
    buf = io.BytesIO()
    img.save(buf, "PNG")
    return buf.getvalue()


def med(values) -> float:
    return float(np.median(np.asarray(values, dtype=float))) if len(values) else float("nan")


def p90(values) -> float:
    return (
        float(np.percentile(np.asarray(values, dtype=float), 90)) if len(values) else float("nan")
    )


class CpuClock:
    """CPU seconds (user + system) used so far by Chromium's processes and by the hub."""

    def __init__(self, hub_pid: int):
        self.hub = psutil.Process(hub_pid)

    @staticmethod
    def _seconds(p: psutil.Process) -> float:
        try:
            t = p.cpu_times()
            return t.user + t.system + t.children_user + t.children_system
        except psutil.NoSuchProcess:
            return 0.0

    def read(self) -> tuple[float, float]:
        me = psutil.Process()
        chromium = [p for p in me.children(recursive=True) if "chrom" in p.name().lower()]
        return sum(self._seconds(p) for p in chromium), self._seconds(self.hub)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--side", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--web-dir", type=Path, default=None, help="serve this clients/web instead")
    args = ap.parse_args()
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        db = f"sqlite:///{Path(tmp) / 'hub.db'}"
        with hub_process(db, Path(tmp) / "cache", poll=2.0) as (proc, url):
            run(url, CpuClock(proc.pid), args)
    return 0


def serve_web_dir(page, web_dir: Path) -> None:
    """Answer the page's requests for the client's scripts and style sheet from ``web_dir``
    (the page itself still comes from the hub: a page fulfilled here would count as a public
    one, which Chromium then refuses a websocket to loopback)."""
    types = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}

    def handle(route):
        path = route.request.url.split("://", 1)[1].split("/", 1)[1].split("#")[0].split("?")[0]
        f = web_dir / (path or "index.html")
        if "/" in path or not f.is_file() or route.request.resource_type == "document":
            return route.continue_()
        route.fulfill(
            status=200, body=f.read_bytes(), content_type=types.get(f.suffix, "text/plain")
        )

    page.route("**/*", handle)


def timed(clock: CpuClock, n: int, work):
    """``work()``'s result and the CPU ms per item (browser, hub) it cost over ``n`` items."""
    b0, h0 = clock.read()
    out = work()
    b1, h1 = clock.read()
    return out, 1000 * (b1 - b0) / n, 1000 * (h1 - h0) / n


def run(url: str, clock: CpuClock, args) -> None:
    from playwright.sync_api import sync_playwright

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
        if args.web_dir:
            serve_web_dir(page, args.web_dir)
        page.goto(f"{url}/#doc={doc['doc_id']}&token={doc['edit_token']}&name=bench")
        page.wait_for_selector("body[data-ready='1']", timeout=120_000)
        # the Detail slider previews once its scale is here (a client before it has none)
        page.wait_for_function("document.body.dataset.scale !== '0'", timeout=120_000)
        page.evaluate(INSTRUMENT)
        n_edges = page.evaluate("window.brushgraph.base.nEdges")
        load = ", ".join(f"{x:.1f}" for x in psutil.getloadavg())
        print(f"coffee {doc['width']}x{doc['height']}, {n_edges} edges; load average {load}")
        print(f"client: {args.web_dir or 'clients/web'}")

        sweep = [round(0.05 + 0.9 * i / 59, 4) for i in range(60)]
        page.evaluate(PREVIEW, sweep[:5])  # warm up
        frames, b_ms, _ = timed(clock, len(sweep), lambda: page.evaluate(PREVIEW, sweep))
        page.evaluate("document.getElementById('lambda').dispatchEvent(new Event('input'))")
        preview = {
            "frame": frames["frame"],
            "page": [h + d for h, d in zip(frames["handler"], frames["draw"], strict=True)],
            "browser_cpu": b_ms,
            "hub_cpu": float("nan"),
        }

        def send_all(items):
            return [page.evaluate(SEND, item) for item in items]

        rows = {}
        lam = [0.3, 0.5] * (args.repeat // 2 + 1)
        intents = [["threshold.set", {"lambda": x}] for x in lam[: args.repeat]]
        rows["λ (threshold.set)"] = timed(clock, len(intents), lambda: send_all(intents))
        for kind, type_, name in [
            ("split", "split.stroke", "Add edges"),
            ("merge", "merge.stroke", "Remove edges"),
            ("smooth", "smooth.stroke", "Smooth"),
        ]:
            intents = []
            for i in range(args.repeat):
                payload = {"points": page.evaluate(STROKE, [kind, i]), "radius": 4}
                if type_ == "split.stroke":
                    payload["shift"] = False
                intents.append([type_, payload])
            rows[name] = timed(clock, len(intents), lambda intents=intents: send_all(intents))
        browser.close()
    print_table(preview, rows, frames)


def print_table(preview: dict, rows: dict, frames: dict) -> None:
    head = (
        f"{'':38s} {'median':>8s} {'p90':>8s} {'target':>8s} {'page':>8s} {'arrived':>8s}"
        f" {'server':>8s} {'CPU browser':>12s} {'CPU hub':>8s}"
    )
    print(head)
    print("-" * len(head))

    def line(name, wall, target, page, arrived, server, b_cpu, h_cpu):
        cells = [f"{med(wall):6.1f}ms", f"{p90(wall):6.1f}ms", target, f"{med(page):6.1f}ms"]
        cells += [f"{arrived:6.1f}ms" if arrived == arrived else "", server, f"{b_cpu:9.1f}ms"]
        cells.append(f"{h_cpu:6.1f}ms" if h_cpu == h_cpu else "")
        widths = [8] * 6 + [12, 8]
        print(f"{name:38s} " + " ".join(f"{c:>{w}s}" for c, w in zip(cells, widths, strict=True)))

    line(
        "λ preview: input + frame rasterized",
        preview["frame"],
        "<= 16ms",
        preview["page"],
        float("nan"),
        "",
        preview["browser_cpu"],
        float("nan"),
    )
    print(
        f"{'  of which: input handler':38s} {med(frames['handler']):6.1f}ms"
        f" {p90(frames['handler']):6.1f}ms"
    )
    print(f"{'  of which: repaint':38s} {med(frames['draw']):6.1f}ms {p90(frames['draw']):6.1f}ms")
    for name, (got, b_cpu, h_cpu) in rows.items():
        server_ms = [g["server"] for g in got if g["server"] is not None]
        line(
            f"release -> confirmed repaint: {name}",
            [g["total"] for g in got],
            "<= 50ms",
            [g["page"] for g in got],
            med([g["arrived"] for g in got]),
            f"{med(server_ms):6.1f}ms" if server_ms else "",
            b_cpu,
            h_cpu,
        )
    for name, (got, _, _) in rows.items():
        changed = sum(bool(g.get("changed")) for g in got)
        print(f"{name}: {changed} of {len(got)} events changed the drawing")
    print(
        "median/p90: wall time. page: the page's own work (handler + repaint). arrived: intent"
        " sent -> broadcast handled. server: the hub's timing.server_ms. CPU: CPU time per"
        " frame / per event of all Chromium processes and of the hub process."
    )


if __name__ == "__main__":
    raise SystemExit(main())
