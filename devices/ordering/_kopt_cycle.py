"""Which cycle a sequential k-opt move (:mod:`_kopt`) leaves, and making it.

A move is given by its 2k end points ``T[:2k]``: it cuts the hops (T[0], T[1]), (T[2], T[3]),
... and adds (T[1], T[2]), ..., (T[2k - 1], T[0]). Whether the result is one cycle is decided
from the end points' places along the cycle alone (:func:`_cuts`, :func:`_closes_once`); a move
that is is made as at most 2 (k - 1) reversals of whole runs (:func:`apply_kopt`), noted in
the journal for undoing. The cycle's arrays are those of :mod:`_cycle_search`.
"""

from __future__ import annotations

import numpy as np

from devices.ordering._cycle_moves import _rev_items, _w
from devices.ordering._shared import _push


def _epos(t, pos, e):
    """e's place along the cycle of end points: 2 r for the entry of position r, 2 r + 1 for
    its exit."""
    r = pos[e >> 1]
    return 2 * r + np.int64(t[r] != e)


def _cuts(P, n2, srt, other, seg, low):
    """For 2k end points at places P[:n2] along a cycle (hops 2j, 2j + 1 cut): ``srt`` their
    indices in cycle order, rotated to start at a cut hop; ``other[x]`` the far end of x's run
    (the stretch between two cuts); ``seg[x]`` that run's rank along the cycle; ``low[x]``
    whether x is the run's first end point. Returns the rotation. P may be ``other`` itself."""
    for x in range(n2):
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
        u = srt[_w(2 * q + 1 + rot, n2)]
        v = srt[_w(2 * q + 2 + rot, n2)]
        other[u] = v
        other[v] = u
        seg[u] = q
        seg[v] = q
        low[u] = True
        low[v] = False
    return rot


def _segments(t, pos, T, n2, srt, other, seg, low):
    """:func:`_cuts` for the end points T[:n2] of the cycle ``t``."""
    for x in range(n2):  # the places go in ``other`` (no allocation: this runs very often)
        other[x] = _epos(t, pos, T[x])
    return _cuts(other, n2, srt, other, seg, low)


def _joined(y, n2):
    """The index of the end point that the added edge (T[1], T[2]), ..., (T[n2 - 1], T[0])
    at index y joins to y."""
    # written without % (a division) or a branch (odd or even is a coin flip)
    return _w(y - 1 + 2 * (y & 1), n2)


def _closes_once(srt, other, n2, rot):
    """Whether the added edges (T[1], T[2]), ..., (T[n2 - 1], T[0]) join the runs of
    :func:`_cuts` into one cycle."""
    start = srt[1 + rot]  # n2 >= 4
    x = start
    count = 0
    while True:
        count += 1
        x = _joined(other[x], n2)
        if x == start or count > n2:
            break
    return count == n2 // 2


def _run_order(srt, other, seg, low, n2, rot, want):
    """The runs of :func:`_cuts` in the order the added edges join them (one cycle), into
    ``want``: run id + 1, negative where the run is passed from its last end point."""
    x = srt[1 + rot]  # n2 >= 4
    for j in range(n2 // 2):
        want[j] = (seg[x] + 1) if low[x] else -(seg[x] + 1)
        x = _joined(other[x], n2)


def one_cycle(t, pos, T, n2, srt, other, seg, low):
    """Whether cutting the hops of T[:n2] and adding (T[1], T[2]), ..., (T[n2 - 1], T[0])
    leaves one cycle."""
    rot = _segments(t, pos, T, n2, srt, other, seg, low)
    return _closes_once(srt, other, n2, rot)


def apply_kopt(t, pos, hop, hlen, T, n2, jr, jlen, queue, qlen, queued):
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
        lo[q] = T[srt[_w(2 * q + 1 + rot, n2)]]
        hi[q] = T[srt[_w(2 * q + 2 + rot, n2)]]
        ln[q] = ((_epos(t, pos, hi[q]) - _epos(t, pos, lo[q])) % (2 * m) + 1) // 2
    want = np.empty(k, np.int64)  # the new order
    _run_order(srt, other, seg, low, n2, rot, want)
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
            _rev_items(t, pos, hop, hlen, ua, vb, total, jr, jlen)
            for r in range((l2 - j + 1) // 2):
                c = cur[j + r]
                cur[j + r] = -cur[l2 - r]
                cur[l2 - r] = -c
            if (l2 - j + 1) & 1:
                cur[j + (l2 - j) // 2] = -cur[j + (l2 - j) // 2]
    for x in range(n2):
        qlen = _push(queue, qlen, queued, T[x] >> 1)
    return qlen
