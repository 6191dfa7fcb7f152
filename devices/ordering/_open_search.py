"""The open search of :mod:`devices.ordering`: 2-opt, Or-opt and 3-opt on an open order of
paths (:mod:`_open_local`, on the arrays of :mod:`_open_moves`), then iterated local search
with double-bridge kicks. It serves one-way paths, and reversible ones under ``COMPILE_FROM``.

The functions are plain Python over numpy arrays; :func:`compiled_improve` compiles them with
numba (cached on disk), which large inputs need: the move loop is millions of tiny steps.
Small inputs run them as Python and never pay the compile.
"""

from __future__ import annotations

import numpy as np

from devices.ordering._open_local import _or_opt_at, _three_opt, _two_opt_at
from devices.ordering._open_moves import _hop, move_run, undo
from devices.ordering._shared import (
    EPS,
    KICK_TOURNEY,
    _clear,
    _pop,
    _push,
    _randint,
    log_move,
    seed_state,
)

KICK_SPAN = 1 << 40  # positions a repair after a kick may span (no limit: long repairs pay)
JOURNAL = 4096  # moves a kick and its repair may make and still be undone


def local_search(ent, pos, P, nb, reversible, qlen, evals, max_evals, ws, max_span, k3):
    """Local search from the paths in the queue of ``ws`` (``qlen`` of them; ``ws`` as in
    :mod:`_open_local`) until it is empty or ``max_evals`` is reached: at each path 2-opt
    (reversible paths only), else Or-opt, else 3-opt from ``k3`` neighbours (0: none); a path
    whose surroundings a move changed is queued again.

    Moves spanning more than ``max_span`` positions are skipped (the kicks are local, so are
    their repairs; long moves would cost O(n) to make and to undo). Returns (gain, qlen,
    evals); moves are noted in the journal (see :func:`_shared.log_move`).
    """
    queue, queued = ws[0], ws[1]
    n = len(pos)
    gained = 0.0
    while qlen > 0 and evals < max_evals:
        p, qlen = _pop(queue, qlen, queued)
        q = pos[p]
        if reversible:
            gain, qlen, evals = _two_opt_at(ent, pos, P, nb, q, qlen, evals, ws, max_span)
            if gain > 0.0:
                gained += gain
                qlen = _push(queue, qlen, queued, p)
                continue
        gain, qlen, evals = _or_opt_at(ent, pos, P, nb, reversible, q, qlen, evals, ws, max_span)
        if gain > 0.0 or k3 == 0:
            gained += gain
            continue
        for i in (q - 1, q):
            if i >= n:
                continue
            gain, qlen, evals = _three_opt(
                ent, pos, P, nb, reversible, i, qlen, evals, ws, max_span, k3
            )
            if gain > 0.0:
                gained += gain
                qlen = _push(queue, qlen, queued, p)
                break
    return gained, qlen, evals


def _stretch_length(ent, P, lo, hi):
    """Length of hops lo..hi."""
    total = 0.0
    for x in range(lo, hi + 1):
        total += _hop(ent, P, x)
    return total


def kick_once(ent, pos, P, nb, reversible, evals, max_evals, rng, longest, k3, ws):
    """A double bridge: three adjacent runs S1 S2 S3 of 1 to ``longest`` paths become
    S3 S2 S1 (four hops change, no path flips: a move that no single 3-opt move undoes),
    placed at the longest of a few random hops; then its repair by :func:`local_search` and,
    unless the order got shorter, its undoing. ``rng``: (1,) uint64 xorshift state. Returns
    evals."""
    queue, queued, journal, jlen = ws
    n = len(pos)
    l1 = _randint(rng, 1, longest + 1)
    l2 = _randint(rng, 1, longest + 1)
    l3 = _randint(rng, 1, longest + 1)
    L = l1 + l2 + l3
    p1 = _randint(rng, 1, n - L + 2)
    worst = _hop(ent, P, p1 - 1)
    for _ in range(KICK_TOURNEY - 1):
        p = _randint(rng, 1, n - L + 2)
        h = _hop(ent, P, p - 1)
        if h > worst:
            p1, worst = p, h
    pe = p1 + L - 1
    old = _stretch_length(ent, P, p1 - 1, min(pe, n - 1))
    jlen[0] = 0
    move_run(ent, pos, p1, p1 + l1 - 1, pe, False)  # S2 S3 S1
    log_move(journal, jlen, 1, p1, p1 + l1 - 1, pe, 0)
    move_run(ent, pos, p1 + l2, p1 + l2 + l3 - 1, p1 - 1, False)  # S3 S2 S1
    log_move(journal, jlen, 1, p1 + l2, p1 + l2 + l3 - 1, p1 - 1, 0)
    delta = _stretch_length(ent, P, p1 - 1, min(pe, n - 1)) - old
    qlen = 0
    for x in range(p1 - 1, pe + 2):
        if 1 <= x <= n:
            qlen = _push(queue, qlen, queued, ent[x] >> 1)
    evals += L
    gain, qlen, evals = local_search(
        ent, pos, P, nb, reversible, qlen, evals, max_evals, ws, KICK_SPAN, k3
    )
    if not (gain - delta > EPS or jlen[0] > len(journal)):
        undo(ent, pos, journal, jlen[0])  # longer (a repair too long to undo is kept: valid)
        qlen = _clear(queue, qlen, queued)
    return evals


def improve(ent, pos, P, nb, reversible, evals, max_evals, initial, kicks, seed, run, k3):
    """With ``initial``, local search from every path (3-opt from the first ``k3`` neighbours);
    with ``kicks``, then iterated local search until ``max_evals`` evaluations in all: a double
    bridge on three adjacent runs of 1 to ``run`` paths (:func:`kick_once`), repaired by local
    search and kept only when the order got shorter. Returns the evaluations counted so far."""
    n = len(pos)
    ws = (
        np.empty(n, np.int64),
        np.zeros(n, np.bool_),
        np.zeros((JOURNAL, 5), np.int64),
        np.array([-1], np.int64),
    )
    queue, queued = ws[0], ws[1]
    if initial:
        for k in range(n):
            queue[k] = ent[n - k] >> 1
            queued[(ent[n - k] >> 1)] = True
        _, qlen, evals = local_search(
            ent, pos, P, nb, reversible, n, evals, max_evals, ws, n + 1, k3
        )
        _clear(queue, qlen, queued)
    if n < 8 or not kicks:
        return evals if not kicks else max_evals
    rng = seed_state(seed)
    longest = max(1, min(run, (n - 1) // 3))
    while evals < max_evals:
        evals = kick_once(ent, pos, P, nb, reversible, evals, max_evals, rng, longest, k3, ws)
    return evals


_compiled = None


def compiled_improve():
    """:func:`improve` compiled by numba, with every function it calls compiled too."""
    global _compiled
    if _compiled is None:
        import sys

        from devices.ordering import _open_local, _open_moves, _shared
        from devices.ordering.jit import njit_modules

        modules = (_shared, _open_moves, _open_local, sys.modules[__name__])
        _compiled = njit_modules(modules)["improve"]
    return _compiled
