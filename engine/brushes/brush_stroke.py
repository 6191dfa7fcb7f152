"""The editing brushes' stroke: payload validation, dense resampling and the stroke map M.

A :class:`BrushStroke` is a user's gesture (unlike a painting's
:class:`engine.painting.strokes.Stroke`, a drawn mark with widths and a colour): a polyline in
area coordinates (pixel (i, j) covers x ∈ [j, j+1], y ∈ [i, i+1]) with a brush radius in
pixels. The *stroke map* M (seed 000, Cut) is the distance transform of a binary image of the
stroke; here it lives on the pixel-corner grid, where contour-graph points are, and only in
the window the brush can reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from engine.errors import InputError
from engine.limits import MAX_POINTS, MAX_RADIUS, MIN_RADIUS

__all__ = ["MAX_POINTS", "MAX_RADIUS", "MIN_RADIUS", "BrushStroke", "parse_stroke", "stroke_map"]

#: OpenCV's drawing functions take integer coordinates, read as fixed point with ``shift``
#: fractional bits: points are passed as multiples of 1/SUBPIXEL px to keep their sub-pixel
#: position.
SUBPIXEL_BITS = 4
SUBPIXEL = 1 << SUBPIXEL_BITS


@dataclass(frozen=True, eq=False)
class BrushStroke:
    """A validated stroke: points (n, 2) float64 (x, y) area coordinates, radius in px."""

    points: np.ndarray
    radius: float
    shift: bool = False
    mode: str = "snap"


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise InputError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def parse_stroke(payload: dict, kind: str, shape: tuple[int, int]) -> BrushStroke:
    """Validate a brush payload for an (H, W) image; raises InputError naming the field.

    Points may lie a little outside the image (a brush is wider than its centre line); they
    are clamped to the frame, but a stroke entirely off the image is refused.
    """
    if not isinstance(payload, dict):
        raise InputError(f"{kind}: payload must be an object")
    pts = payload.get("points")
    if not isinstance(pts, (list, tuple)) or not 1 <= len(pts) <= MAX_POINTS:
        raise InputError(f"{kind}: 'points' must be a list of 1..{MAX_POINTS} [x, y] pairs")
    arr = np.empty((len(pts), 2), dtype=np.float64)
    for i, p in enumerate(pts):
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise InputError(f"{kind}: 'points[{i}]' must be an [x, y] pair")
        arr[i, 0] = _number(p[0], f"{kind}: 'points[{i}][0]'")
        arr[i, 1] = _number(p[1], f"{kind}: 'points[{i}][1]'")
    radius = _number(payload.get("radius"), f"{kind}: 'radius'")
    if not MIN_RADIUS <= radius <= MAX_RADIUS:
        raise InputError(f"{kind}: 'radius' must be in {MIN_RADIUS}..{MAX_RADIUS} px, got {radius}")
    shift = payload.get("shift", False)
    if not isinstance(shift, bool):
        raise InputError(f"{kind}: 'shift' must be true or false, got {shift!r}")
    mode = payload.get("mode", "snap")
    if mode not in ("snap", "manual"):
        raise InputError(f"{kind}: 'mode' must be 'snap' or 'manual', got {mode!r}")
    h, w = shape
    off = (arr[:, 0] < -radius) | (arr[:, 0] > w + radius)
    off |= (arr[:, 1] < -radius) | (arr[:, 1] > h + radius)
    if off.all():
        raise InputError(f"{kind}: 'points' lie entirely outside the {w}x{h} image")
    arr[:, 0] = np.clip(arr[:, 0], 0, w)
    arr[:, 1] = np.clip(arr[:, 1], 0, h)
    return BrushStroke(points=arr, radius=radius, shift=shift, mode=mode)


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polyline (n, 2) every ``spacing`` px of arc length, ends included."""
    if points.shape[0] == 1:
        return points.copy()
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    total = s[-1]
    if total == 0:
        return points[:1].copy()
    n = max(int(np.ceil(total / spacing)), 1)
    t = np.linspace(0.0, total, n + 1)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


@dataclass(frozen=True, eq=False)
class StrokeMap:
    """Distances to a stroke on the corner grid of a window.

    ``dist`` (h, w) float32 is M at corners x0 .. x0 + w - 1, y0 .. y0 + h - 1; ``samples``
    (n, 2) are dense stroke points for exact distances outside the window.
    """

    x0: int
    y0: int
    dist: np.ndarray
    samples: np.ndarray
    _tree: cKDTree

    def at(self, corners: np.ndarray) -> np.ndarray:
        """M at integer corners (n, 2) (x, y): from the window, exact elsewhere."""
        corners = np.asarray(corners)
        out = np.empty(corners.shape[0], dtype=np.float64)
        hh, ww = self.dist.shape
        cx = corners[:, 0] - self.x0
        cy = corners[:, 1] - self.y0
        inside = (cx >= 0) & (cy >= 0) & (cx < ww) & (cy < hh)
        out[inside] = self.dist[cy[inside], cx[inside]]
        if (~inside).any():
            out[~inside], _ = self._tree.query(corners[~inside])
        return out


def stroke_map(points: np.ndarray, shape: tuple[int, int], reach: float) -> StrokeMap:
    """M within ``reach`` px of the stroke polyline (n, 2), on the corner grid of (H, W)."""
    h, w = shape
    x0 = max(int(np.floor(points[:, 0].min() - reach)) - 1, 0)
    y0 = max(int(np.floor(points[:, 1].min() - reach)) - 1, 0)
    x1 = min(int(np.ceil(points[:, 0].max() + reach)) + 2, w + 1)
    y1 = min(int(np.ceil(points[:, 1].max() + reach)) + 2, h + 1)
    mark = np.ones((y1 - y0, x1 - x0), dtype=np.uint8)
    local = np.rint((points - np.array([x0, y0])) * SUBPIXEL).astype(np.int32)
    if local.shape[0] == 1:
        cx, cy = np.rint(points[0] - np.array([x0, y0])).astype(int)
        mark[min(max(cy, 0), mark.shape[0] - 1), min(max(cx, 0), mark.shape[1] - 1)] = 0
    else:
        cv2.polylines(mark, [local.reshape(-1, 1, 2)], False, 0, thickness=1, shift=SUBPIXEL_BITS)
    dist = cv2.distanceTransform(mark, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    samples = resample(points, 0.5)
    return StrokeMap(x0=x0, y0=y0, dist=dist, samples=samples, _tree=cKDTree(samples))
