"""The synthetic polar bear the Freehand browser tests draw on, and the page gestures they use
(a Freehand line, a Smooth stroke along an outline, waiting for the hub's answer).

A sky band over a gently waving horizon, three dark rocks on it (their corners end the
horizon's pieces, which a Smooth stroke follows from junction to junction), snow below and a
bear in the snow, clear of the frame: 6 regions at λ 0.5."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from tests.browser_support import TIMEOUT, brush, wait_seq

#: The picture's size (px), its bear (centre and radii of an ellipse, clear of the frame) and
#: its rocks (x0, x1: boxes across the horizon, rows ROCK_Y0 to ROCK_Y1).
W, H = 240, 160
BEAR_X, BEAR_Y, BEAR_RX, BEAR_RY = 132.0, 108.8, 48.0, 22.4
ROCKS = ((50, 58), (100, 108), (140, 152))
ROCK_Y0, ROCK_Y1 = 26, 39


def horizon_y(x: float) -> float:
    """Row (px) where the sky meets the snow in column ``x``: 32 ± 2, a wave 107 px long."""
    return 32.0 + 2.0 * np.sin(x / 17.0)


def bear_top_y(x: float) -> float:
    """Row (px) of the bear's back in column ``x`` (within the bear's width)."""
    return BEAR_Y - BEAR_RY * np.sqrt(1.0 - ((x - BEAR_X) / BEAR_RX) ** 2)


def polar_bear_png() -> bytes:
    """The picture, (H, W) RGB with noise of σ 3 levels (seeded), as PNG: blue-grey sky,
    near-white snow, a cream bear, dark grey rocks."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    bear = ((xx - BEAR_X) / BEAR_RX) ** 2 + ((yy - BEAR_Y) / BEAR_RY) ** 2 <= 1.0
    img = np.empty((H, W, 3))
    img[...] = (226, 230, 236)
    img[yy < horizon_y(xx)] = (92, 112, 142)
    img[bear] = (196, 186, 150)
    for x0, x1 in ROCKS:
        img[(xx >= x0) & (xx < x1) & (yy >= ROCK_Y0) & (yy < ROCK_Y1)] = (70, 72, 78)
    img += np.random.default_rng(3).normal(0.0, 3.0, img.shape)
    buf = io.BytesIO()
    Image.fromarray(np.clip(img.round(), 0, 255).astype(np.uint8)).save(buf, "PNG")
    return buf.getvalue()


def freehand(page, points, radius: int = 6) -> None:
    """A Shift+drag of Add edges (a Freehand line) through image-pixel ``points``."""
    page.evaluate(f"window.brushgraph.radius = {radius}")
    brush(page, points, "a", shift=True)


def settle(page, seq: int) -> dict:
    wait_seq(page, seq)
    page.wait_for_function("window.brushgraph.pending.size === 0", timeout=TIMEOUT)
    return page.evaluate(
        "({toast: window.brushgraph.feedback.at(-1).text, hash: window.brushgraph.live.stateHash})"
    )


#: Eight points along the visible edge passing nearest to image point [x, y] (the way a user
#: traces an outline with Smooth), and that edge's id.
ALONG = """([x, y]) => {
  const b = window.brushgraph, base = b.base, m = b.live;
  let best = -1, dist = Infinity, at = 0;
  for (let k = 0; k < base.nEdges; k++) {
    if (m.visible[k] !== 1) continue;
    for (let p = base.offsets[k]; p < base.offsets[k + 1]; p++) {
      const d = Math.hypot(base.points[2 * p] - x, base.points[2 * p + 1] - y);
      if (d < dist) { dist = d; best = k; at = p; }
    }
  }
  const a = base.offsets[best], n = base.offsets[best + 1] - a, pts = [];
  const lo = Math.max(a, at - 20), hi = Math.min(a + n - 1, at + 20);
  for (let j = 0; j < 8; j++) {
    const p = lo + Math.round((j * (hi - lo)) / 7);
    pts.push([base.points[2 * p], base.points[2 * p + 1]]);
  }
  return {edge: best, dist, points: pts};
}"""


def smooth_along(page, x: float, y: float) -> dict:
    """Smooth the outline through image point (x, y): a drag of the Smooth brush along it."""
    found = page.evaluate(ALONG, [x, y])
    brush(page, found["points"], "o")
    return found
