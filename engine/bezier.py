"""Piecewise cubic Bézier fitting of many polylines at once, within a distance tolerance.

Schneider's algorithm (Graphics Gems, 1990): each span is fitted with one cubic by least
squares with end tangents estimated from the data, so neighbouring cubics share their tangent
and join smoothly; a span whose points stray more than ``tolerance`` from the curve is split
at its worst point. Spans of two points are straight lines. Compiled by numba, one polyline
after another (a vectorised numpy form, every span of every polyline per round, took ≈ 0.3 s
for the 20 k segments of a fine 1024 px map; this ≈ 0.02 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

TANGENT_REACH = 3  # points on each side used to estimate a tangent


@dataclass(frozen=True)
class Fit:
    """Fitted segments of C polylines.

    Attributes
    ----------
    seg_offsets : (C + 1,) int64; polyline c's segments are rows seg_offsets[c]:seg_offsets[c+1].
    ctrl : (S, 4, 2) float64 control points P0..P3 (a line has P1 = P0 and P2 = P3).
    is_line : (S,) bool.
    """

    seg_offsets: np.ndarray
    ctrl: np.ndarray
    is_line: np.ndarray


@njit(cache=True)
def _tangent(pts, c0, m, closed, j):  # pragma: no cover - compiled
    """Unit forward tangent at point j of the polyline pts[c0 : c0 + m], from nearby points."""
    k = TANGENT_REACH
    if closed:
        ring = max(m - 1, 1)
        fwd = (j + k) % ring
        back = (j - k) % ring
    else:
        fwd = min(j + k, m - 1)
        back = max(j - k, 0)
    tx = pts[c0 + fwd, 0] - pts[c0 + back, 0]
    ty = pts[c0 + fwd, 1] - pts[c0 + back, 1]
    norm = max(np.hypot(tx, ty), 1e-12)
    return tx / norm, ty / norm


@njit(cache=True)
def _fit_span(pts, cum, c0, m, closed, s, e, tol2, out):  # pragma: no cover - compiled
    """Fit one cubic to points s..e (inclusive) by least squares with fixed end tangents.

    Writes P0..P3 into ``out`` (4, 2); returns -1 when every point lies within the
    tolerance (or no inner point is the worst), else the inner point where it strays most.
    """
    x0, y0 = pts[s, 0], pts[s, 1]
    x3, y3 = pts[e, 0], pts[e, 1]
    t1x, t1y = _tangent(pts, c0, m, closed, s - c0)
    t2x, t2y = _tangent(pts, c0, m, closed, e - c0)
    t2x, t2y = -t2x, -t2y
    total = max(cum[e] - cum[s], 1e-12)
    c00 = c01 = c11 = r0 = r1 = 0.0
    for i in range(s, e + 1):
        u = (cum[i] - cum[s]) / total
        mu = 1.0 - u
        b0, b1, b2, b3 = mu * mu * mu, 3.0 * u * mu * mu, 3.0 * u * u * mu, u * u * u
        a1x, a1y = t1x * b1, t1y * b1
        a2x, a2y = t2x * b2, t2y * b2
        tx = pts[i, 0] - (x0 * (b0 + b1) + x3 * (b2 + b3))
        ty = pts[i, 1] - (y0 * (b0 + b1) + y3 * (b2 + b3))
        c00 += a1x * a1x + a1y * a1y
        c01 += a1x * a2x + a1y * a2y
        c11 += a2x * a2x + a2y * a2y
        r0 += a1x * tx + a1y * ty
        r1 += a2x * tx + a2y * ty
    det = c00 * c11 - c01 * c01
    chord = np.hypot(x3 - x0, y3 - y0)
    alpha1 = alpha2 = 0.0
    safe = abs(det) > 1e-12
    if safe:
        alpha1 = (r0 * c11 - r1 * c01) / det
        alpha2 = (c00 * r1 - c01 * r0) / det
    # Schneider's fallback when the solve degenerates or points the handles backwards
    if not safe or alpha1 < 1e-6 * chord or alpha2 < 1e-6 * chord:
        alpha1 = alpha2 = chord / 3.0
    x1, y1 = x0 + t1x * alpha1, y0 + t1y * alpha1
    x2, y2 = x3 + t2x * alpha2, y3 + t2y * alpha2
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = x0, y0, x1, y1
    out[2, 0], out[2, 1], out[3, 0], out[3, 1] = x2, y2, x3, y3
    worst = -1.0
    split = -1
    for i in range(s, e + 1):
        u = (cum[i] - cum[s]) / total
        mu = 1.0 - u
        b0, b1, b2, b3 = mu * mu * mu, 3.0 * u * mu * mu, 3.0 * u * u * mu, u * u * u
        dx = x0 * b0 + x1 * b1 + x2 * b2 + x3 * b3 - pts[i, 0]
        dy = y0 * b0 + y1 * b1 + y2 * b2 + y3 * b3 - pts[i, 1]
        err = dx * dx + dy * dy
        # the split is the first inner point of largest error (as numpy's argmax would)
        if err > worst:
            worst = err
            split = i if s < i < e else -1
        elif err == worst and split < 0 and s < i < e:
            split = i
    return -1 if worst <= tol2 else split


@njit(cache=True)
def _fit(pts, offsets, closed, straight, tol2):  # pragma: no cover - compiled
    n_pts = pts.shape[0]
    n_chains = offsets.shape[0] - 1
    # chord length along each polyline (one running sum, as it always was: same rounding)
    cum = np.zeros(n_pts)
    at = 0.0
    c = 0
    for i in range(1, n_pts):
        while c < n_chains and offsets[c + 1] <= i:
            c += 1
        if i != offsets[c]:
            at += np.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
        cum[i] = at
    ctrl = np.empty((max(n_pts, 1), 4, 2))
    is_line = np.zeros(max(n_pts, 1), np.bool_)
    seg_offsets = np.zeros(n_chains + 1, np.int64)
    stack = np.empty((max(n_pts, 2), 2), np.int64)
    k = 0
    for c in range(n_chains):
        first, last = offsets[c], offsets[c + 1] - 1
        m = last - first + 1
        top = 0
        if straight[c]:
            for i in range(last - 1, first - 1, -1):
                stack[top, 0], stack[top, 1] = i, i + 1
                top += 1
        elif closed[c] and m >= 4:
            mid = first + m // 2
            stack[0, 0], stack[0, 1] = mid, last
            stack[1, 0], stack[1, 1] = first, mid
            top = 2
        elif last > first:
            stack[0, 0], stack[0, 1] = first, last
            top = 1
        # depth first, left half first: segments come out in chain order
        while top > 0:
            top -= 1
            s, e = stack[top, 0], stack[top, 1]
            if e - s <= 1:
                ctrl[k, 0, 0], ctrl[k, 0, 1] = pts[s, 0], pts[s, 1]
                ctrl[k, 1, 0], ctrl[k, 1, 1] = pts[s, 0], pts[s, 1]
                ctrl[k, 2, 0], ctrl[k, 2, 1] = pts[e, 0], pts[e, 1]
                ctrl[k, 3, 0], ctrl[k, 3, 1] = pts[e, 0], pts[e, 1]
                is_line[k] = True
                k += 1
                continue
            split = _fit_span(pts, cum, first, m, closed[c], s, e, tol2, ctrl[k])
            if split < 0:
                is_line[k] = False
                k += 1
            else:
                stack[top, 0], stack[top, 1] = split, e
                stack[top + 1, 0], stack[top + 1, 1] = s, split
                top += 2
        seg_offsets[c + 1] = k
    return seg_offsets, ctrl[:k].copy(), is_line[:k].copy()


def fit_polylines(
    pts: np.ndarray,
    offsets: np.ndarray,
    closed: np.ndarray,
    tolerance: float = 0.75,
    straight: np.ndarray | None = None,
) -> Fit:
    """Fit cubic Béziers to the polylines ``pts[offsets[c]:offsets[c+1]]``.

    ``pts`` is (P, 2) float64; a closed polyline repeats its first point last (``closed[c]``).
    Every point lies within ``tolerance`` (units of ``pts``) of its segment at its
    chord-length parameter, so the curve never strays further from the data than that.
    Polylines flagged in ``straight`` (C,) bool are kept as they are: one line per step.
    """
    pts = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 2)
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    n_chains = offsets.shape[0] - 1
    closed = np.ascontiguousarray(closed, dtype=np.bool_)
    straight = (
        np.zeros(n_chains, np.bool_)
        if straight is None
        else np.ascontiguousarray(straight, dtype=np.bool_)
    )
    seg_offsets, ctrl, is_line = _fit(pts, offsets, closed, straight, float(tolerance) ** 2)
    return Fit(seg_offsets=seg_offsets, ctrl=ctrl, is_line=is_line)
