"""The loops of :mod:`engine.painting.grouping`, compiled by numba (see :mod:`engine.painting`):
grid searches for near token pairs and the merge of tokens into strokes kept as linked lists.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _grid(x, y, cell):  # pragma: no cover - compiled
    """Points (x, y) bucketed on a grid of ``cell`` px from their minimum corner. Returns (x0,
    y0, ncx, ncy, order, start): the points of cell c = cy * ncx + cx are
    ``order[start[c]:start[c + 1]]``, ascending inside a cell."""
    x0, y0 = x.min(), y.min()
    ncx = int((x.max() - x0) / cell) + 1
    ncy = int((y.max() - y0) / cell) + 1
    cid = np.empty(x.shape[0], np.int64)
    for t in range(x.shape[0]):
        cid[t] = int((y[t] - y0) / cell) * ncx + int((x[t] - x0) / cell)
    order = np.argsort(cid, kind="mergesort")  # stable: points ascend inside a cell
    start = np.zeros(ncx * ncy + 1, np.int64)
    start[1:] = np.cumsum(np.bincount(cid, minlength=ncx * ncy))
    return x0, y0, ncx, ncy, order, start


@njit(cache=True)
def _cells_reached(px, py, r, x0, y0, cell, ncx, ncy):  # pragma: no cover - compiled
    """The cells (cx0, cx1, cy0, cy1), bounds included, of a :func:`_grid` that a disc of
    radius ``r`` at (px, py) reaches."""
    cx0 = max(int(np.floor((px - r - x0) / cell)), 0)
    cx1 = min(int(np.floor((px + r - x0) / cell)), ncx - 1)
    cy0 = max(int(np.floor((py - r - y0) / cell)), 0)
    cy1 = min(int(np.floor((py + r - y0) / cell)), ncy - 1)
    return cx0, cx1, cy0, cy1


@njit(cache=True)
def ball_pairs(qx, qy, radius, tx, ty, cell, q_group, t_group, t_reach):  # pragma: no cover
    """Every (query q, target t) of one group (``q_group[q] == t_group[t]``) with squared
    distance <= radius[q]^2, found through a grid of ``cell`` px over the targets. Returns
    (q, t) int64 arrays, by query then target index.

    With a non-empty ``t_reach`` the queries and the targets are the same points, ``t_reach``
    their radii, and each unordered pair within the larger of its two radii comes once: q == t
    is skipped, and so is a (q, t) with t < q that t's own radius lists as (t, q)."""
    n_q, n_t = qx.shape[0], tx.shape[0]
    if n_q == 0 or n_t == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    once = t_reach.shape[0] > 0
    x0, y0, ncx, ncy, order, start = _grid(tx, ty, cell)
    out_q = np.empty(0, np.int64)
    out_t = np.empty(0, np.int64)
    for fill in range(2):  # count, then fill
        k = 0
        for q in range(n_q):
            r = radius[q]
            r2 = r * r
            cx0, cx1, cy0, cy1 = _cells_reached(qx[q], qy[q], r, x0, y0, cell, ncx, ncy)
            first = k
            for cy in range(cy0, cy1 + 1):
                for cx in range(cx0, cx1 + 1):
                    c = cy * ncx + cx
                    for s in range(start[c], start[c + 1]):
                        t = order[s]
                        if t_group[t] != q_group[q]:
                            continue
                        dx, dy = tx[t] - qx[q], ty[t] - qy[q]
                        d2 = dx * dx + dy * dy
                        if d2 > r2:  # squared, as cKDTree compares
                            continue
                        if once and (t == q or (t < q and d2 <= t_reach[t] * t_reach[t])):
                            continue
                        if fill:
                            out_q[k] = q
                            out_t[k] = t
                        k += 1
            if fill and k > first + 1:
                out_t[first:k] = np.sort(out_t[first:k])
        if not fill:
            out_q = np.empty(k, np.int64)
            out_t = np.empty(k, np.int64)
    return out_q, out_t


@njit(cache=True)
def _reverse(r, head, tail, nxt, prv, rev):  # pragma: no cover - compiled
    """Reverse stroke r of the linked token lists (each token's draw direction flips too)."""
    t = head[r]
    while t >= 0:
        a = nxt[t]
        nxt[t], prv[t] = prv[t], a
        rev[t] = not rev[t]
        t = a
    head[r], tail[r] = tail[r], head[r]


@njit(cache=True)
def _outward(a, ra, size, head, nxt, prv, pos, axis, ux, uy):  # pragma: no cover - compiled
    """Unit outward direction at token ``a`` (end of stroke ``ra``): away from its stroke
    neighbour, or, alone, its own axis turned to face (ux, uy)."""
    if size[ra] > 1:
        nb = nxt[a] if head[ra] == a else prv[a]
        vx, vy = pos[a, 0] - pos[nb, 0], pos[a, 1] - pos[nb, 1]
        m = np.hypot(vx, vy)
        if m == 0:
            m = 1.0
        return vx / m, vy / m
    vx, vy = axis[a, 0], axis[a, 1]
    if vx * ux + vy * uy < 0:
        return -vx, -vy
    return vx, vy


@njit(cache=True)
def merge_moments(ii, jj, pos, axis, cos_merge, n):  # pragma: no cover - compiled
    """The Prim-like merge of ``grouping.group_moments`` over candidate pairs (ii[k], jj[k]) in
    rising cost order, on strokes kept as linked lists of tokens. Returns (of, head, tail,
    size, nxt, prv, rev, joined): stroke id of each token (a stroke's id is its first
    token's before any merge), each stroke's first and last token and size, the token links,
    whether a token is drawn reversed, and the sequence number of each stroke's last join
    (-1: never joined; the order strokes would be listed in by insertion)."""
    of = np.arange(n)
    head = np.arange(n)
    tail = np.arange(n)
    size = np.ones(n, np.int64)
    nxt = np.full(n, -1, np.int64)
    prv = np.full(n, -1, np.int64)
    rev = np.zeros(n, np.bool_)
    joined = np.full(n, -1, np.int64)
    seq = 0
    for k in range(ii.shape[0]):
        a, b = ii[k], jj[k]
        ra, rb = of[a], of[b]
        if ra == rb:
            continue
        if size[ra] > 1 and head[ra] != a and tail[ra] != a:
            continue
        if size[rb] > 1 and head[rb] != b and tail[rb] != b:
            continue
        dx, dy = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1]
        nrm = np.hypot(dx, dy)
        ux, uy = dx / nrm, dy / nrm
        # Outward direction at each end: away from the stroke neighbour, or the token's own
        # axis facing the other token when it is alone.
        vax, vay = _outward(a, ra, size, head, nxt, prv, pos, axis, ux, uy)
        vbx, vby = _outward(b, rb, size, head, nxt, prv, pos, axis, -ux, -uy)
        if vax * ux + vay * uy < cos_merge or -(vbx * ux + vby * uy) < cos_merge:
            continue
        if -(vax * vbx + vay * vby) < cos_merge:
            continue
        # Join: a's stroke must end at a, b's begin at b.
        if tail[ra] != a:
            _reverse(ra, head, tail, nxt, prv, rev)
        if head[rb] != b:
            _reverse(rb, head, tail, nxt, prv, rev)
        nxt[a] = b
        prv[b] = a
        tail[ra] = tail[rb]
        size[ra] += size[rb]
        t = b
        while t >= 0:
            of[t] = ra
            t = nxt[t]
        size[rb] = 0
        joined[ra] = seq
        joined[rb] = -2
        seq += 1
    return of, head, tail, size, nxt, prv, rev, joined


@njit(cache=True)
def attach_pass(
    order, o, e, k_end, free, n_ends, of, head, tail, size, nxt, prv, v, axis
):  # pragma: no cover - compiled
    """One pass of ``grouping._attach_orphans``' attachments: candidates c in ``order`` (orphan
    o[c] at end k_end[c] of end token e[c]) are taken unless the orphan is taken, the end has
    had one this pass or e[c] no longer ends its stroke; the orphan joins the linked token
    list at that end. Returns the taken orphans and their ends' indices."""
    used = np.zeros(n_ends, np.bool_)
    new_o = np.empty(order.shape[0], np.int64)
    new_k = np.empty(order.shape[0], np.int64)
    m = 0
    for c in order:
        oc, ec, kc = o[c], e[c], k_end[c]
        if not free[oc] or used[kc]:
            continue
        r = of[ec]
        if size[r] > 1 and head[r] != ec and tail[r] != ec:
            continue
        if size[r] == 1:  # one token: the cone's side says which end it extends
            front = v[kc, 0] * axis[ec, 0] + v[kc, 1] * axis[ec, 1] < 0
        else:
            front = head[r] == ec
        size[of[oc]] = 0  # the orphan's own one-token stroke goes
        of[oc] = r
        if front:
            nxt[oc] = head[r]
            prv[head[r]] = oc
            prv[oc] = -1
            head[r] = oc
        else:
            prv[oc] = tail[r]
            nxt[tail[r]] = oc
            nxt[oc] = -1
            tail[r] = oc
        size[r] += 1
        free[oc] = False
        used[kc] = True
        new_o[m] = oc
        new_k[m] = kc
        m += 1
    return new_o[:m], new_k[:m]


@njit(cache=True)
def walk_strokes(roots, head, size, nxt):  # pragma: no cover - compiled
    """The tokens of the strokes ``roots`` one stroke after another, each from its head."""
    total = 0
    for r in roots:
        total += size[r]
    out = np.empty(total, np.int64)
    k = 0
    for r in roots:
        t = head[r]
        while t >= 0:
            out[k] = t
            k += 1
            t = nxt[t]
    return out
