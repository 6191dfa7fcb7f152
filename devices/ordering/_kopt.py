"""Sequential k-opt (k <= 5) on the cycle of :mod:`_cycle_search`, evaluated before anything moves.

A sequential k-opt move cuts hops (t1, t2), (t3, t4), ..., (t2k-1, t2k) and adds (t2, t3),
(t4, t5), ..., (t2k, t1), as in Lin and Kernighan's and Helsgaun's (LKH) searches. Here every
end point has exactly one hop (its other neighbour on the cycle is its own path's other end, an
edge no move may cut), so t2i follows from t2i-1 and the search only chooses each t2i+1, among
the near end points of t2i and the free end, while the partial gain stays positive. Whether the
result is one cycle, and how to make it, is :mod:`_kopt_cycle`'s; only the best closing move is
made.

Chained, as LK and LKH do: with no improving move, the search makes the closable move of the
deepest level with the largest partial gain and searches on from that move's closing hop (t1
kept, the partial gain carried). As in LKH, a step may only end by cutting a hop the chain has
not added, else the greedy steps wander off on the chain's own hops. The steps are made on a
virtual cycle (:mod:`_kopt_virtual`), their new hops written into ``hop`` with ``CHAIN_HOP`` in
``hlen``, both put back at the end; only a chain that ends shorter is made on the real cycle.

:func:`kopt_move` keeps its depth-first search inline, up to the last candidate's test of
whether the move closes: it is the search's innermost loop, where a helper taking arrays pays
reference counting at every candidate (even inlined by numba). What runs once a call or a
chain step (the chain's step, its end) is in helpers.
"""

from __future__ import annotations

import numpy as np

from devices.ordering._cycle_moves import _d, _join, _w
from devices.ordering._kopt_cycle import _closes_once, _cuts, _epos, apply_kopt
from devices.ordering._kopt_virtual import _vapply, _vpos
from devices.ordering._shared import EPS

CHAIN_HOP = -2.0  # in hlen, while a chain runs: a hop the chain added (its length not kept)


def kopt_work(m, chain, X, Y, nb, free):
    """The scratch arrays of :func:`kopt_move` for a cycle of m items with neighbour lists ``nb``
    and chains of up to ``chain`` steps, made once per search (``inT`` all False between
    calls; last, ``nb`` flattened and the distances to its near end points, flattened the
    same way)."""
    cap = 4 + 5 * (chain + 1)
    width = nb.shape[1]
    nbf = nb.reshape(nb.shape[0] * width)  # nb flat (a view): one index to wrap, not two
    nbd = np.empty(nb.shape[0] * width)
    for e in range(nb.shape[0]):
        for x in range(width):
            nbd[e * width + x] = _d(X, Y, free, e, nb[e, x]) if nb[e, x] >= 0 else np.inf
    return (
        np.empty(10, np.int64),  # T
        np.empty(10, np.int64),  # TP
        np.empty(10, np.int64),  # best_t
        np.empty(10, np.int64),  # open_t
        np.empty(6, np.int64),  # ci
        np.empty(10, np.int64),  # srt
        np.empty(10, np.int64),  # other
        np.empty(10, np.int64),  # seg
        np.empty(10, np.bool_),  # low
        np.empty(6),  # G
        np.empty((chain, 10), np.int64),  # steps_t
        np.empty(chain, np.int64),  # steps_n
        np.empty((chain, 10)),  # steps_hlen: hlen of steps_t before the step
        np.empty((cap, 4), np.int64),  # vs
        np.empty((cap, 4), np.int64),  # nv
        np.empty(cap, np.int64),  # pidx
        np.empty((3, 5), np.int64),  # runs: _vapply's scratch
        np.zeros(2 * m, np.bool_),  # inT
        nbf,
        nbd,
    )


def kopt_move(
    t, pos, hop, hlen, X, Y, nb, free, i, kmax, breadth, evals, jr, jlen, queue, qlen, queued, kw
):
    """Best improving sequential k-opt move (k = 2 .. ``kmax`` <= 5) that cuts hop i, with
    ``breadth[l]`` near end points tried at level l, chained up to ``breadth[6]`` steps as the
    module's text says; made, and the items at its ends queued, if found. ``kw``:
    :func:`kopt_work`. Returns (gain, qlen, evals); gain 0: ``hop``, ``hlen`` as they were."""
    T, TP, best_t, open_t, ci, srt, other, seg, low, G = kw[:10]
    steps_n, vs, pidx, inT, nbf, nbd = kw[11], kw[13], kw[15], kw[17], kw[18], kw[19]
    h0 = t[i] ^ 1  # hop i's end points
    h1 = t[_w(i + 1, len(t))]
    g0 = _d(X, Y, free, h0, h1)  # the partial gain a search starts from
    if g0 <= EPS:
        return 0.0, qlen, evals
    chain = min(breadth[6], len(steps_n))
    width = nb.shape[1]
    ns = steps = best_n = 0
    best = EPS
    while True:
        open_g, open_n = 0.0, 0
        for side in range(2 if steps == 0 else 1):
            # t1: hop i's either end, or a chain step's closing hop (in registers: T may alias)
            t1 = T[0] if steps > 0 else (h0 if side == 0 else h1)
            T[0] = t1
            T[1] = hop[t1] if steps > 0 else h0 + h1 - t1
            G[0] = g0
            inT[t1] = inT[T[1]] = True  # inT marks T[:2 lev], the end points the move has
            t1x, t1y = X[t1], Y[t1]
            tp_ok = 0  # TP[:tp_ok] hold the places of T[:tp_ok] (found only when needed)
            lev = 1
            ci[1] = -1  # -1: the free end; then the near end points in order
            while lev >= 1:
                t2 = T[2 * lev - 1]
                # in registers: G[lev] and T are stored at every candidate
                gprev = G[lev - 1]
                row = t2 * width
                lim = min(breadth[lev], width)
                cur = ci[lev]
                moved = False
                while cur < lim:
                    idx = cur
                    cur += 1
                    if idx < 0:
                        c = free
                        if t2 == free:
                            continue
                    else:
                        c = nbf[row + idx]
                        if c < 0:
                            break
                    evals += 1
                    g = gprev if idx < 0 else gprev - nbd[row + idx]
                    if g <= EPS:
                        if idx < 0:
                            continue
                        break
                    if c == (t2 ^ 1):
                        continue
                    c2 = hop[c]
                    if inT[c] | inT[c2]:
                        continue
                    T[2 * lev], T[2 * lev + 1] = c, c2
                    tp_ok = min(tp_ok, 2 * lev)
                    dc = hlen[c]
                    own = dc != CHAIN_HOP
                    if dc < 0.0:
                        dc = _d(X, Y, free, c, c2)
                        if own:
                            hlen[c] = hlen[c2] = dc
                    G[lev] = g + dc
                    n2 = 2 * lev + 2
                    if c2 != (t1 ^ 1):
                        if c2 == free or t1 == free:
                            gain = G[lev]
                        else:
                            dx, dy = X[c2] - t1x, Y[c2] - t1y
                            gain = G[lev] - np.sqrt(dx * dx + dy * dy)
                        # go on only by cutting a hop the chain has not added (LKH)
                        cont = steps < chain and lev + 1 == kmax and G[lev] > open_g and own
                        if gain > best or cont:
                            for x in range(tp_ok, n2):
                                if steps == 0:
                                    TP[x] = _epos(t, pos, T[x])
                                else:
                                    TP[x] = _vpos(t, pos, T[x], vs, pidx, ns)
                            tp_ok = n2
                            for x in range(n2):
                                other[x] = TP[x]
                            rot = _cuts(other, n2, srt, other, seg, low)
                            if _closes_once(srt, other, n2, rot):
                                if gain > best:
                                    best, best_n = gain, n2
                                    for x in range(n2):
                                        best_t[x] = T[x]
                                if cont:
                                    open_g, open_n = G[lev], n2
                                    for x in range(n2):
                                        open_t[x] = T[x]
                    if lev + 1 < kmax:
                        inT[c] = inT[c2] = True
                        ci[lev] = cur  # where this level goes on after the deeper ones
                        lev += 1
                        ci[lev] = -1
                        moved = True
                        break
                if not moved:
                    lev -= 1
                    inT[T[2 * lev]] = inT[T[2 * lev + 1]] = False  # at last T[0], T[1] too
        if best_n > 0 or open_n == 0 or steps >= chain:
            break
        # no step shorter yet: make the most promising one (virtually), search on from it
        ns = _chain_step(t, pos, hop, hlen, open_t, open_n, steps, ns, kw)
        g0, steps = open_g, steps + 1
    if steps > 0:
        qlen = _end_chain(t, pos, hop, hlen, steps, best_n > 0, jr, jlen, queue, qlen, queued, kw)
    if best_n == 0:
        return 0.0, qlen, evals
    qlen = apply_kopt(t, pos, hop, hlen, best_t, best_n, jr, jlen, queue, qlen, queued)
    return best, qlen, evals


def _chain_step(t, pos, hop, hlen, open_t, open_n, steps, ns, kw):
    """Make the chain's next step, the move of open_t[:open_n], on the virtual cycle of ``ns``
    stretches (none before the first step), note it as step ``steps`` and write the hops it
    adds into ``hop`` (``CHAIN_HOP`` in ``hlen``). Returns the virtual cycle's new ns."""
    TP, srt, other, seg, low = kw[1], kw[5], kw[6], kw[7], kw[8]
    steps_t, steps_n, steps_hlen, vs, nv, pidx, runs = kw[10:17]
    m2 = 2 * len(t)
    if steps == 0:  # one stretch: the real cycle as it is
        vs[0, 0] = 0
        vs[0, 1] = m2 - 1
        vs[0, 2] = 0
        vs[0, 3] = 0
        pidx[0] = 0
        ns = 1
    ns = _vapply(t, pos, open_t, open_n, vs, pidx, ns, nv, m2, TP, srt, other, seg, low, runs)
    for x in range(open_n):
        e = open_t[x]
        steps_t[steps, x] = e
        steps_hlen[steps, x] = hlen[e]
    for x in range(1, open_n, 2):  # the step's added hops
        _join(hop, hlen, open_t[x], open_t[_w(x + 1, open_n)], CHAIN_HOP)
    steps_n[steps] = open_n
    kw[0][0] = open_t[0]  # T[0]: the next search starts at the step's closing hop
    return ns


def _end_chain(t, pos, hop, hlen, steps, shorter, jr, jlen, queue, qlen, queued, kw):
    """Put ``hop`` and ``hlen`` back as they were before the chain's ``steps`` steps; if the
    chain ended ``shorter``, make the steps on the real cycle (the last move is the caller's).
    Returns qlen."""
    steps_t, steps_n, steps_hlen = kw[10], kw[11], kw[12]
    for s in range(steps - 1, -1, -1):
        for x in range(steps_n[s]):  # the step cut (T[0], T[1]), (T[2], T[3]), ...
            e = steps_t[s, x]
            hop[e] = steps_t[s, x ^ 1]
            hlen[e] = steps_hlen[s, x]
    if shorter:
        for s in range(steps):
            qlen = apply_kopt(
                t, pos, hop, hlen, steps_t[s], steps_n[s], jr, jlen, queue, qlen, queued
            )
    return qlen
