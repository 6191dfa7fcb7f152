"""Connected pieces of overlaid label images, their adjacency and colour sums, compiled by numba.

The colour levels (:mod:`engine.colour_levels`) cut the fine basins by the coarse regions and
need, per piece, its pixel count, RGB sum and one coarse leaf under it, and the adjacent piece
pairs. As whole-array numpy / scikit-image passes over a 1024² image these took ≈ 0.1 s
(``skimage.measure.label`` on a combined key, then ``np.unique`` over every neighbour pair);
here one union-find pass and one scan (≈ 0.02 s).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _find(parent, p):  # pragma: no cover - compiled
    r = p
    while parent[r] != r:
        r = parent[r]
    while parent[p] != r:
        p, parent[p] = parent[p], r
    return r


@njit(cache=True)
def _union(parent, p, q):  # pragma: no cover - compiled
    # the smaller pixel index becomes the root, so a piece's root is its first pixel
    a = _find(parent, p)
    b = _find(parent, q)
    if a < b:
        parent[b] = a
    elif b < a:
        parent[a] = b


@njit(cache=True, nogil=True)
def _pieces(leaves, region_of_leaf, basins, image):  # pragma: no cover - compiled
    h, w = leaves.shape
    parent = np.empty(h * w, np.int64)
    region = np.empty(w, np.int64)  # the row above's regions, then this row's
    for i in range(h):
        for j in range(w):
            p = i * w + j
            r = region_of_leaf[leaves[i, j]]
            b = basins[i, j]
            # joined to the left neighbour: share its root (found when that was linked)
            if j > 0 and basins[i, j - 1] == b and region[j - 1] == r:
                parent[p] = parent[p - 1]
                if i > 0 and basins[i - 1, j] == b and region[j] == r:
                    _union(parent, p, p - w)
            elif i > 0 and basins[i - 1, j] == b and region[j] == r:
                parent[p] = _find(parent, p - w)
            else:
                parent[p] = p
            region[j] = r
    out = np.empty((h, w), np.int64)
    piece = np.empty(h * w, np.int64)
    n = 0
    for p in range(h * w):
        r = _find(parent, p)
        if r == p:
            piece[p] = n
            n += 1
        out.flat[p] = piece[r]
    size = np.zeros(n)
    rgb = np.zeros((n, 3))
    leaf_of = np.zeros(n, np.int64)
    for i in range(h):
        for j in range(w):
            k = out[i, j]
            size[k] += 1.0
            for c in range(3):
                rgb[k, c] += image[i, j, c] / 255.0
            leaf_of[k] = leaves[i, j]
    return out, n, size, rgb, leaf_of


def overlay_pieces(
    leaves: np.ndarray, region_of_leaf: np.ndarray, basins: np.ndarray, image: np.ndarray
):
    """The 4-connected pieces of (region, basin), region = ``region_of_leaf[leaves]``.

    ``leaves`` (H, W) int leaf ids, ``region_of_leaf`` (L,) int, ``basins`` (H, W) int,
    ``image`` (H, W, 3) uint8. Pieces are numbered 0..n−1 in raster order of their first
    pixel. Returns (labels (H, W) int64, n, size (n,) float64 pixels, RGB sums (n, 3) float64
    with RGB in [0, 1], leaf_of (n,) int64: a leaf under each piece — the last in raster
    order; every pixel of a piece has the same region).
    """
    return _pieces(
        np.ascontiguousarray(leaves),
        np.ascontiguousarray(region_of_leaf, dtype=np.int64),
        np.ascontiguousarray(basins),
        np.ascontiguousarray(image, dtype=np.uint8),
    )


@njit(cache=True)
def _put_pair_keys(first, second, n, keys, k):  # pragma: no cover - compiled
    """Write key min · n + max of every unequal pair first[i, j], second[i, j] (raster order)
    into ``keys`` from index k, a run of one pair written once; returns the new end."""
    last = -1
    for i in range(first.shape[0]):
        for j in range(first.shape[1]):
            a, b = first[i, j], second[i, j]
            if a != b:
                key = min(a, b) * n + max(a, b)
                if key != last:
                    keys[k] = key
                    k += 1
                    last = key
    return k


@njit(cache=True)
def _pair_keys(labels, n):  # pragma: no cover - compiled
    h, w = labels.shape
    keys = np.empty(2 * h * w, np.int64)
    # along rows, then along columns (row-major pairs of vertical neighbours)
    k = _put_pair_keys(labels[:, :-1], labels[:, 1:], n, keys, 0)
    k = _put_pair_keys(labels[:-1, :], labels[1:, :], n, keys, k)
    return keys[:k]


def adjacent_pairs(labels: np.ndarray, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The 4-adjacent label pairs (a < b) of a label image (H, W) int, sorted, as two int64
    arrays; ``n``: a bound above every label (default: the largest label + 1)."""
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    if labels.size == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty
    n = int(labels.max()) + 1 if n is None else int(n)
    key = np.unique(_pair_keys(labels, np.int64(n)))
    return key // n, key % n
