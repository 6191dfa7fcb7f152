"""Iterated 2-opt / Or-opt / 3-opt on a cycle: the large-input search of :mod:`devices.ordering`.

The open tour (from the tool's position through every path, ending anywhere) is closed into a
cycle by one extra item, the *dummy*, with two end points: ``O`` (id 2n, at the tool's start)
and ``F`` (id 2n + 1, the free end: zero distance to everything). Drawn as ``F -> O`` the dummy
is the tour's start; the hop into ``F`` is the free end of the tour. All costs are symmetric,
so a cycle and its reverse cost the same, and a 2-opt move may reverse whichever side of the
cycle is shorter (at most half of it), and a run may be moved either way round: no move costs
more than n / 2 writes, and the local moves after a kick cost a few.

``t[i]`` (i = 0 .. n, cyclic) is the end point id by which the item at position i is entered
(left by ``t[i] ^ 1``); ``pos[p]`` is the position of item p (path p, or the dummy n). End
point ids as in :mod:`_open_moves`. ``X``, ``Y``: coordinates of the 2n + 2 end points.

Moves, driven by the neighbour lists and a queue of items whose surroundings changed (the
"don't-look bits" of the TSP literature): 2-opt (replace two hops, reversing the run between,
only when paths may be reversed), Or-opt (move a run of 1 to 3 items between two others,
flipped if that is shorter and allowed), 3-opt (:mod:`_cycle_local`) and, where asked for,
sequential k-opt up to 5 hops (:mod:`_kopt`) and non-sequential moves
(:mod:`_bridge`). The distances, reversals and run moves are in
:mod:`_cycle_moves`. Kicks (:mod:`_kicks`): ruin and recreate of an area at the
longest of a few random hops, or double bridges there; each kick is repaired from the items
around it only, and undone from a journal unless the tour got shorter. A kick and its
repair cost many thousands of evaluations, so a budget buys some hundreds of kicks. Plain
Python over numpy arrays; compiled by numba through :func:`compiled` (the same functions).
"""

from __future__ import annotations

import numpy as np

from devices.ordering._bridge import bridge_move
from devices.ordering._cycle_local import _or_opt_at, _three_opt, _two_opt_at
from devices.ordering._cycle_moves import (
    _reverse,
    _w,
    hop_arrays,
    or_move,
)
from devices.ordering._kicks import _kick, ruin_kick, walk_kick
from devices.ordering._kopt import kopt_move, kopt_work
from devices.ordering._shared import EPS, _clear, _pop, _push, seed_state

JOURNAL = 1 << 14


def undo(t, pos, hop, hlen, journal, jlen, buf, flips):
    """Undo the ``jlen`` moves noted in ``journal`` (rows of :func:`_shared.log_move`, by
    items, since an undone Or-opt move may leave the cycle rotated): kind 0, a reversal (the
    item now first in it, its length); kind 1, a run moved (the item now first in it, its
    length, the item it sat before)."""
    m = len(t)
    for k in range(jlen - 1, -1, -1):
        if journal[k, 0] == 0:
            _reverse(t, pos, hop, hlen, pos[journal[k, 1]], journal[k, 2])
        else:
            s = pos[journal[k, 1]]
            ln = journal[k, 2]
            before = pos[journal[k, 3]]
            f = flips[k]
            or_move(t, pos, hop, hlen, s, ln, (before - 1) % m, f, buf)


def local_search(t, pos, hop, hlen, X, Y, nb, rev, qlen, evals, max_evals, mv, kw, ws):
    """Local search from the ``qlen`` items in the queue of ``ws`` (:func:`workspace`) until
    it is empty or ``max_evals``. ``mv``: 3-opt from the first ``mv[0]`` neighbours (0: none),
    sequential k-opt up to ``mv[1]`` hops (< 3: none) with ``mv[1 + l]`` near end points at
    level l (l = 1 .. 5), chained up to ``mv[7]`` times (:func:`_kopt.kopt_move`; ``kw``: its
    :func:`_kopt.kopt_work`), then non-sequential moves scanning up to ``mv[8]`` hops for the
    bridge (0: none; :func:`_bridge.bridge_move`). Returns (gain, qlen, evals)."""
    queue, queued, buf, jr, flips, jlen = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    k3 = mv[0]
    kmax = mv[1]
    m = len(t)
    free = 2 * m - 1
    gained = 0.0
    while qlen > 0 and evals < max_evals:
        p, qlen = _pop(queue, qlen, queued)
        q = pos[p]
        if rev:
            g, qlen, evals = _two_opt_at(
                t, pos, hop, hlen, X, Y, nb, free, q, queue, qlen, queued, evals, jr, jlen
            )
            if g > 0.0:
                gained += g
                qlen = _push(queue, qlen, queued, p)
                continue
        g, qlen, evals = _or_opt_at(
            t, pos, hop, hlen, X, Y, nb, free, rev, q, queue, qlen, queued, evals, jr, jlen,
            flips, buf,
        )  # fmt: skip
        if g > 0.0:
            gained += g
            continue
        # then, at the two hops of this item: 3-opt (swap and/or reverse two adjacent runs of
        # any length); with reversal, sequential k-opt; last, non-sequential moves
        g = 0.0
        for side in range(2 if k3 > 0 else 0):
            i = _w(q - 1, m) if side == 0 else q
            g, qlen, evals = _three_opt(
                t, pos, hop, hlen, X, Y, nb, free, rev, i, k3, evals, jr, jlen, queue, qlen, queued
            )
            if g > 0.0:
                break
        for side in range(2 if kmax >= 3 and rev and g == 0.0 else 0):
            i = _w(q - 1, m) if side == 0 else q
            g, qlen, evals = kopt_move(
                t, pos, hop, hlen, X, Y, nb, free, i, kmax, mv[1:], evals, jr, jlen, queue, qlen,
                queued, kw,
            )  # fmt: skip
            if g > 0.0:
                break
        for side in range(2 if mv[8] > 0 and rev and g == 0.0 else 0):
            i = _w(q - 1, m) if side == 0 else q
            g, qlen, evals = bridge_move(
                t, pos, hop, hlen, X, Y, nb, free, i, mv[8], evals, jr, jlen, queue, qlen, queued
            )
            if g > 0.0:
                break
        if g > 0.0:
            gained += g
            qlen = _push(queue, qlen, queued, p)
    return gained, qlen, evals


def moves(k3, k3_kick, width, kmax, kmax_kick, breadth, chain, bridge, bridge_kick, breadth_kick):
    """The moves (:func:`local_search`'s ``mv``) of the first descent and of the repairs after
    kicks, from :func:`improve`'s parameters (``breadth_kick`` None: ``breadth``; 3-opt never
    past the ``width`` neighbours). Returns (fd, rp), (9,) int64 each."""
    fd = np.zeros(9, np.int64)
    rp = np.zeros(9, np.int64)
    fd[0] = min(k3, width)
    rp[0] = min(k3_kick, width)
    fd[1] = kmax
    rp[1] = kmax_kick
    if breadth is not None:
        for x in range(1, min(6, len(breadth))):
            fd[1 + x] = breadth[x]
            rp[1 + x] = breadth[x]
    if breadth_kick is not None:
        for x in range(1, min(6, len(breadth_kick))):
            rp[1 + x] = breadth_kick[x]
    fd[7] = chain
    rp[7] = chain
    fd[8] = bridge
    rp[8] = bridge_kick
    return fd, rp


def workspace(m, run, ruin):
    """The scratch of one search over a cycle of m items (kicks moving runs of up to ``run``
    items, ruins of ``ruin``): (queue, queued, buf, journal, flips, jlen, ruin_items, mark);
    the journal's rows as :func:`_shared.log_move`'s, the fifth entry unused; ``jlen`` -1:
    not noting (the first descent)."""
    return (
        np.empty(m, np.int64),
        np.zeros(m, np.bool_),
        np.empty(max(3, run) + 1, np.int64),
        np.zeros((JOURNAL, 5), np.int64),
        np.zeros(JOURNAL, np.bool_),
        np.array([-1], np.int64),
        np.empty(max(1, ruin), np.int64),
        np.zeros(m, np.bool_),
    )


def first_descent(t, pos, hop, hlen, X, Y, nb, rev, evals, max_evals, initial, fd, kw, ws):
    """Local search with the moves ``fd`` (:func:`moves`) until no move improves or
    ``max_evals``: from every item with ``initial``, else from none (then nothing happens).
    ``kw``: :func:`_kopt.kopt_work`; ``ws``: :func:`workspace`, its queue left empty.
    Returns evals."""
    m = len(t)
    queue, queued, jlen = ws[0], ws[1], ws[5]
    jlen[0] = -1  # not noting: nothing is undone
    qlen = 0
    if initial:
        for k in range(m):
            queue[k] = t[m - 1 - k] >> 1
            queued[t[m - 1 - k] >> 1] = True
        qlen = m
    _, qlen, evals = local_search(
        t, pos, hop, hlen, X, Y, nb, rev, qlen, evals, max_evals, fd, kw, ws
    )
    _clear(queue, qlen, queued)
    return evals


def kick_once(t, pos, hop, hlen, X, Y, nb, rev, evals, max_evals, rng, kick, rp, kw, ws):
    """One kick, its repair with the moves ``rp`` (:func:`moves`) and, unless the tour got
    shorter, its undoing. ``kick``: (run, tourney, ruin, walk, walk_bridges) as in
    :func:`improve`; ``rng``: (1,) uint64 xorshift state; ``kw``, ``ws`` as in
    :func:`first_descent`. Returns (evals, whether the kick was kept)."""
    m = len(t)
    free = 2 * m - 1
    queue, queued, buf, jr, flips, jlen = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    run = kick[0]
    tourney = kick[1]
    ruin = kick[2]
    walk = kick[3]
    qlen = 0
    moved = 0
    delta = 0.0
    jlen[0] = 0
    if ruin > 0 and rev:
        delta, qlen, moved = ruin_kick(
            t, pos, hop, hlen, X, Y, nb, free, rng, tourney, ruin, qlen, ws
        )
    elif walk > 0 and rev:
        for _ in range(kick[4]):
            dl, qlen, mv1 = walk_kick(
                t, pos, hop, hlen, X, Y, nb, free, rng, tourney, walk, qlen, ws
            )
            delta += dl
            moved += mv1
    if moved == 0:
        longest = max(1, min(run, (m - 2) // 3))
        delta, qlen, moved = _kick(
            t, pos, hop, hlen, X, Y, free, rev, rng, longest, tourney, qlen, ws
        )
    evals += moved
    gain, qlen, evals = local_search(
        t, pos, hop, hlen, X, Y, nb, rev, qlen, evals, max_evals, rp, kw, ws
    )
    kept = gain - delta > EPS or jlen[0] > len(jr)  # shorter (or too many moves to undo)
    if not kept:
        undo(t, pos, hop, hlen, jr, jlen[0], buf, flips)
    _clear(queue, qlen, queued)  # left when the budget ran out mid-repair, or by an undone kick
    return evals, kept


def improve(
    t,
    pos,
    X,
    Y,
    nb,
    rev,
    evals,
    max_evals,
    seed,
    run,
    tourney,
    k3,
    k3_kick,
    initial,
    kmax=0,
    kmax_kick=0,
    breadth=None,
    chain=0,
    bridge=0,
    bridge_kick=0,
    breadth_kick=None,
    walk=0,
    walk_bridges=1,
    ruin=0,
):
    """With ``initial``, local search from every item (3-opt from the first ``k3``
    neighbours, k-opt up to ``kmax`` hops with ``breadth[l]`` near end points at level l,
    chained up to ``chain`` times, ``kmax`` < 3: none; non-sequential moves scanning up to
    ``bridge`` hops, 0: none); then kicks until ``max_evals`` evaluations in all: with
    ``ruin`` > 0, ruin and recreate of that many items (:func:`_kicks.ruin_kick`),
    else ``walk_bridges`` random-walk double bridges at once
    (:func:`_kicks.walk_kick`, walks of ``walk`` steps) or, with ``walk`` 0 or when
    the walks meet, :func:`_kicks._kick` (runs of up to ``run`` items). Each kick is
    repaired from the items around it (3-opt from ``k3_kick`` neighbours, k-opt up to
    ``kmax_kick`` hops with ``breadth_kick`` (default ``breadth``), non-sequential moves
    scanning up to ``bridge_kick`` hops; 0: none) and undone unless the tour got shorter
    (:func:`first_descent`, :func:`kick_once`). ``t``, ``pos`` are changed in place.
    Returns (evaluations, kicks, kicks kept)."""
    m = len(t)
    hop, hlen = hop_arrays(t)
    fd, rp = moves(
        k3, k3_kick, nb.shape[1], kmax, kmax_kick, breadth, chain, bridge, bridge_kick, breadth_kick
    )
    ws = workspace(m, run, ruin)
    kw = kopt_work(m, max(fd[7], rp[7]), X, Y, nb, 2 * m - 1)  # the k-opt's scratch, made once
    evals = first_descent(t, pos, hop, hlen, X, Y, nb, rev, evals, max_evals, initial, fd, kw, ws)
    kicks = 0
    kept = 0
    if m < 10:
        return evals, kicks, kept
    rng = seed_state(seed)
    kick = np.array([run, tourney, ruin, walk, walk_bridges], np.int64)
    while evals < max_evals:
        evals, k = kick_once(
            t, pos, hop, hlen, X, Y, nb, rev, evals, max_evals, rng, kick, rp, kw, ws
        )
        kicks += 1
        kept += k
    return evals, kicks, kept


_namespace = None


def compiled_namespace() -> dict:
    """Every function of the cyclic search's modules compiled by numba, by name, calling one
    another compiled."""
    global _namespace
    if _namespace is None:
        import sys

        from devices.ordering import (
            _bridge,
            _cycle_local,
            _cycle_moves,
            _kicks,
            _kopt,
            _kopt_cycle,
            _kopt_virtual,
            _shared,
        )
        from devices.ordering.jit import njit_modules

        modules = (_shared, _cycle_moves, _cycle_local, _kopt_cycle, _kopt_virtual, _kopt)
        _namespace = njit_modules((*modules, _bridge, _kicks, sys.modules[__name__]))
    return _namespace


def compiled():
    """:func:`improve` compiled by numba, with every function it calls compiled too."""
    return compiled_namespace()["improve"]
