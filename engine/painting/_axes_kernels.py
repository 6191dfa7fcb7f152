"""The pixel loops of :mod:`engine.painting.axes`, compiled by numba (see
:mod:`engine.painting`): cutting every segment into its box of the packed canvas (segment
cut-outs side by side, each box (row0, row1, col0, col1) with an empty margin, the canvas the
later stages work on), colour sums over boxes and disc stamps.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pack(labels, image, src, corners, pad, height, width):  # pragma: no cover - compiled
    """Cut every segment out of ``labels`` ((H, W) int, ids 1..K) into its box of a new canvas.

    src (K, 4) int64: each segment's bounding box (row0, row1, col0, col1) in the image;
    corners (K, 2): the top-left of its box in the canvas (the box is the source box plus ``pad``
    px on every side). Returns the canvas mask (Hc, Wc) bool, owner (Hc, Wc) int32 (the segment
    index 0..K-1 of every pixel of a box, 0 elsewhere) and the image colours at the mask's
    pixels (Hc, Wc, 3) uint8.
    """
    canvas = np.zeros((height, width), np.bool_)
    owner = np.zeros((height, width), np.int32)
    rgb = np.zeros((height, width, 3), np.uint8)
    for k in range(src.shape[0]):
        r0, r1, c0, c1 = src[k, 0], src[k, 1], src[k, 2], src[k, 3]
        y, x = corners[k, 0], corners[k, 1]
        for i in range(r1 - r0 + 2 * pad):
            for j in range(c1 - c0 + 2 * pad):
                owner[y + i, x + j] = k
        for i in range(r0, r1):
            for j in range(c0, c1):
                if labels[i, j] == k + 1:
                    yy, xx = y + pad + i - r0, x + pad + j - c0
                    canvas[yy, xx] = True
                    for c in range(3):
                        rgb[yy, xx, c] = image[i, j, c]
    return canvas, owner, rgb


@njit(cache=True)
def box_sums(inside, rgb, r0, r1, c0, c1):  # pragma: no cover - compiled
    """Per box k (rows r0[k]:r1[k], cols c0[k]:c1[k]): the number of ``inside`` pixels and the
    colour sums of ``rgb`` over the whole box, (n,) float64 and (n, 3) float64 (the sums a
    summed-area table would give, without building one over the whole canvas)."""
    n = r0.shape[0]
    count = np.zeros(n)
    sums = np.zeros((n, 3))
    for k in range(n):
        cnt = 0
        s0 = s1 = s2 = 0
        for i in range(r0[k], r1[k]):
            for j in range(c0[k], c1[k]):
                cnt += inside[i, j]
                s0 += rgb[i, j, 0]
                s1 += rgb[i, j, 1]
                s2 += rgb[i, j, 2]
        count[k] = cnt
        sums[k, 0] = s0
        sums[k, 1] = s1
        sums[k, 2] = s2
    return count, sums


@njit(cache=True)
def stamp_discs(height, width, ys, xs, radius):  # pragma: no cover - compiled
    """(H, W) bool: true within ``radius[k]`` px (Euclidean, pixel centres) of a point
    (ys[k], xs[k])."""
    out = np.zeros((height, width), np.bool_)
    for k in range(ys.shape[0]):
        y, x, r = ys[k], xs[k], radius[k]
        rr = int(np.floor(r))
        for dy in range(-rr, rr + 1):
            yy = y + dy
            if yy < 0 or yy >= height:
                continue
            half = int(np.floor(np.sqrt(max(r * r - dy * dy, 0.0))))
            lo, hi = max(x - half, 0), min(x + half + 1, width)
            for xx in range(lo, hi):
                out[yy, xx] = True
    return out
