"""A Freehand path cutting the leaf regions it runs through (see :mod:`engine.brushes.topology`).

Every leaf the path crosses is relabelled by its connected pieces with adjacency across the
path's cracks cut: the first piece in raster order keeps the leaf's id, the others get new ids
appended; the leaves' colour sums, pixel counts and boxes are recomputed in the window of the
crossed leaves only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage


def crack_pixels(x, y, vertical, shape):
    """The two pixels (row, col) on either side of each crack (may fall outside the image)."""
    # horizontal crack (x, y)-(x+1, y): pixels (y-1, x) above and (y, x) below
    # vertical crack (x, y)-(x, y+1): pixels (y, x-1) left and (y, x) right
    r1 = np.where(vertical, y, y - 1)
    c1 = np.where(vertical, x - 1, x)
    return r1, c1, y, x


@dataclass(frozen=True, eq=False)
class Cut:
    """The leaves after a path cut them: the new labels and leaf statistics, the old leaves
    crossed, the leaves touched (crossed and new), and the window (y0, y1, x0, x1) around the
    crossed leaves (None when none was crossed)."""

    labels: np.ndarray
    n_leaves: int
    leaf_sum: np.ndarray
    leaf_count: np.ndarray
    leaf_bbox: np.ndarray
    crossed: np.ndarray
    touched: np.ndarray
    window: tuple[int, int, int, int] | None


def split_leaves(image, topo, px, py, pv) -> Cut:
    """Relabel every leaf of ``topo`` (a :class:`engine.brushes.topology.Topology`) that the
    path's cracks (px, py, pv) run through by its connected pieces with the cracks cut: the
    first piece in raster order keeps the id, the others are new. ``image`` (H, W, 3) gives
    the new leaves' colour sums."""
    labels = topo.labels
    h, w = labels.shape
    r1, c1, r2, c2 = crack_pixels(px, py, pv, (h, w))
    inside = (r1 >= 0) & (c1 >= 0) & (r2 < h) & (c2 < w)
    la = np.full(px.shape[0], -1, np.int64)
    lb = np.full(px.shape[0], -2, np.int64)
    la[inside] = labels[r1[inside], c1[inside]]
    lb[inside] = labels[r2[inside], c2[inside]]
    interior = inside & (la == lb)  # path cracks between two pixels of one leaf
    crossed = np.unique(la[interior])
    unchanged = Cut(
        labels,
        topo.n_leaves,
        topo.leaf_sum,
        topo.leaf_count,
        topo.leaf_bbox,
        crossed,
        np.zeros(0, np.int32),
        None,
    )
    if not crossed.shape[0]:
        return unchanged
    bb = topo.leaf_bbox[crossed]
    y0 = max(int(bb[:, 0].min()) - 1, 0)
    y1 = min(int(bb[:, 1].max()) + 1, h)
    x0 = max(int(bb[:, 2].min()) - 1, 0)
    x1 = min(int(bb[:, 3].max()) + 1, w)
    crop = labels[y0:y1, x0:x1]
    member = np.isin(crop, crossed)
    comp = _pieces(crop, member, (px, py, pv), interior, (y0, x0))
    # per crossed leaf: first component (raster order) keeps the id, others are new leaves
    n_comp = np.int64(comp.max()) + 1
    key = np.unique(crop[member].astype(np.int64) * n_comp + comp[member])  # by leaf, piece
    pairs = np.stack([key // n_comp, key % n_comp], axis=1)
    first_of_leaf = np.r_[True, pairs[1:, 0] != pairs[:-1, 0]]
    extra = pairs[~first_of_leaf]
    if not extra.shape[0]:
        return replace(unchanged, window=(y0, y1, x0, x1))
    extra = extra[np.argsort(extra[:, 1], kind="stable")]
    relabel = np.zeros(int(comp.max()) + 1, dtype=np.int64) - 1
    new_ids = topo.n_leaves + np.arange(extra.shape[0])
    relabel[extra[:, 1]] = new_ids
    new_crop = crop.copy()
    moved = member & (relabel[comp] >= 0)
    new_crop[moved] = relabel[comp[moved]]
    new_labels = labels.copy()
    new_labels[y0:y1, x0:x1] = new_crop
    n_new = extra.shape[0]
    touched = np.concatenate([crossed, new_ids])
    leaf_sum, leaf_count, leaf_bbox = _leaf_stats(
        image, new_crop, (y0, x0), touched, topo.leaf_sum, topo.leaf_count, topo.leaf_bbox, n_new
    )
    return Cut(
        new_labels,
        topo.n_leaves + n_new,
        leaf_sum,
        leaf_count,
        leaf_bbox,
        crossed,
        touched,
        (y0, y1, x0, x1),
    )


def _pieces(crop, member, cracks, cut, origin) -> np.ndarray:
    """(h, w) int component of every pixel of the crossed leaves (``member``) of a label crop
    at ``origin`` (y0, x0), pixels linked to their 4-neighbours of the same leaf except across
    the path cracks where ``cut``."""
    px, py, pv = cracks
    y0, x0 = origin
    hh, ww = crop.shape
    grid = np.zeros((2 * hh - 1, 2 * ww - 1), dtype=bool)
    grid[::2, ::2] = member
    # links between horizontally / vertically adjacent pixels of the same crossed leaf
    grid[::2, 1::2] = member[:, :-1] & (crop[:, :-1] == crop[:, 1:])
    grid[1::2, ::2] = member[:-1, :] & (crop[:-1, :] == crop[1:, :])
    # vertical crack (x, y)-(x, y+1) separates pixels (y, x-1) | (y, x): link cell
    # (2(y-y0), 2(x-1-x0)+1); horizontal crack (y-1, x) | (y, x): (2(y-1-y0)+1, 2(x-x0))
    cv = cut & pv
    grid[2 * (py[cv] - y0), 2 * (px[cv] - 1 - x0) + 1] = False
    chz = cut & ~pv
    grid[2 * (py[chz] - 1 - y0) + 1, 2 * (px[chz] - x0)] = False
    comp, _ = ndimage.label(grid)
    return comp[::2, ::2]


def _leaf_stats(image, new_crop, origin, touched, leaf_sum, leaf_count, leaf_bbox, n_new):
    """Colour sums, counts and boxes of the leaves a split touched, recomputed in the crop."""
    y0, x0 = origin
    hh, ww = new_crop.shape
    sub = image[y0 : y0 + hh, x0 : x0 + ww]
    touched_sorted = np.sort(touched)
    sel = np.isin(new_crop, touched_sorted)
    pos = np.searchsorted(touched_sorted, new_crop[sel])
    n_t = touched_sorted.shape[0]
    cnt = np.bincount(pos, minlength=n_t).astype(np.float64)
    sums = np.stack(
        [
            np.bincount(pos, weights=sub[:, :, c][sel].astype(np.float64), minlength=n_t)
            for c in range(3)
        ],
        axis=1,
    )
    leaf_sum = np.concatenate([leaf_sum, np.zeros((n_new, 3))])
    leaf_count = np.concatenate([leaf_count, np.zeros(n_new)])
    leaf_bbox = np.concatenate([leaf_bbox, np.zeros((n_new, 4), np.int32)])
    leaf_sum[touched_sorted] = sums
    leaf_count[touched_sorted] = cnt
    rr, cc = np.nonzero(sel)
    box = np.empty((n_t, 4), np.int64)
    for col, vals, fn in (
        (0, rr, np.minimum),
        (1, rr, np.maximum),
        (2, cc, np.minimum),
        (3, cc, np.maximum),
    ):
        init = np.iinfo(np.int64).max if fn is np.minimum else -1
        box[:, col] = init
        fn.at(box[:, col], pos, vals)
    leaf_bbox[touched_sorted] = box + np.array([y0, y0 + 1, x0, x0 + 1])
    return leaf_sum, leaf_count, leaf_bbox
