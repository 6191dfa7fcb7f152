"""The open order of :mod:`_open_search`: its arrays, and runs of it reversed or moved in place.

The order lives in one array over positions 0..n: ``ent[q]`` is the end point id by which the
path at position q ≥ 1 is entered (it is left by the other end, ``ent[q] ^ 1``); ``ent[0]`` is
the fixed start (the tool's position, id 2n). End point ids: ``2p`` is the start of path p,
``2p + 1`` its end, so position q holds path ``ent[q] >> 1``, drawn reversed when ``ent[q] & 1``;
``P[id]`` is the end point as a complex number (cheap distances; ``P[2n] = P[2n + 1]`` is the
start). ``pos[p]`` is the position of path p; ``nb[id]`` lists the ids nearest to an end point
(other paths' only, nearest first, -1 padded). One int array to permute keeps the long
reversals of the search cheap (they dominate its time). Hop x joins the exit of position x to
the entry of x + 1; the hop after the last position is free (the tour ends anywhere).

Plain Python over numpy arrays, compiled by numba with the search that calls them
(:func:`_open_search.compiled_improve`).
"""

from __future__ import annotations

import numpy as np

from devices.ordering._shared import _push, _swap_flipped

SHIFT_RUN = 8  # runs of up to this many paths are moved by shifting (see move_run)


def _entry_id(ent, q):
    return ent[q]


def _exit_id(ent, q):
    return ent[q] ^ 1


def _hop(ent, P, x):
    """Length of hop x (x < n: the free hop after the last position has none)."""
    return abs(P[ent[x] ^ 1] - P[ent[x + 1]])


def _hop_of(ent, pos, c):
    """The hop at end point id c: (hop, True if c is the exit of position hop)."""
    r = pos[c >> 1]
    if _exit_id(ent, r) == c:
        return r, True
    return r - 1, False


def reverse_run(ent, pos, lo, hi):
    """Reverse positions lo..hi (inclusive), flipping every path in it."""
    i, j = lo, hi
    while i < j:
        _swap_flipped(ent, pos, i, j)
        i += 1
        j -= 1
    if i == j:
        ent[i] ^= 1


def move_run(ent, pos, s, e, t, flip):
    """Move positions s..e to just after position t (t outside s-1..e), flipped if asked.

    A short run (up to ``SHIFT_RUN`` paths) is lifted out and the paths between shifted over
    it: one write a position. A longer one is moved in place by reversals (reversing X Y
    gives Y' X'; reversing a part again unflips it): two writes a position, no buffer."""
    k = e - s + 1
    if k <= SHIFT_RUN:
        run = np.empty(SHIFT_RUN, np.int64)
        for m in range(k):
            run[m] = ent[e - m] ^ 1 if flip else ent[s + m]
        if t > e:
            for q in range(s, t + 1 - k):
                x = ent[q + k]
                ent[q] = x
                pos[x >> 1] = q
            base = t + 1 - k
        else:
            for q in range(e, t + k, -1):
                x = ent[q - k]
                ent[q] = x
                pos[x >> 1] = q
            base = t + 1
        for m in range(k):
            ent[base + m] = run[m]
            pos[run[m] >> 1] = base + m
    elif t > e:  # X = s..e, Y = e+1..t  ->  Y X
        reverse_run(ent, pos, s, t)
        reverse_run(ent, pos, s, s + t - e - 1)
        if not flip:
            reverse_run(ent, pos, s + t - e, t)
    else:  # Y = t+1..s-1, X = s..e  ->  X Y
        reverse_run(ent, pos, t + 1, e)
        reverse_run(ent, pos, t + k + 1, e)
        if not flip:
            reverse_run(ent, pos, t + 1, t + k)


def _queue_paths(ent, n, queue, qlen, queued, a, b, c, d):
    """Queue the paths at positions a, b, c and d (those in 1..n, not queued yet)."""
    for x in (a, b, c, d):
        if 1 <= x <= n:
            qlen = _push(queue, qlen, queued, ent[x] >> 1)
    return qlen


def undo(ent, pos, journal, jlen):
    """Undo the ``jlen`` moves noted in ``journal`` (rows of :func:`_shared.log_move`, by
    positions): kind 0, positions a..b reversed; kind 1, the run a..b moved after c (flipped
    where f is 1)."""
    for k in range(jlen - 1, -1, -1):
        kind, a, b, c, f = journal[k, 0], journal[k, 1], journal[k, 2], journal[k, 3], journal[k, 4]
        if kind == 0:
            reverse_run(ent, pos, a, b)
        elif c > b:
            m = b - a + 1
            move_run(ent, pos, c + 1 - m, c, a - 1, f == 1)
        else:
            m = b - a + 1
            move_run(ent, pos, c + 1, c + m, b, f == 1)
