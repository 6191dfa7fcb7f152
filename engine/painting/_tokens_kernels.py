"""The graph loops of :mod:`engine.painting.tokens`, compiled by numba (see
:mod:`engine.painting`): the 5x5-window graph of ridge points, its components and path
lengths, and the chain order.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _window(ys, xs, rowptr, p, dy, lo, ptr):  # pragma: no cover - compiled
    """First point of row ys[p] + dy with column >= xs[p] + lo, walking on from ``ptr`` (the
    previous point of the row's answer: points of a row come in ascending column, so each row
    is walked once, without searching)."""
    end = rowptr[ys[p] + dy + 1]
    x = xs[p] + lo
    while ptr < end and xs[ptr] < x:
        ptr += 1
    return ptr


@njit(cache=True)
def window_graph(ys, xs, height, weights):  # pragma: no cover - compiled
    """The links of ``tokens.trace_chains`` straight from the points (no image-sized index):
    points (ys, xs) in raster order on a canvas of ``height`` rows; two points are linked when
    within each other's 5x5 window, except that a branch point (3 or more points on the outer
    ring of its 5x5 window, thesis 6.1) links only to touching branch points. weights (5, 5):
    the length of each window offset. Returns branch (n,) bool and the CSR graph indptr
    (n + 1,), neighbours, weights (both directions listed)."""
    n = ys.shape[0]
    rowptr = np.zeros(height + 1, np.int64)  # row r's points: rowptr[r] .. rowptr[r + 1] - 1
    rowptr[1:] = np.cumsum(np.bincount(ys, minlength=height))
    ring = np.zeros(n, np.int64)
    ptr = np.zeros(5, np.int64)
    for p in range(n):
        y, x = ys[p], xs[p]
        if p == 0 or ys[p - 1] != y:  # a new row: each neighbour row walked from its start
            for d in range(5):
                r = y + d - 2
                ptr[d] = rowptr[r] if 0 <= r < height else 0
        for d in range(5):
            r = y + d - 2
            if r < 0 or r >= height:
                continue
            q = _window(ys, xs, rowptr, p, d - 2, -2, ptr[d])
            ptr[d] = q
            while q < rowptr[r + 1] and xs[q] <= x + 2:
                if d == 0 or d == 4 or abs(xs[q] - x) == 2:
                    ring[p] += 1
                q += 1
    branch = ring >= 3
    deg = np.zeros(n, np.int64)
    indptr = np.zeros(n + 1, np.int64)
    nbr = np.empty(0, np.int64)
    wt = np.empty(0)
    fill = np.zeros(n, np.int64)
    for stage in range(2):  # count, then fill
        for p in range(n):
            y, x = ys[p], xs[p]
            if p == 0 or ys[p - 1] != y:
                for d in range(3):
                    r = y + d
                    ptr[d] = rowptr[r] if r < height else 0
            for d in range(3):  # the forward half of the window: later in raster order
                r = y + d
                if r >= height:
                    break
                q = _window(ys, xs, rowptr, p, d, 1 if d == 0 else -2, ptr[d])
                ptr[d] = q
                while q < rowptr[r + 1] and xs[q] <= x + 2:
                    dx = xs[q] - x
                    ok = branch[p] == branch[q]
                    if ok and branch[p] and max(d, abs(dx)) != 1:
                        ok = False
                    if ok:
                        if stage == 0:
                            deg[p] += 1
                            deg[q] += 1
                        else:
                            w = weights[d + 2, dx + 2]
                            nbr[fill[p]] = q
                            wt[fill[p]] = w
                            fill[p] += 1
                            nbr[fill[q]] = p
                            wt[fill[q]] = w
                            fill[q] += 1
                    q += 1
        if stage == 0:
            for p in range(n):
                indptr[p + 1] = indptr[p] + deg[p]
            nbr = np.empty(indptr[n], np.int64)
            wt = np.empty(indptr[n])
            fill[:] = indptr[:-1]
    return branch, indptr, nbr, wt


@njit(cache=True)
def _heap_push(keys, vals, size, k, v):  # pragma: no cover - compiled
    i = size
    keys[i] = k
    vals[i] = v
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        vals[parent], vals[i] = vals[i], vals[parent]
        i = parent
    return size + 1


@njit(cache=True)
def _heap_pop(keys, vals, size):  # pragma: no cover - compiled
    size -= 1
    keys[0] = keys[size]
    vals[0] = vals[size]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        b = a + 1
        c = b if b < size and keys[b] < keys[a] else a
        if keys[i] <= keys[c]:
            break
        keys[c], keys[i] = keys[i], keys[c]
        vals[c], vals[i] = vals[i], vals[c]
        i = c
    return size


@njit(cache=True)
def components_and_lengths(indptr, nbr, wt):  # pragma: no cover - compiled
    """Connected components of a CSR graph (numbered by their lowest point), each one's start
    (fewest links, then lowest index) and every point's path length from its component's
    start (Dijkstra on a flat binary heap, one component at a time). Returns comp (n,),
    dist (n,), and per component its size and the fewest links of any of its points."""
    n = indptr.shape[0] - 1
    comp = np.full(n, -1, np.int64)
    stack = np.empty(n, np.int64)
    ncomp = 0
    for s in range(n):
        if comp[s] >= 0:
            continue
        comp[s] = ncomp
        top = 0
        stack[0] = s
        while top >= 0:
            p = stack[top]
            top -= 1
            for k in range(indptr[p], indptr[p + 1]):
                q = nbr[k]
                if comp[q] < 0:
                    comp[q] = ncomp
                    top += 1
                    stack[top] = q
        ncomp += 1
    start = np.full(ncomp, -1, np.int64)
    size = np.zeros(ncomp, np.int64)
    min_deg = np.zeros(ncomp, np.int64)
    for p in range(n):
        c = comp[p]
        s = start[c]
        d = indptr[p + 1] - indptr[p]
        size[c] += 1
        if s < 0 or d < indptr[s + 1] - indptr[s]:
            start[c] = p
        if s < 0 or d < min_deg[c]:
            min_deg[c] = d
    # One component at a time, so the heap stays as small as a chain's front.
    dist = np.full(n, np.inf)
    keys = np.empty(indptr[n] + n + 1)
    vals = np.empty(indptr[n] + n + 1, np.int64)
    for c in range(ncomp):
        dist[start[c]] = 0.0
        if size[c] == 1:
            continue
        hs = _heap_push(keys, vals, 0, 0.0, start[c])
        while hs > 0:
            d, p = keys[0], vals[0]
            hs = _heap_pop(keys, vals, hs)
            if d > dist[p]:
                continue
            for k in range(indptr[p], indptr[p + 1]):
                q = nbr[k]
                nd = d + wt[k]
                if nd < dist[q]:
                    dist[q] = nd
                    hs = _heap_push(keys, vals, hs, nd, q)
    return comp, dist, size, min_deg


@njit(cache=True)
def chain_order(comp, key, ncomp):  # pragma: no cover - compiled
    """Points ordered by component then ``key`` then index, components numbered by their
    first point so ordered (ascending index: raster order) and listed by that number.
    Returns the permutation (n,) and each listed point's chain number (n,)."""
    n = comp.shape[0]
    begin = np.zeros(ncomp + 1, np.int64)
    begin[1:] = np.cumsum(np.bincount(comp, minlength=ncomp))
    fill = begin[:-1].copy()
    byc = np.empty(n, np.int64)
    for p in range(n):  # ascending index inside each component
        byc[fill[comp[p]]] = p
        fill[comp[p]] += 1
    heads = np.empty(ncomp, np.int64)
    for c in range(ncomp):
        a, b = begin[c], begin[c + 1]
        if b - a > 1:
            sub = byc[a:b].copy()
            o = np.argsort(key[sub], kind="mergesort")  # stable: ties by index
            for i in range(b - a):
                byc[a + i] = sub[o[i]]
        heads[c] = byc[a]
    listed = np.argsort(heads)  # heads are distinct
    order = np.empty(n, np.int64)
    chain = np.empty(n, np.int64)
    k = 0
    for r in range(ncomp):
        c = listed[r]
        for i in range(begin[c], begin[c + 1]):
            order[k] = byc[i]
            chain[k] = r
            k += 1
    return order, chain
