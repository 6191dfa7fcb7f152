"""Image pixels → machine millimetres, simplification, and the bed check.

Image coordinates: x right, y down, in pixels. Machine coordinates: x right, y away from the
operator (up in a top view), in mm, origin at the bed's front-left corner. The drawing is fitted
into the profile's canvas minus its margins, keeping its aspect ratio, turned a quarter turn when
the profile's orientation asks for it (``auto`` turns it when the image and canvas disagree on
portrait versus landscape).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import InputError


class OffBedError(InputError):
    """A path or move would leave the machine's travel; nothing has been sent."""


@dataclass(frozen=True)
class Placement:
    """Affine map from image px to machine mm: ``xy_mm = offset + scale * R(xy_px)``."""

    scale: float  # mm per px
    rotate: bool  # quarter turn (image x → machine y)
    offset: tuple[float, float]
    image_size: tuple[float, float]  # W, H in px

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) px → (N, 2) mm."""
        p = np.asarray(points, np.float64)
        w, h = self.image_size
        if self.rotate:
            # a quarter turn clockwise (top view): the image's top edge lands on the right
            x, y = h - p[:, 1], w - p[:, 0]
        else:
            x, y = p[:, 0], h - p[:, 1]
        return np.column_stack([self.offset[0] + self.scale * x, self.offset[1] + self.scale * y])


def fit_placement(
    width: float,
    height: float,
    profile,
    scale: float | None = None,
    offset: tuple[float, float] | None = None,
) -> Placement:
    """Place a W×H px drawing on the profile's canvas.

    With ``scale`` (mm/px) and ``offset`` (mm, the drawing's lower-left corner on the bed) given,
    the drawing is placed as asked and may fall off the bed (the bed check refuses it later).
    Otherwise it is centred in the canvas minus margins at the largest scale that fits.
    """
    cx, cy, cw, ch = profile.canvas
    m = profile.margin
    aw, ah = cw - 2 * m, ch - 2 * m
    if profile.orientation == "auto":
        rotate = (width > height) != (aw > ah) and width != height
    elif profile.orientation == "portrait":
        rotate = width > height
    else:
        rotate = height > width
    dw, dh = (height, width) if rotate else (width, height)
    if scale is None:
        scale = min(aw / dw, ah / dh)
    if scale <= 0 or not np.isfinite(scale):
        raise InputError(f"scale must be a positive number of mm per pixel, got {scale!r}")
    if offset is None:
        offset = (cx + m + (aw - scale * dw) / 2, cy + m + (ah - scale * dh) / 2)
    return Placement(
        float(scale),
        bool(rotate),
        (float(offset[0]), float(offset[1])),
        (float(width), float(height)),
    )


def simplify_indices(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the points Douglas–Peucker keeps at ``tolerance`` (same units as points).

    ``points``: (N, D) float, D ≥ 2 (extra columns, e.g. a scaled Z, are simplified too).
    Returns sorted (M,) intp including the first and last point. Written here, not taken from
    ``skimage.measure.approximate_polygon``, because the caller needs the kept indices (to carry
    per-point widths) and more than two dimensions.
    """
    p = np.asarray(points, np.float64)
    n = len(p)
    if n <= 2 or tolerance <= 0:
        return np.arange(n)
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        seg = p[j] - p[i]
        rel = p[i + 1 : j] - p[i]
        L2 = float(seg @ seg)
        if L2 == 0:
            d = np.linalg.norm(rel, axis=1)
        else:
            t = np.clip(rel @ seg / L2, 0, 1)
            d = np.linalg.norm(rel - t[:, None] * seg, axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep)


def enforce_min_segment(points: np.ndarray, min_length: float) -> np.ndarray:
    """Indices of points so that every kept segment is at least ``min_length`` long.

    Walks the polyline and keeps a point only once it is ``min_length`` from the last kept one;
    the last point is always kept (it replaces the last kept point if that one is too close),
    so the path's ends never move. ``points``: (N, D). Returns sorted (M,) intp.
    """
    p = np.asarray(points, np.float64)
    n = len(p)
    if n <= 2 or min_length <= 0:
        return np.arange(n)
    kept = [0]
    last = p[0, :2]
    for i in range(1, n - 1):
        if np.hypot(*(p[i, :2] - last)) >= min_length:
            kept.append(i)
            last = p[i, :2]
    if len(kept) > 1 and np.hypot(*(p[-1, :2] - last)) < min_length:
        kept[-1] = n - 1
    else:
        kept.append(n - 1)
    return np.asarray(kept, np.intp)


def check_on_bed(xy: np.ndarray, profile, what: str = "path") -> None:
    """Raise :class:`OffBedError` if any (N, 2) mm point is outside the bed."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if not len(xy):
        return
    bad = (
        (xy[:, 0] < -1e-9)
        | (xy[:, 1] < -1e-9)
        | (xy[:, 0] > profile.bed_width + 1e-9)
        | (xy[:, 1] > profile.bed_height + 1e-9)
    )
    if bad.any():
        k = int(np.argmax(bad))
        raise OffBedError(
            f"{what} leaves the bed of profile {profile.name!r} "
            f"({profile.bed_width:g} x {profile.bed_height:g} mm) at "
            f"({xy[k, 0]:.2f}, {xy[k, 1]:.2f}) mm; nothing was sent"
        )
