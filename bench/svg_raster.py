"""Rasterise an SVG (ours or another tracer's) to an RGB array, for checks and benchmarks.

Independent of the writer in ``engine.svg``: resvg renders it on a white canvas. With
``crisp=True`` (the default) anti-aliasing is off, so each pixel takes the colour of the
region covering its centre, which is what a label image holds.
"""

from __future__ import annotations

import io

import numpy as np
import resvg_py
from PIL import Image


def rasterize(svg_text: str, width: int, height: int, crisp: bool = True) -> np.ndarray:
    """Render ``svg_text`` into (height, width, 3) uint8 RGB on white."""
    png = resvg_py.svg_to_bytes(
        svg_string=svg_text,
        width=width,
        height=height,
        background="#ffffff",
        skip_system_fonts=True,
        shape_rendering="crisp_edges" if crisp else "geometric_precision",
    )
    rgba = np.asarray(Image.open(io.BytesIO(bytes(png))).convert("RGB"))
    if rgba.shape[:2] != (height, width):
        raise ValueError(f"rendered {rgba.shape[1]}x{rgba.shape[0]}, expected {width}x{height}")
    return rgba


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB between two uint8 images of one shape."""
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def off_segment_distance(rendered: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, the RGB distance of ``rendered`` from the segment between ``a`` and ``b``.

    ``rendered``, ``a``, ``b`` are (..., 3) arrays of one shape (or broadcastable): a pixel
    where two fills meet should be a blend of their two colours, so a distance above a few
    levels is a seam (the background, or a third colour, showing through).
    """
    r = np.asarray(rendered, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    d = np.asarray(b, dtype=np.float64) - a
    denom = np.maximum((d * d).sum(axis=-1), 1e-12)
    t = np.clip(((r - a) * d).sum(axis=-1) / denom, 0.0, 1.0)
    return np.linalg.norm(r - (a + t[..., None] * d), axis=-1)


def seam_error(rendered: np.ndarray, labels: np.ndarray, colours: np.ndarray) -> float:
    """Mean :func:`off_segment_distance` over pixels where two regions meet (RGB levels).

    ``rendered`` (H, W, 3) an anti-aliased rendering at the labels' size, ``labels`` (H, W)
    region ids, ``colours`` (R, 3) their fills. Each pixel beside a horizontal or vertical
    neighbour of another region is scored against the blend of those two regions' colours.
    """
    out = []
    for axis in (0, 1):
        a = labels[:-1, :] if axis == 0 else labels[:, :-1]
        b = labels[1:, :] if axis == 0 else labels[:, 1:]
        ys, xs = np.nonzero(a != b)
        for dy, dx in ((0, 0), (1, 0) if axis == 0 else (0, 1)):
            px = rendered[ys + dy, xs + dx]
            out.append(off_segment_distance(px, colours[a[ys, xs]], colours[b[ys, xs]]))
    d = np.concatenate(out) if out else np.zeros(0)
    return float(d.mean()) if d.size else 0.0
