"""The local moves of the cyclic search at one item: 2-opt, Or-opt and 3-opt on the cycle of
:mod:`_cycle_search` (its arrays as described there), each made at once when it improves, noted
in the journal and the items around it queued. Plain Python over numpy arrays, compiled with
the search that calls them.
"""

from __future__ import annotations

from devices.ordering._cycle_moves import (
    _d,
    _hop_at,
    _hop_ends,
    _log_or_move,
    _rev_items,
    _w,
    or_move,
    two_opt_move,
)
from devices.ordering._shared import EPS, _push, log_move


def _three_opt(t, pos, hop, hlen, X, Y, nb, free, rev, i, k3, evals, jr, jlen, queue, qlen, queued):
    """Best improving sequential 3-opt move with hop i among the three hops cut: hop i is
    replaced by one from either of its ends t2 to a near end point (which cuts a second hop),
    a third hop is cut next to an end point near one of the loose ends (or at the free end);
    the two runs between the cuts are swapped, reversed or both, whichever is shortest
    (without reversal: only swapped). Returns (gain, qlen, evals); gain 0: no move."""
    m = len(t)
    d_i = _d(X, Y, free, t[i] ^ 1, t[_w(i + 1, m)])
    if d_i <= EPS:
        return 0.0, qlen, evals
    hf = _hop_at(t, pos, free, m)  # the hop at the free end
    best = EPS
    bx = by = bz = bkind = -1
    for side in range(2):
        if side == 0:
            t2 = t[i] ^ 1
            t1 = t[_w(i + 1, m)]
        else:
            t2 = t[_w(i + 1, m)]
            t1 = t[i] ^ 1
        for n1 in range(k3):
            c = nb[t2, n1]
            if c < 0:
                break
            evals += 1
            g1 = d_i - _d(X, Y, free, c, t2)
            if g1 <= EPS:
                break
            j = _hop_at(t, pos, c, m)
            if j == i:
                continue
            t4 = t[j] ^ 1 if t[_w(j + 1, m)] == c else t[_w(j + 1, m)]
            g2 = g1 + _d(X, Y, free, t[j] ^ 1, t[_w(j + 1, m)])
            for end in range(3):
                tt = t4 if end == 0 else t1
                for n2 in range(k3 if end < 2 else 1):
                    if end < 2:
                        c2 = nb[tt, n2]
                        if c2 < 0:
                            break
                        evals += 1
                        if _d(X, Y, free, c2, tt) >= g2:
                            break
                        k = _hop_at(t, pos, c2, m)
                    else:
                        evals += 1
                        k = hf
                    if k == i or k == j:
                        continue
                    # the three hops in cycle order from i
                    oj = _w(j - i, m)
                    ok = _w(k - i, m)
                    x = i
                    if oj < ok:
                        y, z = j, k
                    else:
                        y, z = k, j
                    gain, kind = _reconnect(t, X, Y, free, x, y, z, m, rev)
                    if gain > best:
                        best, bx, by, bz, bkind = gain, x, y, z, kind
    if bx < 0:
        return 0.0, qlen, evals
    # the runs S1 = x+1 .. y (entered at b, left at c) and S2 = y+1 .. z (d to e)
    b = t[_w(bx + 1, m)]
    c = t[by] ^ 1
    d = t[_w(by + 1, m)]
    e = t[bz] ^ 1
    l1 = _w(by - bx, m)
    l2 = _w(bz - by, m)
    for it in (t[bx], b, c, d, e, t[_w(bz + 1, m)]):
        qlen = _push(queue, qlen, queued, it >> 1)
    if bkind == 3:  # S1' S2'
        _rev_items(t, pos, hop, hlen, b, c, l1, jr, jlen)
        _rev_items(t, pos, hop, hlen, d, e, l2, jr, jlen)
    else:  # reverse S1 S2 whole: S2' (e to d) S1' (c to b); then unreverse what should not be
        _rev_items(t, pos, hop, hlen, b, e, l1 + l2, jr, jlen)
        if bkind == 0 or bkind == 2:  # S2 wanted forward
            _rev_items(t, pos, hop, hlen, e, d, l2, jr, jlen)
        if bkind == 0 or bkind == 1:  # S1 wanted forward
            _rev_items(t, pos, hop, hlen, c, b, l1, jr, jlen)
    return best, qlen, evals


def _reconnect(t, X, Y, free, x, y, z, m, rev):
    """Best way to cut hops x, y, z (in cycle order) and reconnect the runs S1 = x+1 .. y and
    S2 = y+1 .. z: 0: S2 S1, 1: S2' S1, 2: S2 S1', 3: S1' S2' (' = reversed; only 0 without
    reversal). Returns (gain, kind)."""
    a, b = _hop_ends(t, x, m)
    c, d = _hop_ends(t, y, m)
    e, f = _hop_ends(t, z, m)
    old = _d(X, Y, free, a, b) + _d(X, Y, free, c, d) + _d(X, Y, free, e, f)
    ad = _d(X, Y, free, a, d)
    cf = _d(X, Y, free, c, f)
    best = old - (ad + _d(X, Y, free, e, b) + cf)
    kind = 0
    if rev:
        g = old - (_d(X, Y, free, a, e) + _d(X, Y, free, d, b) + cf)
        if g > best:
            best, kind = g, 1
        g = old - (ad + _d(X, Y, free, e, c) + _d(X, Y, free, b, f))
        if g > best:
            best, kind = g, 2
        g = old - (_d(X, Y, free, a, c) + _d(X, Y, free, b, e) + _d(X, Y, free, d, f))
        if g > best:
            best, kind = g, 3
    return best, kind


def _near(X, Y, free, nb, pos, a, b, end, nth, bound, evals):
    """The ``nth`` near end point c of a (``end`` 0) or b (1), if nearer than ``bound``: (c,
    its distance, its item's position, evals); c = -1 where the scan ends (the list ended,
    or c is no nearer). Every c tried counts as an evaluation."""
    u = a if end == 0 else b
    c = nb[u, nth]
    if c < 0:
        return -1, 0.0, -1, evals
    duc = _d(X, Y, free, u, c)
    if duc >= bound:
        return -1, duc, -1, evals + 1
    return c, duc, pos[c >> 1], evals + 1


def _make_two_opt(t, pos, hop, hlen, i, j, jr, jlen, queue, qlen, queued, u, v):
    """Make the 2-opt move on hops i and j (:func:`_cycle_moves.two_opt_move`), note it and
    queue the items at its four ends: those of hop i, then u's and v's (hop j's ends).
    Returns qlen."""
    m = len(t)
    a = t[i] ^ 1
    b = t[_w(i + 1, m)]
    st, ln = two_opt_move(t, pos, hop, hlen, i, j)
    log_move(jr, jlen, 0, t[st] >> 1, ln, 0, 0)
    qlen = _push(queue, qlen, queued, a >> 1)
    qlen = _push(queue, qlen, queued, b >> 1)
    qlen = _push(queue, qlen, queued, u >> 1)
    return _push(queue, qlen, queued, v >> 1)


def _two_opt_at(t, pos, hop, hlen, X, Y, nb, free, q, queue, qlen, queued, evals, jr, jlen):
    """The first improving 2-opt move on one of the two hops at position q (hop i: exit of i
    -> entry of i + 1), made. Returns (gain, qlen, evals); gain 0: no move."""
    m = len(t)
    for side in range(2):
        i = _w(q - 1, m) if side == 0 else q
        i1 = _w(i + 1, m)
        a = t[i] ^ 1
        b = t[i1]
        dab = _d(X, Y, free, a, b)
        if dab <= EPS:
            continue
        for end in range(2):
            for nth in range(nb.shape[1]):
                c, duc, j, evals = _near(X, Y, free, nb, pos, a, b, end, nth, dab, evals)
                if c < 0:
                    break
                if end == 0:  # new hop a -> c, c the exit of j: reverse i + 1 .. j
                    if t[j] == c or j == i:
                        continue
                    h = j
                    x = t[_w(j + 1, m)]
                    gain = dab + _d(X, Y, free, c, x) - duc - _d(X, Y, free, b, x)
                else:  # new hop b <- c, c the entry of j: reverse i + 1 .. j - 1
                    if t[j] != c or j == i1:
                        continue
                    h = _w(j - 1, m)
                    x = t[h] ^ 1
                    gain = dab + _d(X, Y, free, x, c) - duc - _d(X, Y, free, a, x)
                if gain > EPS:
                    qlen = _make_two_opt(
                        t, pos, hop, hlen, i, h, jr, jlen, queue, qlen, queued, c, x
                    )
                    return gain, qlen, evals
    return 0.0, qlen, evals


def _or_opt_at(
    t, pos, hop, hlen, X, Y, nb, free, rev, q, queue, qlen, queued, evals, jr, jlen, flips, buf
):
    """The best improving Or-opt move of the first run of 1 to 3 items starting or ending at
    position q that has one: the run moved into a hop near one of its ends, flipped where that
    is shorter and allowed. Returns (gain, qlen, evals); gain 0: no move."""
    m = len(t)
    for variant in range(5):
        k = 1 + (variant + 1) // 2  # 1, 2, 2, 3, 3
        s = q if variant % 2 == 1 or variant == 0 else _w(q - k + 1, m)
        if k >= m - 2:
            continue
        e = _w(s + k - 1, m)
        sp = _w(s - 1, m)
        en = _w(e + 1, m)
        a = t[s]  # the run's entry ...
        b = t[e] ^ 1  # ... and exit
        x = t[sp] ^ 1
        y = t[en]
        remove = _d(X, Y, free, x, a) + _d(X, Y, free, b, y) - _d(X, Y, free, x, y)
        if remove <= EPS:
            continue
        best = EPS
        bc = -1
        bflip = False
        for end in range(2):
            for nth in range(nb.shape[1]):
                c, duc, r, evals = _near(X, Y, free, nb, pos, a, b, end, nth, remove, evals)
                if c < 0:
                    break
                if _w(r - s, m) < k:
                    continue
                if t[r] == c:  # c is an entry: the run goes into hop r - 1, ending at c
                    h = _w(r - 1, m)
                    flip = end == 0
                    w = t[h] ^ 1
                    add = duc + _d(X, Y, free, w, b if end == 0 else a) - _d(X, Y, free, w, c)
                else:  # c is an exit: the run goes into hop r, starting at c
                    h = r
                    flip = end == 1
                    w = t[_w(r + 1, m)]
                    add = duc + _d(X, Y, free, b if end == 0 else a, w) - _d(X, Y, free, c, w)
                if h == sp or h == e or (flip and not rev):
                    continue
                if remove - add > best:
                    best = remove - add
                    bc = h
                    bflip = flip
        if bc >= 0:
            hn = _w(bc + 1, m)
            qlen = _push(queue, qlen, queued, t[sp] >> 1)
            qlen = _push(queue, qlen, queued, t[en] >> 1)
            qlen = _push(queue, qlen, queued, t[bc] >> 1)
            qlen = _push(queue, qlen, queued, t[hn] >> 1)
            before = t[en] >> 1
            for r in range(k):
                qlen = _push(queue, qlen, queued, t[_w(s + r, m)] >> 1)
            new = or_move(t, pos, hop, hlen, s, k, bc, bflip, buf)
            _log_or_move(jr, jlen, flips, bflip, t[new] >> 1, k, before)
            return best, qlen, evals
    return 0.0, qlen, evals
