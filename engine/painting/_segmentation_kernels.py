"""The pixel loops of :mod:`engine.painting.segmentation`, compiled by numba (see
:mod:`engine.painting`): the level-by-level flood fill, the nearest-region fill, and hole
filling inside each box of the packed canvas (:mod:`engine.painting._axes_kernels`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_OFF = np.int16(32767)  # flood_levels: not a candidate


@njit(cache=True)
def flood_levels(band, starts, order, h, w, min_region):  # pragma: no cover - compiled
    """The level-by-level flood fill of ``segmentation.segment_luminance``.

    band (H*W,) int: each pixel's band (``levels`` = never segmented); order: pixel indices
    sorted by band, band k at ``order[starts[k]:starts[k + 1]]``. At level k the pixels of
    bands <= k not yet taken are candidates; every 8-connected component of candidates that
    holds a band-k pixel and at least ``min_region`` pixels becomes a region. Regions are
    numbered level by level, within a level by their first pixel in raster order. Returns
    (H*W,) int32 labels, 0 = not taken.
    """
    n = h * w
    labels = np.zeros(n, np.int32)
    # One small array for "candidate, and not yet visited at this level": a candidate holds
    # the level it was last visited at (-1: never), anything else _OFF; so at level k a
    # pixel may be walked to exactly when its value is below k (2 bytes a pixel: the walk
    # is bound by memory traffic).
    state = np.full(n, _OFF, np.int16)
    stack = np.empty(n, np.int32)
    comp = np.empty(n, np.int32)
    nbr = np.array([-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1], np.int64)
    next_id = 1
    levels = starts.shape[0] - 1
    for k in range(levels):
        for s in range(starts[k], starts[k + 1]):
            state[order[s]] = -1
        # Components grown from this band's pixels: (first pixel, start, size) in comp.
        firsts = np.empty(starts[k + 1] - starts[k], np.int64)
        begin = np.empty(starts[k + 1] - starts[k], np.int64)
        size = np.empty(starts[k + 1] - starts[k], np.int64)
        n_comp = 0
        used = 0
        for s in range(starts[k], starts[k + 1]):
            p0 = order[s]
            if state[p0] >= k:
                continue
            state[p0] = k
            stack[0] = p0
            top = 1
            b = used
            first = p0
            while top > 0:
                top -= 1
                p = stack[top]
                comp[used] = p
                used += 1
                if p < first:
                    first = p
                y, x = p // w, p % w
                if 0 < y < h - 1 and 0 < x < w - 1:  # inside: no bounds to check
                    for d in range(8):
                        q = p + nbr[d]
                        if state[q] < k:
                            state[q] = k
                            stack[top] = q
                            top += 1
                    continue
                for dy in range(-1, 2):
                    yy = y + dy
                    if yy < 0 or yy >= h:
                        continue
                    for dx in range(-1, 2):
                        xx = x + dx
                        if xx < 0 or xx >= w:
                            continue
                        q = yy * w + xx
                        if state[q] < k:
                            state[q] = k
                            stack[top] = q
                            top += 1
            firsts[n_comp] = first
            begin[n_comp] = b
            size[n_comp] = used - b
            n_comp += 1
        keep = np.flatnonzero(size[:n_comp] >= min_region)
        keep = keep[np.argsort(firsts[keep])]
        for c in keep:
            for i in range(begin[c], begin[c] + size[c]):
                labels[comp[i]] = next_id
                state[comp[i]] = _OFF
            next_id += 1
    return labels


@njit(cache=True)
def nearest_labels(labels, ys, xs):  # pragma: no cover - compiled
    """For each pixel (ys[k], xs[k]), the label of the nearest pixel (Euclidean, pixel centres)
    with a label > 0 in ``labels`` (H, W) int, searched in square rings around it (the
    pixels to fill are small pockets, so the rings stay small). Among equally near ones the
    one of the lowest column, then row, wins: what scipy's Euclidean feature transform picks
    (checked on every tie of the painting benchmark's images). Returns (n,) labels (0 when the
    image has none)."""
    h, w = labels.shape
    out = np.zeros(ys.shape[0], labels.dtype)
    for k in range(ys.shape[0]):
        y, x = ys[k], xs[k]
        best = -1
        by = bx = 0
        r = 1
        while r < h + w:
            for yy in range(max(y - r, 0), min(y + r, h - 1) + 1):
                edge = yy == y - r or yy == y + r
                step = 1 if edge else 2 * r
                xx = x - r
                while xx <= x + r:
                    if 0 <= xx < w and labels[yy, xx] > 0:
                        d = (yy - y) * (yy - y) + (xx - x) * (xx - x)
                        if best < 0 or d < best or (d == best and (xx, yy) < (bx, by)):
                            best, by, bx = d, yy, xx
                    xx += step
            if best >= 0 and (r + 1) * (r + 1) > best:
                break
            r += 1
        if best >= 0:
            out[k] = labels[by, bx]
    return out


@njit(cache=True)
def fill_enclosed(m, boxes):  # pragma: no cover - compiled
    """Step 2 of the thesis's hole filling on every box of a packed mask (see
    ``segmentation.fill_holes``): a false pixel becomes true when it has true pixels left and
    right and above and below it inside its box, every pixel of its vertical false run has
    true pixels left and right, and every pixel of its horizontal false run above and below.

    m: (H, W) bool (not modified); boxes: (K, 4) int64 (row0, row1, col0, col1), disjoint.
    Returns the filled mask.

    Only the spans between each row's and each column's first and last true pixel can hold
    such a pixel (and its runs), so after one pass for the spans the work stays inside them:
    most boxes of a packed canvas are sparse.
    """
    out = m.copy()
    big_r = big_c = big = 1
    for b in range(boxes.shape[0]):
        hh, ww = boxes[b, 1] - boxes[b, 0], boxes[b, 3] - boxes[b, 2]
        big_r, big_c, big = max(big_r, hh), max(big_c, ww), max(big, hh * ww)
    left = np.empty(big_r, np.int64)
    right = np.empty(big_r, np.int64)
    top = np.empty(big_c, np.int64)
    bottom = np.empty(big_c, np.int64)
    across = np.zeros(big, np.bool_)  # per pixel: its vertical false run enclosed throughout
    along = np.zeros(big, np.bool_)  # the same for its horizontal false run
    for b in range(boxes.shape[0]):
        r0, r1, c0, c1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        hh, ww = r1 - r0, c1 - c0
        box = m[r0:r1, c0:c1]
        top[:ww] = hh
        bottom[:ww] = -1
        for i in range(hh):  # first and last true pixel of every row and column
            left[i], right[i] = ww, -1
            for j in range(ww):
                if box[i, j]:
                    if left[i] == ww:
                        left[i] = j
                    right[i] = j
                    if top[j] == hh:
                        top[j] = i
                    bottom[j] = i
        vertical = across[: hh * ww].reshape(hh, ww)
        horizontal = along[: hh * ww].reshape(hh, ww)
        _mark_enclosed_runs(box.T, top, bottom, left, right, vertical.T)
        _mark_enclosed_runs(box, left, right, top, bottom, horizontal)
        for i in range(hh):
            for j in range(left[i] + 1, right[i]):
                # a true pixel's marks are stale; a false pixel's vertical mark is stale only
                # outside its column's span, where its horizontal one is False
                if not box[i, j] and horizontal[i, j] and vertical[i, j]:
                    out[r0 + i, c0 + j] = True
    return out


@njit(cache=True)
def _mark_enclosed_runs(box, first, last, lo, hi, mark):  # pragma: no cover - compiled
    """For every row i of ``box`` (h, w) bool, the false runs strictly between its first and
    last true pixel (``first[i]``, ``last[i]``): ``mark[i, q]`` for each pixel q of a run is
    whether every pixel e of the run has lo[e] < i < hi[e] (true pixels on both sides of it
    across the rows). Pixels outside those runs are left as they are."""
    for i in range(box.shape[0]):
        j = first[i] + 1
        while j < last[i]:
            if box[i, j]:
                j += 1
                continue
            e = j
            ok = True
            while not box[i, e]:  # ends at a true pixel: last[i] is one
                ok = ok and lo[e] < i < hi[e]
                e += 1
            for q in range(j, e):
                mark[i, q] = ok
            j = e
