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
