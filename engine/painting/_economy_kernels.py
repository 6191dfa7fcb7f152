"""The loops of :mod:`engine.painting.economy`, compiled by numba (see :mod:`engine.painting`):
stroke layers stamped into label rasters, the pixels each stroke shows on, its gain, and the
greedy prune.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _fill_quad(top, second, s, xs, ys):  # pragma: no cover - compiled
    """Mark the pixels whose centre lies in the quad (xs, ys) (4 corners in order) as painted by
    stroke s: the stroke on top before becomes the one beneath (unless it is s itself)."""
    h, w = top.shape
    ymin = min(min(ys[0], ys[1]), min(ys[2], ys[3]))
    ymax = max(max(ys[0], ys[1]), max(ys[2], ys[3]))
    i0 = max(int(np.ceil(ymin - 0.5)), 0)
    i1 = min(int(np.floor(ymax - 0.5)), h - 1)
    for i in range(i0, i1 + 1):
        y = i + 0.5
        lo, hi = 1e300, -1e300
        for e in range(4):
            px, py = xs[e], ys[e]
            qx, qy = xs[(e + 1) % 4], ys[(e + 1) % 4]
            if (py <= y <= qy) or (qy <= y <= py):
                if qy != py:
                    x = px + (y - py) * (qx - px) / (qy - py)
                    lo, hi = min(lo, x), max(hi, x)
                else:
                    lo, hi = min(lo, min(px, qx)), max(hi, max(px, qx))
        if hi < lo:
            continue
        j0 = max(int(np.ceil(lo - 0.5)), 0)
        j1 = min(int(np.floor(hi - 0.5)), w - 1)
        for j in range(j0, j1 + 1):
            if top[i, j] != s:
                second[i, j] = top[i, j]
                top[i, j] = s


@njit(cache=True)
def stamp_layers(top, second, sel, centre, normal, half, offsets):  # pragma: no cover
    """Which stroke shows at each pixel, and which lies just beneath it, for opaque strokes
    painted in order: (H, W) int32 ``top`` and ``second`` (-1: bare canvas), updated in place
    by painting the strokes ``sel`` (indices into the outlines' ``offsets``, in painting
    order) over them. Each stroke is the union of the quads between consecutive outline
    samples (the thesis's own rendering, 7.1), a pixel counting when its centre is inside."""
    xs = np.empty(4)
    ys = np.empty(4)
    for s in sel:
        for k in range(offsets[s], offsets[s + 1] - 1):
            h0, h1 = half[k], half[k + 1]
            xs[0] = centre[k, 0] + normal[k, 0] * h0
            ys[0] = centre[k, 1] + normal[k, 1] * h0
            xs[1] = centre[k + 1, 0] + normal[k + 1, 0] * h1
            ys[1] = centre[k + 1, 1] + normal[k + 1, 1] * h1
            xs[2] = centre[k + 1, 0] - normal[k + 1, 0] * h1
            ys[2] = centre[k + 1, 1] - normal[k + 1, 1] * h1
            xs[3] = centre[k, 0] - normal[k, 0] * h0
            ys[3] = centre[k, 1] - normal[k, 1] * h0
            _fill_quad(top, second, s, xs, ys)


@njit(cache=True)
def visible_sums(top, image, n):  # pragma: no cover - compiled
    """Per stroke: how many pixels it shows on (top == its index) and their colour sums,
    (n,) int64 and (n, 3) float64."""
    count = np.zeros(n, np.int64)
    sums = np.zeros((n, 3))
    h, w = top.shape
    for i in range(h):
        for j in range(w):
            t = top[i, j]
            if t >= 0:
                count[t] += 1
                for c in range(3):
                    sums[t, c] += image[i, j, c]
    return count, sums


@njit(cache=True)
def stroke_gains(top, below, image, colour, ground, may_go):  # pragma: no cover - compiled
    """Per stroke, the squared error it removes where it shows (what is beneath, or the
    ``ground``, against the image, minus its own), (n,) float64; and the keys t * n + b of the
    (top, beneath) pairs of strokes that may both go (``may_go`` (n,) bool), for the pruning's
    independence test (not unique)."""
    n = colour.shape[0]
    gain = np.zeros(n)
    h, w = top.shape
    keys = np.empty(h * w, np.int64)
    k = 0
    for i in range(h):
        for j in range(w):
            t = top[i, j]
            if t < 0:
                continue
            b = below[i, j]
            own = 0.0
            under = 0.0
            for c in range(3):
                v = float(image[i, j, c])
                d = colour[t, c] - v
                own += d * d
                u = (colour[b, c] if b >= 0 else ground[c]) - v
                under += u * u
            gain[t] += under - own
            if b >= 0 and may_go[t] and may_go[b]:
                keys[k] = t * n + b
                k += 1
    return gain, keys[:k]


@njit(cache=True)
def independent_prune(order, limit, indptr, neighbours):  # pragma: no cover - compiled
    """Greedy independent set: strokes in ``order`` (cheapest first) are removed while their
    gain is below the limit (``limit[i]``: True when stroke i may go) unless a stroke they
    touch (lies on or under, per the CSR adjacency ``indptr``/``neighbours``) was removed
    already. Returns (S,) bool removed."""
    n = indptr.shape[0] - 1
    removed = np.zeros(n, np.bool_)
    blocked = np.zeros(n, np.bool_)
    for i in order:
        if blocked[i] or not limit[i]:
            continue
        removed[i] = True
        for k in range(indptr[i], indptr[i + 1]):
            blocked[neighbours[k]] = True
    return removed
