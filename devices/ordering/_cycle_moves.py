"""The cycle of :mod:`_cycle_search`: distances between end points, runs reversed or moved in place.

``t[i]`` (i = 0 .. m - 1, cyclic) is the end point id by which the item at position i is
entered (left by ``t[i] ^ 1``); ``pos[p]`` is the position of item p. Hop h joins the exit of
position h to the entry of h + 1. ``hop[e]`` is the end point at the other side of e's hop and
``hlen[e]`` that hop's length, or ``UNKNOWN`` (-1) until someone asks (:func:`hop_arrays`);
every move here keeps both, so the k-opt's innermost loop reads a hop in one load instead of
three dependent ones (pos, t, t) and a square root. ``X``,
``Y``: the end points' coordinates; ``free``: the id of the free end, at zero distance from
everything. Plain Python over numpy arrays, compiled by numba with the search that calls them
(:func:`_cycle_search.compiled`).
"""

from __future__ import annotations

import numpy as np

from devices.ordering._shared import _swap_flipped, log_move

UNKNOWN = -1.0  # in hlen: the hop's length not measured yet


def _d(X, Y, free, a, b):
    """Distance between end points a and b (zero to or from the free end)."""
    if a == free or b == free:
        return 0.0
    dx = X[a] - X[b]
    dy = Y[a] - Y[b]
    return np.sqrt(dx * dx + dy * dy)


def _w(x, m):
    """x wrapped into 0 .. m - 1, for x in -m .. 2m - 1 (cheaper than %)."""
    if x >= m:
        return x - m
    if x < 0:
        return x + m
    return x


def _hop_ends(t, h, m):
    """The two end points of hop h: the exit of position h and the entry of h + 1."""
    return t[h] ^ 1, t[_w(h + 1, m)]


def hop_arrays(t):
    """``hop`` ((2m,) int64) and ``hlen`` ((2m,) float64, all -1: no length known yet) for
    the cycle ``t`` of m items."""
    m = len(t)
    hop = np.empty(2 * m, np.int64)
    hlen = np.full(2 * m, UNKNOWN)
    for h in range(m):
        _rehop(t, hop, hlen, h, m)
    return hop, hlen


def _reverse(t, pos, hop, hlen, i, length):
    """Reverse the ``length`` positions from i on (cyclic), flipping every item; ``hop`` and
    ``hlen`` kept."""
    m = len(t)
    j = (i + length - 1) % m
    i0 = i
    j0 = j
    for _ in range(length // 2):
        _swap_flipped(t, pos, i, j)
        i += 1
        if i == m:
            i = 0
        j -= 1
        if j < 0:
            j = m - 1
    if length & 1:
        t[i] ^= 1
    # only the hops at the two ends changed: inside, each still joins the same end points
    _rehop(t, hop, hlen, i0 - 1, m)
    _rehop(t, hop, hlen, j0, m)


def _join(hop, hlen, u, v, length):
    """Note end points u and v as the two ends of one hop of ``length`` (or a marker)."""
    hop[u] = v
    hop[v] = u
    hlen[u] = length
    hlen[v] = length


def _rehop(t, hop, hlen, h, m):
    """Note hop h (exit of position h to the entry of h + 1; h in -1 .. m - 1) in ``hop``,
    its length not known."""
    u, v = _hop_ends(t, _w(h, m), m)
    _join(hop, hlen, u, v, UNKNOWN)


def two_opt_move(t, pos, hop, hlen, i, j):
    """Replace hops i and j (i != j) by the two that reverse the items i + 1 .. j (cyclic);
    the shorter side of the cycle is the one reversed. Returns (start, length) reversed."""
    m = len(t)
    length = (j - i) % m
    if 2 * length <= m:
        start = (i + 1) % m
    else:
        start = (j + 1) % m
        length = m - length
    _reverse(t, pos, hop, hlen, start, length)
    return start, length


def or_move(t, pos, hop, hlen, s, k, c, flip, buf):
    """Move the k items from position s on (cyclic) into hop c (between positions c, c + 1;
    c not in s - 1 .. s + k - 1), reversed and flipped if ``flip``. Shifts the shorter of the
    two stretches between the run and the hop; ``hop`` and ``hlen`` kept. Returns the run's
    new first position."""
    m = len(t)
    gx = t[_w(s - 1, m)] ^ 1
    gy = t[(s + k) % m]
    for r in range(k):
        buf[r] = t[(s + k - 1 - r) % m] ^ 1 if flip else t[(s + r) % m]
    fwd = (c - (s + k - 1)) % m  # items between the run's end and the hop, going forward
    back = m - k - fwd  # ... and between the hop and the run's start, going back
    if fwd <= back:  # shift those fwd items back by k, the run after them
        q = s
        src = (s + k) % m
        for _ in range(fwd):
            x = t[src]
            t[q] = x
            pos[x >> 1] = q
            q += 1
            if q == m:
                q = 0
            src += 1
            if src == m:
                src = 0
        new = q
    else:  # shift the back items forward by k, the run before them
        q = (s + k - 1) % m
        src = (s - 1) % m
        for _ in range(back):
            x = t[src]
            t[q] = x
            pos[x >> 1] = q
            q -= 1
            if q < 0:
                q = m - 1
            src -= 1
            if src < 0:
                src = m - 1
        new = (q - k + 1) % m
    q = new
    for r in range(k):
        t[q] = buf[r]
        pos[buf[r] >> 1] = q
        q += 1
        if q == m:
            q = 0
    _join(hop, hlen, gx, gy, UNKNOWN)  # the gap the run left, closed
    _rehop(t, hop, hlen, new - 1, m)
    _rehop(t, hop, hlen, _w(new + k - 1, m), m)
    return new


def _hop_at(t, pos, c, m):
    """The hop with end point c (hop h joins the exit of position h to the entry of h + 1)."""
    r = pos[c >> 1]
    if t[r] == c:
        return _w(r - 1, m)
    return r


def _log_or_move(jr, jlen, flips, flip, item, k, before):
    """Note in the journal (:func:`_shared.log_move`, kind 1) that the run of k items now first at
    ``item`` was moved from before the item ``before``, and whether it was flipped."""
    if jlen[0] >= 0 and jlen[0] < len(jr):
        flips[jlen[0]] = flip
    log_move(jr, jlen, 1, item, k, before, 0)


def _rev_items(t, pos, hop, hlen, ua, vb, length, jr, jlen):
    """Reverse the run of ``length`` items entered at end point ua and left at vb, whichever
    way the array holds it now (the end point ids say which), noting it for undoing."""
    m = len(t)
    pu = pos[ua >> 1]
    pv = pos[vb >> 1]
    if t[pu] == ua:  # held forward: positions pu .. pv
        st, ln = two_opt_move(t, pos, hop, hlen, _w(pu - 1, m), pv)
    else:  # held backward: positions pv .. pu
        st, ln = two_opt_move(t, pos, hop, hlen, _w(pv - 1, m), pu)
    if ln != length and ln != m - length:
        raise AssertionError("run not where expected")
    log_move(jr, jlen, 0, t[st] >> 1, ln, 0, 0)
