"""The loop of :mod:`engine.painting.rendering`, compiled by numba (see :mod:`engine.painting`):
sampling a stroke's outline (centre, normal and half width along it).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def outline_samples(
    pts, wid, s_in, start, n_pts, total, on, off, k, body, dots, wmax, offsets
):  # pragma: no cover - compiled
    """The samples of ``render.outlines`` (see there), one stroke after another: centre (M, 2),
    normal (M, 2) and half width (M,) of every stroke's Filbert outline."""
    m = offsets[-1]
    centre = np.empty((m, 2))
    normal = np.empty((m, 2))
    half = np.empty(m)
    for i in range(start.shape[0]):
        a, n = start[i], n_pts[i]
        o = offsets[i]
        if dots[i]:  # a disc: 13 samples over a half circle, mirrored by the normal
            r = max(wmax[i] / 2, 0.5)
            for j in range(13):
                ang = np.pi * (j / 12.0)
                centre[o + j, 0] = pts[a, 0] - np.cos(ang) * r
                centre[o + j, 1] = pts[a, 1]
                normal[o + j, 0] = 0.0
                normal[o + j, 1] = 1.0
                half[o + j] = np.sin(ang) * r
            continue
        kk, bb = k[i], body[i]
        tot, on_i, off_i = total[i], on[i], off[i]
        idx = a
        last = a + n - 1
        hi = a + max(n - 2, 0)
        for j in range(2 * kk + bb):
            if j < kk:
                t = j / max(kk - 1, 1)
                s = on_i * (1 - np.cos(t * np.pi / 2))
            elif j < kk + bb:
                s = on_i + (j - kk + 1) / (bb + 1) * (tot - on_i - off_i)
            else:
                t = (j - kk - bb) / max(kk - 1, 1)
                s = tot - off_i * (1 - t) ** 2
            # Last centre-line point at or before arc length s (s only grows along a stroke).
            while idx < last and s_in[idx + 1] <= s:
                idx += 1
            p = min(max(idx, a), hi)
            q = min(p + 1, last)
            seg = s_in[q] - s_in[p]
            f = (s - s_in[p]) / (seg if seg > 0 else 1.0)
            f = min(max(f, 0.0), 1.0)
            centre[o + j, 0] = pts[p, 0] + (pts[q, 0] - pts[p, 0]) * f
            centre[o + j, 1] = pts[p, 1] + (pts[q, 1] - pts[p, 1]) * f
            hw = (wid[p] + (wid[q] - wid[p]) * f) / 2
            f_on = np.sqrt(min(max(1 - (1 - min(s / on_i, 1.0)) ** 2, 0.0), 1.0))
            f_off = np.sqrt(min(max((tot - s) / off_i, 0.0), 1.0))
            half[o + j] = hw * min(f_on, f_off)
            # Tangent: central differences of the centre line, interpolated like the centre.
            p0, p1 = max(p - 1, a), min(p + 1, last)
            q0, q1 = max(q - 1, a), min(q + 1, last)
            tx0, ty0 = pts[p1, 0] - pts[p0, 0], pts[p1, 1] - pts[p0, 1]
            tx1, ty1 = pts[q1, 0] - pts[q0, 0], pts[q1, 1] - pts[q0, 1]
            tx, ty = tx0 + (tx1 - tx0) * f, ty0 + (ty1 - ty0) * f
            nrm = np.hypot(tx, ty)
            if nrm > 0:
                tx, ty = tx / nrm, ty / nrm
            normal[o + j, 0] = -ty
            normal[o + j, 1] = tx
    return centre, normal, half
