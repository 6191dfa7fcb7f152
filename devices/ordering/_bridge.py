"""Non-sequential moves on the cycle of :mod:`_cycle_search`: a cut into two cycles, then a bridge.

No sequential k-opt move (:mod:`_kopt`) reaches a double bridge: its cut and added
hops form two alternating cycles, not one. Where the cycle passes one place twice in the same
direction, cutting hops a -> b and c -> d there and adding a - d and c - b is shorter but leaves
two cycles, b .. c and d .. a. A second exchange, one hop e -> f of the one and one g -> h of
the other, joins them again: e - h and g - f give the double bridge, e - g and f - h two 2-opt
moves that are each feasible. The whole move is kept when the four exchanges together are
shorter. This is the first of the non-sequential moves of Helsgaun's LKH (its Gain23), which
finds them by trying the bridge from every hop of the smaller of the two cycles; so does
:func:`bridge_move`, over at most ``scan`` hops.
"""

from __future__ import annotations

from devices.ordering._cycle_moves import _d, _rev_items, _w
from devices.ordering._shared import EPS, _push


def bridge_move(t, pos, hop, hlen, X, Y, nb, free, i, scan, evals, jr, jlen, queue, qlen, queued):
    """Find and make an improving non-sequential 4-opt move whose split cuts hop i (see the
    module's text), scanning at most ``scan`` hops of the smaller cycle for the bridge; the
    first improving one found is made. Returns (gain, qlen, evals); gain 0: no move."""
    m = len(t)
    a = t[i] ^ 1
    b = t[_w(i + 1, m)]
    dab = _d(X, Y, free, a, b)
    if dab <= EPS:
        return 0.0, qlen, evals
    width = nb.shape[1]
    for side in range(2):
        s2 = b if side == 0 else a
        n1 = 0
        while n1 <= width:  # the near end points (nearest first), then the free end
            s3 = nb[s2, n1] if n1 < width else free
            n1 += 1
            if s3 < 0 or s3 == free and n1 <= width:
                continue
            evals += 1
            d23 = _d(X, Y, free, s2, s3)
            if dab - d23 <= EPS:  # the rest of the list is farther: the free end next
                n1 = max(n1, width)
                continue
            r = pos[s3 >> 1]
            if side == 0:  # s3 must be the exit c of the item before the second hop
                if t[r] == s3:
                    continue
                j = r
            else:  # ... or its entry d
                if t[r] != s3:
                    continue
                j = _w(r - 1, m)
            if j == i:
                continue
            c = t[j] ^ 1
            d = t[_w(j + 1, m)]
            g = dab + _d(X, Y, free, c, d) - _d(X, Y, free, a, d) - _d(X, Y, free, c, b)
            if g <= EPS:
                continue
            l1 = _w(j - i, m)  # items in the cycle b .. c; the other, d .. a, has m - l1
            if l1 < 2 or m - l1 < 2:
                continue
            gain, e, f, u, v, evals = _bridge_scan(t, pos, X, Y, nb, free, i, j, g, scan, evals)
            if gain > 0.0:
                qlen = _make_bridge(
                    t, pos, hop, hlen, i, j, e, f, u, v, jr, jlen, queue, qlen, queued
                )
                return gain, qlen, evals
    return 0.0, qlen, evals


def _bridge_scan(t, pos, X, Y, nb, free, i, j, g, scan, evals):
    """For the split of hops i and j (gain g > 0): the first hop of the smaller cycle and hop
    of the other whose exchange joins the two and gains more than the split lost. Returns
    (gain, e, f, u, v, evals): hop e -> f of the cycle b .. c, the added edges e - u and f - v
    (u, v the other hop's two end points); gain 0: none."""
    m = len(t)
    l1 = _w(j - i, m)
    if l1 <= m - l1:  # scan the hops inside b .. c, look for the other end in d .. a
        first, count, o_first, o_len = i + 1, l1 - 1, j + 1, m - l1
    else:
        first, count, o_first, o_len = j + 1, m - l1 - 1, i + 1, l1
    width = nb.shape[1]
    for x in range(min(count, scan)):
        h = _w(first + x, m)
        p = t[h] ^ 1
        q = t[_w(h + 1, m)]
        g0 = g + _d(X, Y, free, p, q)
        for end in range(2):
            t2 = p if end == 0 else q
            t1 = q if end == 0 else p
            n1 = 0
            while n1 <= width:
                t3 = nb[t2, n1] if n1 < width else free
                n1 += 1
                if t3 < 0 or t3 == free and n1 <= width:
                    continue
                evals += 1
                g1 = g0 - _d(X, Y, free, t2, t3)
                if g1 <= EPS:
                    n1 = max(n1, width)
                    continue
                r = pos[t3 >> 1]
                if _w(r - o_first, m) >= o_len:
                    continue  # not in the other cycle
                if t[r] == t3:  # t3 an entry: its hop comes from the exit before
                    k = _w(r - 1, m)
                    t4 = t[k] ^ 1
                else:
                    k = r
                    t4 = t[_w(r + 1, m)]
                if k == i or k == j:
                    continue  # a hop the split cut already
                gain = g1 + _d(X, Y, free, t3, t4) - _d(X, Y, free, t4, t1)
                if gain > EPS:
                    if l1 <= m - l1:
                        return gain, p, q, (t3 if end == 0 else t4), (t4 if end == 0 else t3), evals
                    # the scanned hop is the other cycle's: name the hops as the text does
                    e = t[k] ^ 1
                    f = t[_w(k + 1, m)]
                    u = t1 if e == t4 else t2  # e's added partner
                    v = t2 if e == t4 else t1
                    return gain, e, f, u, v, evals
    return 0.0, -1, -1, -1, -1, evals


def _make_bridge(t, pos, hop, hlen, i, j, e, f, u, v, jr, jlen, queue, qlen, queued):
    """Make the move: split at hops i (a -> b) and j (c -> d), bridge hop e -> f of b .. c to
    the hop of d .. a with the added edges e - u, f - v. With that hop g -> h the runs
    P1 = b .. e, P2 = f .. c, P3 = d .. g, P4 = h .. a become P1 P4 P3 P2 (u = h, the
    double bridge) or P1 P3' P4' P2 (u = g; ' reversed). Returns qlen."""
    m = len(t)
    a = t[i] ^ 1
    b = t[_w(i + 1, m)]
    c = t[j] ^ 1
    d = t[_w(j + 1, m)]
    k = pos[e >> 1]  # hop k is e -> f
    r = pos[u >> 1]
    lh = r if t[r] != u else _w(r - 1, m)  # hop lh is g -> h
    gg = t[lh] ^ 1
    hh = t[_w(lh + 1, m)]
    l2 = _w(j - k, m)
    l3 = _w(lh - j, m)
    l4 = _w(i - lh, m)
    if u == hh:  # P2 P3 P4 reversed whole, then each of them back
        _rev_items(t, pos, hop, hlen, f, a, l2 + l3 + l4, jr, jlen)
        _rev_items(t, pos, hop, hlen, a, hh, l4, jr, jlen)
        _rev_items(t, pos, hop, hlen, gg, d, l3, jr, jlen)
        _rev_items(t, pos, hop, hlen, c, f, l2, jr, jlen)
    else:  # P2 P3 -> P3' P2', then P2' P4 -> P4' P2
        _rev_items(t, pos, hop, hlen, f, gg, l2 + l3, jr, jlen)
        _rev_items(t, pos, hop, hlen, c, a, l2 + l4, jr, jlen)
    for x in (a, b, c, d, e, f, gg, hh):
        qlen = _push(queue, qlen, queued, x >> 1)
    return qlen
