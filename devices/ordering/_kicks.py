"""Kicks for the iterated search of :mod:`_cycle_search`: changes that leave a local optimum.

Each kick makes its moves on the cycle, notes them in the journal for undoing and queues the
items around them; the caller repairs the result with the local search and undoes the whole
unless the tour got shorter. Three kinds:

- :func:`_kick`: a double bridge on three short adjacent runs at a long hop.
- :func:`walk_kick`: a double bridge whose other three hops are found by random walks over
  the neighbour lists (Applegate, Cook and Rohe's chained LK): near in the plane, anywhere
  along the cycle.
- :func:`ruin_kick`: ruin and recreate (Schrimpf et al.): some dozens of items near one
  another in the plane taken out and put back one at a time, in random order, each at its
  cheapest hop next to one of its near end points. A whole area is rebuilt at once, so the
  repair starts from a different but locally sensible arrangement.
"""

from __future__ import annotations

import numpy as np

from devices.ordering._bridge import _make_bridge
from devices.ordering._cycle_moves import _d, _hop_at, _hop_ends, _log_or_move, _w, or_move
from devices.ordering._shared import _push, _randint, log_move


def _long_hop(t, X, Y, free, rng, tourney):
    """The longest of ``tourney`` random hops (its position)."""
    m = len(t)
    i = _randint(rng, 0, m)
    worst = _d(X, Y, free, t[i] ^ 1, t[_w(i + 1, m)])
    for _ in range(tourney - 1):
        p = _randint(rng, 0, m)
        h = _d(X, Y, free, t[p] ^ 1, t[_w(p + 1, m)])
        if h > worst:
            i, worst = p, h
    return i


def _kick(t, pos, hop, hlen, X, Y, free, rev, rng, longest, tourney, qlen, ws):
    """A double bridge S1 S2 S3 -> S3 S2 S1 (four hops change; S1 and S3 flipped at random
    where allowed) on three adjacent runs of 1 to 3 items, or half the time of 1 to
    ``longest``, at the longest of ``tourney`` random hops. The moves are noted in the
    journal and the items around queued (``ws``: the search's
    :func:`_cycle_search.workspace`, its queue holding ``qlen`` items). Returns (change in
    length, qlen, items moved)."""
    queue, queued, buf, jr, flips, jlen = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    m = len(t)
    lg = longest if _randint(rng, 0, 2) == 0 else min(3, longest)
    l1 = _randint(rng, 1, lg + 1)
    l2 = _randint(rng, 1, lg + 1)
    l3 = _randint(rng, 1, lg + 1)
    L = l1 + l2 + l3
    p1 = _randint(rng, 0, m)
    worst = _d(X, Y, free, t[_w(p1 - 1, m)] ^ 1, t[p1])
    for _ in range(tourney - 1):
        p = _randint(rng, 0, m)
        h = _d(X, Y, free, t[_w(p - 1, m)] ^ 1, t[p])
        if h > worst:
            p1, worst = p, h
    prev = t[_w(p1 - 1, m)] >> 1
    f1 = t[p1] >> 1
    f2 = t[(p1 + l1) % m] >> 1
    f3 = t[(p1 + l1 + l2) % m] >> 1
    old = 0.0
    for r in range(L + 1):
        old += _d(X, Y, free, t[(p1 - 1 + r) % m] ^ 1, t[(p1 + r) % m])
    fa = False
    fb = False
    if rev:
        fa = _randint(rng, 0, 2) == 1
        fb = _randint(rng, 0, 2) == 1
    jlen[0] = 0
    flips[0] = fa  # S1 S2 S3 -> S2 S3 S1
    new = or_move(t, pos, hop, hlen, pos[f1], l1, (pos[f3] + l3 - 1) % m, fa, buf)
    g1 = t[new] >> 1  # S1's first item now
    log_move(jr, jlen, 1, g1, l1, f2, 0)
    flips[1] = fb  # -> S3 S2 S1
    new = or_move(t, pos, hop, hlen, pos[f3], l3, _w(pos[f2] - 1, m), fb, buf)
    log_move(jr, jlen, 1, t[new] >> 1, l3, g1, 0)
    st = pos[prev]
    new_len = 0.0
    for r in range(L + 1):
        new_len += _d(X, Y, free, t[(st + r) % m] ^ 1, t[(st + r + 1) % m])
    for r in range(L + 2):
        qlen = _push(queue, qlen, queued, t[(st + r) % m] >> 1)
    return new_len - old, qlen, L


def walk_kick(t, pos, hop, hlen, X, Y, nb, free, rng, tourney, steps, qlen, ws):
    """A double bridge whose four hops are near one another in the plane, wherever they are
    along the cycle (the random-walk kick of Applegate, Cook and Rohe's chained LK): the
    longest of ``tourney`` random hops, and the hops reached by three random walks of
    ``steps`` steps over the neighbour lists from its end. The moves are noted in the
    journal from row ``jlen[0]`` on (the caller starts it; ``ws`` as in :func:`_kick`).
    Returns (change in length, qlen, cost), cost 0 when the walks found no four different
    hops (nothing moved)."""
    queue, queued, jr, jlen = ws[0], ws[1], ws[3], ws[5]
    m = len(t)
    i = _long_hop(t, X, Y, free, rng, tourney)
    width = min(5, nb.shape[1])
    hs = np.empty(4, np.int64)
    hs[0] = 0  # offsets along the cycle from hop i
    found = 1
    for _ in range(3):
        e = t[i] ^ 1
        for _ in range(steps):
            c = nb[e, _randint(rng, 0, width)]
            if c < 0:
                break
            e = c if _randint(rng, 0, 2) == 0 else c ^ 1
        h = _w(_hop_at(t, pos, e, m) - i, m)
        dup = False
        for x in range(found):
            if hs[x] == h:
                dup = True
        if not dup:
            hs[found] = h
            found += 1
    if found < 4:
        return 0.0, qlen, 0
    hs.sort()
    hi = i
    hk = _w(i + hs[1], m)
    hj = _w(i + hs[2], m)
    hl = _w(i + hs[3], m)
    old = 0.0
    a, b = _hop_ends(t, hi, m)
    c, d = _hop_ends(t, hj, m)
    e, f = _hop_ends(t, hk, m)
    g, h4 = _hop_ends(t, hl, m)
    old = _d(X, Y, free, a, b) + _d(X, Y, free, e, f) + _d(X, Y, free, c, d)
    old += _d(X, Y, free, g, h4)
    new = _d(X, Y, free, a, d) + _d(X, Y, free, c, b) + _d(X, Y, free, e, h4)
    new += _d(X, Y, free, g, f)
    qlen = _make_bridge(t, pos, hop, hlen, hi, hj, e, f, h4, g, jr, jlen, queue, qlen, queued)
    return new - old, qlen, 3 * steps + 4


def ruin_kick(t, pos, hop, hlen, X, Y, nb, free, rng, tourney, size, qlen, ws):
    """Take out up to ``size`` items near the longest of ``tourney`` random hops (breadth
    first over the neighbour lists) and put each back at its cheapest hop next to one of its
    near end points. The moves are noted in the journal from row ``jlen[0]`` on (the caller
    starts it; ``ws`` as in :func:`_kick`) and the items around queued. The workspace's
    ``ruin_items`` (at least ``size``) and ``mark`` ((m,) bool, all False) are scratch;
    ``mark`` is left all False. Returns (change in length, qlen, cost)."""
    ruin, mark = ws[6], ws[7]
    cnt = _ruin_area(t, X, Y, nb, free, rng, tourney, size, ruin, mark)
    delta, qlen, cost = _take_out(t, pos, hop, hlen, X, Y, free, cnt, qlen, ws)
    for r in range(cnt - 1, 0, -1):  # back in, in random order
        q = _randint(rng, 0, r + 1)
        tmp = ruin[r]
        ruin[r] = ruin[q]
        ruin[q] = tmp
    for r in range(cnt):
        delta, qlen, cost = _put_back(
            t, pos, hop, hlen, X, Y, nb, free, ruin[r], delta, qlen, cost, ws
        )
    return delta, qlen, cost


def _ruin_area(t, X, Y, nb, free, rng, tourney, size, ruin, mark):
    """Up to ``size`` items (never the dummy) breadth first over the neighbour lists from the
    longest of ``tourney`` random hops, into ``ruin`` and marked in ``mark``. Returns their
    count."""
    m = len(t)
    dummy = m - 1
    i = _long_hop(t, X, Y, free, rng, tourney)
    x0 = t[i] >> 1
    if x0 == dummy:
        x0 = t[_w(i + 1, m)] >> 1
    ruin[0] = x0
    mark[x0] = True
    cnt = 1
    head = 0
    while head < cnt and cnt < size:
        x = ruin[head]
        head += 1
        for e in (2 * x, 2 * x + 1):
            for r in range(nb.shape[1]):
                c = nb[e, r]
                if c < 0:
                    break
                y = c >> 1
                if y != dummy and not mark[y] and cnt < size:
                    ruin[cnt] = y
                    mark[y] = True
                    cnt += 1
    return cnt


def _move_one(t, pos, hop, hlen, X, Y, free, s, c, flip, delta, qlen, ws):
    """Move the item at position s into hop c (flipped if ``flip``), note it and queue the
    items that were on either side of it; ``delta`` grows by the hops its leaving closes
    and opens. Returns (its new position, delta, qlen)."""
    queue, queued, buf, jr, flips, jlen = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    m = len(t)
    a = t[_w(s - 1, m)] ^ 1
    b = t[_w(s + 1, m)]
    delta += _d(X, Y, free, a, b) - _d(X, Y, free, a, t[s]) - _d(X, Y, free, t[s] ^ 1, b)
    qlen = _push(queue, qlen, queued, a >> 1)
    qlen = _push(queue, qlen, queued, b >> 1)
    new = or_move(t, pos, hop, hlen, s, 1, c, flip, buf)
    _log_or_move(jr, jlen, flips, flip, t[new] >> 1, 1, b >> 1)
    return new, delta, qlen


def _take_out(t, pos, hop, hlen, X, Y, free, cnt, qlen, ws):
    """Move the ``cnt`` ruined items, in turn, next to the free end (beside the ones already
    there). Returns (change in length, qlen, cost)."""
    ruin = ws[6]
    m = len(t)
    dummy = m - 1
    delta = 0.0
    cost = 0
    for r in range(cnt):
        x = ruin[r]
        s = pos[x]
        pd = pos[dummy]
        c = _w(pd - 1, m) if t[pd] == free else pd  # the hop at the free end
        if c == s or c == _w(s - 1, m):
            continue  # already there
        w1 = t[c] ^ 1
        w2 = t[_w(c + 1, m)]
        add = _d(X, Y, free, w1, t[s]) + _d(X, Y, free, t[s] ^ 1, w2)
        cut = _d(X, Y, free, w1, w2)
        _, delta, qlen = _move_one(t, pos, hop, hlen, X, Y, free, s, c, False, delta, qlen, ws)
        delta += add
        delta -= cut
        cost += 1
    return delta, qlen, cost


def _put_back(t, pos, hop, hlen, X, Y, nb, free, x, delta, qlen, cost, ws):
    """Put the ruined item x back at its cheapest hop next to one of its near end points whose
    items are not waiting to go back (none: it stays at the free end) and unmark it. Returns
    (delta, qlen, cost) grown by what that changes."""
    queue, queued, mark = ws[0], ws[1], ws[7]
    m = len(t)
    s = pos[x]
    best = 1e300
    bh = -1
    bentry = -1
    for u in (2 * x, 2 * x + 1):
        for k in range(nb.shape[1]):
            c = nb[u, k]
            if c < 0:
                break
            cost += 1
            y = c >> 1
            if mark[y]:
                continue
            ry = pos[y]
            if t[ry] == c:  # c an entry: into the hop before it, leaving x at u
                h = _w(ry - 1, m)
                w = t[h] ^ 1
                if mark[w >> 1]:
                    continue
                add = _d(X, Y, free, w, u ^ 1) + _d(X, Y, free, u, c) - _d(X, Y, free, w, c)
                entry = u ^ 1
            else:  # c an exit: into the hop after it, entering x at u
                h = ry
                w = t[_w(ry + 1, m)]
                if mark[w >> 1]:
                    continue
                add = _d(X, Y, free, c, u) + _d(X, Y, free, u ^ 1, w) - _d(X, Y, free, c, w)
                entry = u
            if add < best:
                best = add
                bh = h
                bentry = entry
    mark[x] = False
    if bh < 0:
        return delta, qlen, cost  # nowhere near to go: it stays where it waits
    flip = t[s] != bentry
    new, delta, qlen = _move_one(t, pos, hop, hlen, X, Y, free, s, bh, flip, delta, qlen, ws)
    delta += best
    qlen = _push(queue, qlen, queued, x)
    qlen = _push(queue, qlen, queued, t[_w(new - 1, m)] >> 1)
    qlen = _push(queue, qlen, queued, t[_w(new + 1, m)] >> 1)
    return delta, qlen, cost
