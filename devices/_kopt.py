"""Sequential k-opt (k <= 5) on the cycle of :mod:`devices._ils`, evaluated before anything moves.

A sequential k-opt move cuts hops (t1, t2), (t3, t4), ..., (t2k-1, t2k) and adds (t2, t3),
(t4, t5), ..., (t2k, t1), as in Lin and Kernighan's and Helsgaun's (LKH) searches. Here every
end point has exactly one hop (its other neighbour on the cycle is its own path's other end, an
edge no move may cut), so t2i follows from t2i-1 and the search only chooses each t2i+1, among
the near end points of t2i and the free end, while the partial gain stays positive. Whether the
result is one cycle is decided from the 2k end points' places alone; only the best closing move
is made, as at most 2 (k - 1) reversals of whole runs, noted in the journal for undoing.
"""

from __future__ import annotations

import numpy as np

from devices._cycle import EPS, _d, _push, _rev_items, _reverse, _w
from devices._tour import _log


def _hop_partner(t, pos, e, m):
    """The end point at the other side of e's hop."""
    r = pos[e >> 1]
    if t[r] == e:  # an entry: the hop comes from the exit before it
        return t[_w(r - 1, m)] ^ 1
    return t[_w(r + 1, m)]


def _epos(t, pos, e):
    """e's place along the cycle of end points: 2 r for the entry of position r, 2 r + 1 for
    its exit."""
    r = pos[e >> 1]
    return 2 * r if t[r] == e else 2 * r + 1


def _segments(t, pos, T, n2, srt, other, seg, low):
    """For the end points T[:n2] (hops T[2j], T[2j + 1] cut): ``srt`` their indices in cycle
    order, rotated to start at a cut hop; ``other[x]`` the far end of x's run (the stretch
    between two cuts); ``seg[x]`` that run's rank along the cycle; ``low[x]`` whether x is the
    run's first end point."""
    P = other  # holds the places while sorting (no allocation: this runs for every closing)
    for x in range(n2):
        P[x] = _epos(t, pos, T[x])
        srt[x] = x
    for x in range(1, n2):  # insertion sort: n2 <= 10
        v = srt[x]
        y = x - 1
        while y >= 0 and P[srt[y]] > P[v]:
            srt[y + 1] = srt[y]
            y -= 1
        srt[y + 1] = v
    rot = 0 if (srt[0] >> 1) == (srt[1] >> 1) else 1
    k = n2 // 2
    for q in range(k):
        u = srt[(2 * q + 1 + rot) % n2]
        v = srt[(2 * q + 2 + rot) % n2]
        other[u] = v
        other[v] = u
        seg[u] = q
        seg[v] = q
        low[u] = True
        low[v] = False
    return rot


def _one_cycle(t, pos, T, n2, srt, other, seg, low):
    """Whether cutting the hops of T[:n2] and adding (T[1], T[2]), ..., (T[n2 - 1], T[0])
    leaves one cycle."""
    rot = _segments(t, pos, T, n2, srt, other, seg, low)
    start = srt[(1 + rot) % n2]
    x = start
    count = 0
    while True:
        y = other[x]
        count += 1
        x = (y + 1) % n2 if y & 1 else (y - 1 + n2) % n2  # the added edge's other end
        if x == start or count > n2:
            break
    return count == n2 // 2


def _apply_kopt(t, pos, T, n2, jr, jlen, queue, qlen, queued):
    """Make the k-opt move of T[:n2] (known to leave one cycle) by reversing whole runs: the
    runs' new order read off the added edges, reached from the old one by sorting the signed
    permutation with reversals (at most two for each run but the first). Returns qlen."""
    m = len(t)
    srt = np.empty(n2, np.int64)
    other = np.empty(n2, np.int64)
    seg = np.empty(n2, np.int64)
    low = np.empty(n2, np.bool_)
    rot = _segments(t, pos, T, n2, srt, other, seg, low)
    k = n2 // 2
    lo = np.empty(k, np.int64)  # each run's first and last end point, in the old order
    hi = np.empty(k, np.int64)
    ln = np.empty(k, np.int64)  # its length in items
    for q in range(k):
        lo[q] = T[srt[(2 * q + 1 + rot) % n2]]
        hi[q] = T[srt[(2 * q + 2 + rot) % n2]]
        ln[q] = ((_epos(t, pos, hi[q]) - _epos(t, pos, lo[q])) % (2 * m) + 1) // 2
    want = np.empty(k, np.int64)  # the new order: run ids, + 1, negative when reversed
    x = srt[(1 + rot) % n2]
    for j in range(k):
        want[j] = (seg[x] + 1) if low[x] else -(seg[x] + 1)
        y = other[x]
        x = (y + 1) % n2 if y & 1 else (y - 1 + n2) % n2
    cur = np.empty(k, np.int64)
    for q in range(k):
        cur[q] = q + 1
    for j in range(1, k):
        for it in range(2):
            if cur[j] == want[j]:
                break
            if it == 0:
                l2 = j
                while abs(cur[l2]) != abs(want[j]):
                    l2 += 1
            else:
                l2 = j  # right run, wrong way round
            a = cur[j]
            b = cur[l2]
            ua = lo[a - 1] if a > 0 else hi[-a - 1]
            vb = hi[b - 1] if b > 0 else lo[-b - 1]
            total = 0
            for r in range(j, l2 + 1):
                total += ln[abs(cur[r]) - 1]
            _rev_items(t, pos, ua, vb, total, jr, jlen)
            for r in range((l2 - j + 1) // 2):
                c = cur[j + r]
                cur[j + r] = -cur[l2 - r]
                cur[l2 - r] = -c
            if (l2 - j + 1) & 1:
                cur[j + (l2 - j) // 2] = -cur[j + (l2 - j) // 2]
    for x in range(n2):
        qlen = _push(queue, qlen, queued, T[x] >> 1)
    return qlen


def _kopt(t, pos, X, Y, nb, free, i, kmax, breadth, evals, jr, jlen, queue, qlen, queued):
    """Best improving sequential k-opt move (k = 2 .. ``kmax`` <= 5) that cuts hop i, with
    ``breadth[l]`` near end points tried at level l; made if found.

    With ``breadth[6]`` = c > 0 and no improving move, the search chains as LK and LKH do: it
    makes the closable move of the two deepest levels with the largest partial gain, then
    searches on from that move's closing hop (t1 kept, the partial gain carried), up to c
    times. As in LKH, a step may only end by cutting a hop the chain has not added, else the
    greedy steps wander off on the chain's own hops. A chain that ends no shorter is undone
    (cycle and queue as before). Returns (gain, qlen, evals)."""
    m = len(t)
    T = np.empty(10, np.int64)
    best_t = np.empty(10, np.int64)
    open_t = np.empty(10, np.int64)
    G = np.empty(6)
    ci = np.empty(6, np.int64)
    srt = np.empty(10, np.int64)
    other = np.empty(10, np.int64)
    seg = np.empty(10, np.int64)
    low = np.empty(10, np.bool_)
    chain = breadth[6]
    cj = np.zeros((8 * (chain + 1) + 8, 5), np.int64)
    added = np.empty((5 * chain + 5, 2), np.int64)  # hops the chain has added
    n_added = 0
    cjlen = np.zeros(1, np.int64)
    best = EPS
    best_n = 0
    width = nb.shape[1]
    steps = 0
    g0 = 0.0
    qlen0 = qlen
    while True:
        open_g = 0.0
        open_n = 0
        for side in range(2):
            if steps == 0:
                a = t[i] ^ 1
                b = t[_w(i + 1, m)]
                if side == 1:
                    a, b = b, a
                G[0] = _d(X, Y, free, a, b)
                if G[0] <= EPS:
                    return 0.0, qlen, evals
            else:
                if side == 1:
                    break
                a = T[0]
                b = _hop_partner(t, pos, a, m)
                G[0] = g0
            T[0] = a
            T[1] = b
            lev = 1
            ci[1] = -1  # -1: the free end; then the near end points in order
            while lev >= 1:
                t2 = T[2 * lev - 1]
                moved = False
                while ci[lev] < breadth[lev] and ci[lev] < width:
                    idx = ci[lev]
                    ci[lev] += 1
                    if idx < 0:
                        c = free
                        if t2 == free:
                            continue
                    else:
                        c = nb[t2, idx]
                        if c < 0:
                            break
                    evals += 1
                    g = G[lev - 1] - _d(X, Y, free, t2, c)
                    if g <= EPS:
                        if idx < 0:
                            continue
                        break
                    if c == (t2 ^ 1):
                        continue
                    c2 = _hop_partner(t, pos, c, m)
                    dup = False
                    for x in range(2 * lev):
                        if T[x] == c or T[x] == c2:
                            dup = True
                            break
                    if dup:
                        continue
                    T[2 * lev] = c
                    T[2 * lev + 1] = c2
                    G[lev] = g + _d(X, Y, free, c, c2)
                    n2 = 2 * lev + 2
                    if c2 != (T[0] ^ 1):
                        gain = G[lev] - _d(X, Y, free, c2, T[0])
                        cont = steps < chain and lev + 2 >= kmax and G[lev] > open_g
                        if cont:  # go on only by cutting a hop the chain has not added (LKH)
                            for x in range(n_added):
                                if (added[x, 0] == c and added[x, 1] == c2) or (
                                    added[x, 0] == c2 and added[x, 1] == c
                                ):
                                    cont = False
                                    break
                        if (gain > best or cont) and _one_cycle(
                            t, pos, T, n2, srt, other, seg, low
                        ):
                            if gain > best:
                                best = gain
                                best_n = n2
                                for x in range(n2):
                                    best_t[x] = T[x]
                            if cont:
                                open_g = G[lev]
                                open_n = n2
                                for x in range(n2):
                                    open_t[x] = T[x]
                    if lev + 1 < kmax:
                        lev += 1
                        ci[lev] = -1
                        moved = True
                        break
                if not moved:
                    lev -= 1
        if best_n > 0 or open_n == 0 or steps >= chain:
            break
        # no step shorter yet: make the most promising one and search on from its closing hop
        qlen = _apply_kopt(t, pos, open_t, open_n, cj, cjlen, queue, qlen, queued)
        for x in range(1, open_n, 2):
            added[n_added, 0] = open_t[x]
            added[n_added, 1] = open_t[(x + 1) % open_n]
            n_added += 1
        T[0] = open_t[0]
        g0 = open_g
        steps += 1
    if best_n == 0:
        for k in range(cjlen[0] - 1, -1, -1):  # the chain ended no shorter: undo it
            _reverse(t, pos, pos[cj[k, 1]], cj[k, 2])
        for k in range(qlen0, qlen):  # nor is anything queued for it
            queued[queue[k]] = False
        return 0.0, qlen0, evals
    qlen = _apply_kopt(t, pos, best_t, best_n, cj, cjlen, queue, qlen, queued)
    for k in range(cjlen[0]):
        _log(jr, jlen, cj[k, 0], cj[k, 1], cj[k, 2], cj[k, 3], cj[k, 4])
    return best, qlen, evals
