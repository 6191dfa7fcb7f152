"""The virtual cycle of the chained k-opt (:mod:`_kopt`): a chain's steps made on a short list
of stretches of the real cycle, so that a step costs a few list entries instead of reversals of
long runs; only a chain that ends shorter is made for real.

``vs`` holds (sa, sb, sr, off) per stretch in cycle order: the places sa..sb of the real
cycle's end points (:func:`_kopt_cycle._epos`), read backward where sr, and ``off`` the
stretch's first virtual place; ``pidx`` the stretches by real place, for finding one.
"""

from __future__ import annotations

from devices.ordering._cycle_moves import _w
from devices.ordering._kopt_cycle import _cuts, _epos, _run_order


def _vpos(t, pos, e, vs, pidx, ns):
    """e's place on the virtual cycle."""
    p = _epos(t, pos, e)
    lo = 0
    hi = ns - 1
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if vs[pidx[mid], 0] <= p:
            lo = mid
        else:
            hi = mid - 1
    s = pidx[lo]
    if vs[s, 2]:
        return vs[s, 3] + vs[s, 1] - p
    return vs[s, 3] + p - vs[s, 0]


def _vstretch(v, vs, ns):
    """The stretch holding virtual place v."""
    lo = 0
    hi = ns - 1
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if vs[mid, 3] <= v:
            lo = mid
        else:
            hi = mid - 1
    return lo


def _vapply(t, pos, T, n2, vs, pidx, ns, nv, m2, P, srt, other, seg, low, runs):
    """Make the move of T[:n2] (one cycle) on the virtual cycle: its runs, in their new order
    and direction, cut out of the stretches into ``nv``, then copied back. ``P``, ``srt``,
    ``other``, ``seg``, ``low`` ((10,)) and ``runs`` ((3, 5)): scratch (this runs at every
    chain step, too often to allocate). Returns ns."""
    for x in range(n2):
        P[x] = _vpos(t, pos, T[x], vs, pidx, ns)
    rot = _cuts(P, n2, srt, other, seg, low)
    k = n2 // 2
    first = runs[0]  # each run's first and last virtual place
    last = runs[1]
    for q in range(k):
        first[q] = P[srt[_w(2 * q + 1 + rot, n2)]]
        last[q] = P[srt[_w(2 * q + 2 + rot, n2)]]
    want = runs[2]
    _run_order(srt, other, seg, low, n2, rot, want)
    cnt = 0
    for j in range(k):
        q = abs(want[j]) - 1
        start = cnt
        v = first[q]  # cut the run's pieces out, in virtual order
        while True:
            s = _vstretch(v, vs, ns)
            top = vs[s, 3] + vs[s, 1] - vs[s, 0]  # the stretch's last virtual place
            end = last[q] if (last[q] >= v and last[q] <= top) else top
            if vs[s, 2]:
                nv[cnt, 0] = vs[s, 1] - (end - vs[s, 3])
                nv[cnt, 1] = vs[s, 1] - (v - vs[s, 3])
            else:
                nv[cnt, 0] = vs[s, 0] + (v - vs[s, 3])
                nv[cnt, 1] = vs[s, 0] + (end - vs[s, 3])
            nv[cnt, 2] = vs[s, 2]
            cnt += 1
            if end == last[q]:
                break
            v = _w(end + 1, m2)
        if want[j] < 0:  # the run is passed the other way: its pieces reversed, each backward
            a = start
            b = cnt - 1
            while a < b:
                for c in range(3):
                    tmp = nv[a, c]
                    nv[a, c] = nv[b, c]
                    nv[b, c] = tmp
                a += 1
                b -= 1
            for c in range(start, cnt):
                nv[c, 2] = 1 - nv[c, 2]
    off = 0
    for c in range(cnt):
        vs[c, 0] = nv[c, 0]
        vs[c, 1] = nv[c, 1]
        vs[c, 2] = nv[c, 2]
        vs[c, 3] = off
        off += nv[c, 1] - nv[c, 0] + 1
        pidx[c] = c
    for c in range(1, cnt):  # by real place
        u = pidx[c]
        d = c - 1
        while d >= 0 and vs[pidx[d], 0] > vs[u, 0]:
            pidx[d + 1] = pidx[d]
            d -= 1
        pidx[d + 1] = u
    return cnt
