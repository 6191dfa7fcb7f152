"""What a one-pen copy's tone is measured by: the ink coverage a pixel needs, the coverage
strokes' ink gives, and how far the two are apart seen from a viewing distance.

A pen shows tone only by coverage: seen blurred, a place covered a fraction ``c`` by ink of
luminance ``Yk`` on paper of luminance ``Yp`` reads as ``Yp - c (Yp - Yk)``.
:func:`target_coverage` inverts that for an image, :func:`ink_coverage` rasterises what
strokes cover, :func:`tone_error` compares the two as the eye would from about a metre, and
:func:`drawn_length_mm` is what the pen draws.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage
from skimage.metrics import structural_similarity

from engine.errors import InputError
from engine.painting.strokes import StrokeList

# Rec. 709 luma weights, those of skimage.color.rgb2gray
LUMA = np.array([0.2125, 0.7154, 0.0721])
VIEW_BLUR_MM = 1.0  # Gaussian sigma, mm, of the blur the copy is seen through (about a metre)
VIEW_PX_PER_MM = 4.0  # the samples per mm at which a copy seen so is compared with its photo


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Luma of (..., 3) RGB in 0-255 as float64 in 0..1 (skimage's ``rgb2gray`` weights)."""
    return np.asarray(rgb, np.float64) @ LUMA / 255.0


def target_coverage(image: np.ndarray, pen_colour=(0, 0, 0), paper=(255, 255, 255)) -> np.ndarray:
    """(H, W) float64 in 0..1: the share of each pixel the pen must cover so that, seen
    blurred, ink of ``pen_colour`` on ``paper`` has the image's luminance there."""
    yp = float(luminance(paper))
    yk = float(luminance(pen_colour))
    if yp - yk < 0.02:
        raise InputError(
            f"pen colour {tuple(pen_colour)} is not darker than the paper {tuple(paper)}: "
            "hatching needs ink darker than its paper"
        )
    return np.clip((yp - luminance(image)) / (yp - yk), 0.0, 1.0)


def ink_coverage(strokes: StrokeList, supersample: int | None = None) -> np.ndarray:
    """(H, W) float64 in 0..1: the share of each pixel the strokes' ink covers (round-capped
    lines of their widths, drawn ``supersample`` times finer and averaged; None: the
    :func:`ink_supersample` of the widest stroke)."""
    if supersample is None:
        supersample = ink_supersample(max((float(s.widths.max()) for s in strokes), default=1.0))
    k = supersample
    canvas = Image.new("L", (strokes.width * k, strokes.height * k), 0)
    draw = ImageDraw.Draw(canvas)
    for s in strokes:
        width = max(int(round(float(s.widths.max()) * k)), 1)
        # PIL's pixel (i, j) is centred on (j, i): ours on (j + 0.5, i + 0.5)
        pts = [tuple(p) for p in (s.points * k - 0.5).tolist()]
        if len(pts) > 1:
            draw.line(pts, fill=255, width=width, joint="curve")
        # PIL fills the pixels of an ellipse's box edge to edge: a box half a pixel inside the
        # disc on each side fills its area
        r = width / 2 - 0.5
        for x, y in (pts[0], pts[-1]):
            draw.ellipse([x - r, y - r, x + r, y + r], fill=255)
    small = canvas.resize((strokes.width, strokes.height), Image.Resampling.BOX)
    return np.asarray(small, np.float64) / 255.0


def ink_supersample(width_px: float) -> int:
    """The supersampling, at most 16, at which PIL's whole-pixel line width comes closest (by
    share) to ``width_px`` among those drawing it at least 8 px wide (its round caps need as
    much): a 0.89 px pen drawn 4 times finer is 4 px, 12 % too wide; 9 times, 8 px, 0.2 %."""
    lo = min(max(math.ceil(8.0 / width_px - 1e-9), 1), 16)
    return min(
        range(lo, min(lo + 8, 16) + 1),
        key=lambda k: abs(round(width_px * k) - width_px * k) / width_px / k,
    )


def tone_error(strokes: StrokeList, coverage: np.ndarray, mm_per_px: float) -> tuple[float, float]:
    """How far the strokes' ink is from ``coverage`` (H, W) in 0..1 as the copy is seen from
    about a metre: both blurred by a Gaussian of ``VIEW_BLUR_MM``, sampled at ``VIEW_PX_PER_MM``
    (so that SSIM's 7-sample window spans the same paper at any image scale) and compared as
    the light they leave (1 - coverage): the root mean square difference and one minus their
    structural similarity (SSIM, data range 1), each 0 for a perfect copy."""
    sigma = VIEW_BLUR_MM / mm_per_px
    h, w = coverage.shape
    scale = VIEW_PX_PER_MM * mm_per_px
    size = (max(int(round(w * scale)), 7), max(int(round(h * scale)), 7))
    seen = []
    for c in (ink_coverage(strokes), coverage):
        blurred = ndimage.gaussian_filter(c, sigma, mode="nearest").astype(np.float32)
        seen.append(1.0 - cv2.resize(blurred, size, interpolation=cv2.INTER_LINEAR).astype(float))
    ssim = structural_similarity(seen[0], seen[1], data_range=1.0)
    return float(np.sqrt(np.mean((seen[0] - seen[1]) ** 2))), 1.0 - float(ssim)


def drawn_length_mm(strokes: StrokeList, mm_per_px: float) -> float:
    """The pen-down length of ``strokes``' centre lines, mm, at ``mm_per_px``."""
    px = sum(float(np.hypot(*np.diff(s.points, axis=0).T).sum()) for s in strokes)
    return px * mm_per_px
