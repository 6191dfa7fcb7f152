"""The local moves of the open search at one position: 2-opt, Or-opt and 3-opt on the order of
:mod:`_open_moves` (its arrays as described there), each made at once when it improves, noted
in the journal and the paths around it queued.

``ws`` is the search's scratch ``(queue, queued, journal, jlen)``: the queue of paths to search
from (``qlen`` long, ``queued`` its flags) and the journal of :func:`_shared.log_move`. A move
spanning more than ``max_span`` positions is skipped. Plain Python over numpy arrays, compiled
with the search that calls them.
"""

from __future__ import annotations

from devices.ordering._open_moves import (
    _entry_id,
    _exit_id,
    _hop,
    _hop_of,
    _queue_paths,
    move_run,
    reverse_run,
)
from devices.ordering._shared import EPS, _push, log_move


def _near_end(nb, pos, P, own, nth, near, bound, evals):
    """The ``nth`` near end point c of end point ``own`` (at ``near``), if nearer than ``bound``:
    (c, its path's position, evals); c = -1 where the scan ends (the list ended, or c is no
    nearer, nor is any after it: the list is nearest first). Every c tried counts as an
    evaluation."""
    c = nb[own, nth]
    if c < 0:
        return -1, -1, evals
    if abs(P[c] - near) >= bound:
        return -1, -1, evals + 1
    return c, pos[c >> 1], evals + 1


def _make_two_opt(ent, pos, lo, hi, qlen, ws):
    """Reverse positions lo + 1..hi, note it and queue the paths at its ends. Returns qlen."""
    queue, queued, journal, jlen = ws
    reverse_run(ent, pos, lo + 1, hi)
    log_move(journal, jlen, 0, lo + 1, hi, 0, 0)
    return _queue_paths(ent, len(pos), queue, qlen, queued, lo, lo + 1, hi, hi + 1)


def _two_opt_at(ent, pos, P, nb, q, qlen, evals, ws, max_span):
    """The first improving 2-opt move on the hop into or out of position q (hop i: exit of i
    -> entry of i + 1), made. Returns (gain, qlen, evals); gain 0: no move."""
    n = len(pos)
    for i in (q - 1, q):
        if i >= n:
            continue
        bi = P[ent[i] ^ 1]
        ai1 = P[ent[i + 1]]
        d_old = abs(bi - ai1)
        for side in range(0 if i >= 1 else 1, 2):
            own = _exit_id(ent, i) if side == 0 else _entry_id(ent, i + 1)
            near = bi if side == 0 else ai1
            for nth in range(nb.shape[1]):
                c, r, evals = _near_end(nb, pos, P, own, nth, near, d_old, evals)
                if c < 0:
                    break
                if side == 0:  # new hop from the exit of i to c, the exit of j = r
                    if r == i or _exit_id(ent, r) != c:
                        continue
                    j = r
                else:  # new hop from c, the entry of r = j + 1, to the entry of i + 1
                    if _entry_id(ent, r) != c or r - 1 == i:
                        continue
                    j = r - 1
                lo, hi = (i, j) if i < j else (j, i)
                if hi - lo > max_span:
                    continue
                if side == 0:
                    gain = _hop(ent, P, lo) - abs(P[ent[lo] ^ 1] - P[ent[hi] ^ 1])
                    if hi < n:
                        gain += _hop(ent, P, hi) - abs(P[ent[lo + 1]] - P[ent[hi + 1]])
                else:
                    gain = (
                        _hop(ent, P, lo)
                        + _hop(ent, P, hi)
                        - abs(P[ent[lo] ^ 1] - P[ent[hi] ^ 1])
                        - abs(P[ent[lo + 1]] - P[ent[hi + 1]])
                    )
                if gain > EPS:
                    return gain, _make_two_opt(ent, pos, lo, hi, qlen, ws), evals
    return 0.0, qlen, evals


def _insertion_cost(ent, P, s, e, t, flip):
    """What moving the run s..e into hop t (flipped if ``flip``) adds: its two new hops (one
    when t is the free hop after the last position) less hop t."""
    n = len(ent) - 1
    if t < n:
        if flip:
            add = abs(P[ent[t] ^ 1] - P[ent[e] ^ 1]) + abs(P[ent[s]] - P[ent[t + 1]])
        else:
            add = abs(P[ent[t] ^ 1] - P[ent[s]]) + abs(P[ent[e] ^ 1] - P[ent[t + 1]])
        return add - _hop(ent, P, t)
    return abs(P[ent[t] ^ 1] - P[ent[e] ^ 1]) if flip else abs(P[ent[t] ^ 1] - P[ent[s]])


def _or_opt_at(ent, pos, P, nb, reversible, q, qlen, evals, ws, max_span):
    """The best improving Or-opt move of the first run q..e (1 to 3 paths) that has one: the
    run moved between t and t + 1, flipped where that is shorter and allowed. Returns (gain,
    qlen, evals); gain 0: no move."""
    queue, queued, journal, jlen = ws
    n = len(pos)
    for length in range(1, 4):
        s = q
        e = q + length - 1
        if e > n:
            break
        remove = abs(P[ent[s - 1] ^ 1] - P[ent[s]])
        if e < n:
            remove += _hop(ent, P, e) - abs(P[ent[s - 1] ^ 1] - P[ent[e + 1]])
        if remove <= EPS:
            continue
        best_gain = 0.0
        best_t = -1
        best_flip = False
        for side in range(2):
            near = P[ent[s]] if side == 0 else P[ent[e] ^ 1]
            own = _entry_id(ent, s) if side == 0 else _exit_id(ent, e)
            for nth in range(nb.shape[1]):
                c, r, evals = _near_end(nb, pos, P, own, nth, near, remove, evals)
                if c < 0:
                    break
                if s <= r <= e:
                    continue
                is_exit = _exit_id(ent, r) == c
                if side == 0:
                    t, flip = (r, False) if is_exit else (r - 1, True)
                else:
                    t, flip = (r, True) if is_exit else (r - 1, False)
                if s - 1 <= t <= e or (flip and not reversible) or abs(t - s) > max_span:
                    continue
                gain = remove - _insertion_cost(ent, P, s, e, t, flip)
                if gain > EPS and gain > best_gain:
                    best_gain, best_t, best_flip = gain, t, flip
        if best_t >= 0:
            t = best_t
            qlen = _queue_paths(ent, n, queue, qlen, queued, s - 1, e + 1, t, t + 1)
            for x in range(s, e + 1):
                qlen = _push(queue, qlen, queued, ent[x] >> 1)
            move_run(ent, pos, s, e, t, best_flip)
            log_move(journal, jlen, 1, s, e, t, 1 if best_flip else 0)
            return best_gain, qlen, evals
    return 0.0, qlen, evals


def _reconnect(ent, P, x, y, z, n, reversible):
    """Best way to cut hops x < y < z and reconnect the runs S1 = x+1..y, S2 = y+1..z:
    0: S2 S1, 1: S2' S1, 2: S2 S1', 3: S1' S2' (' = reversed; only 0 without reversal).
    Hop z may be the free last one. Returns (gain, kind)."""
    a, b, c, d, e = P[ent[x] ^ 1], P[ent[x + 1]], P[ent[y] ^ 1], P[ent[y + 1]], P[ent[z] ^ 1]
    last = z < n
    f = P[ent[z + 1]] if last else 0j
    old = abs(a - b) + abs(c - d) + (abs(e - f) if last else 0.0)
    ad = abs(a - d)
    cf = abs(c - f) if last else 0.0
    best = old - (ad + abs(e - b) + cf)
    kind = 0
    if reversible:
        g = old - (abs(a - e) + abs(d - b) + cf)
        if g > best:
            best, kind = g, 1
        g = old - (ad + abs(e - c) + (abs(b - f) if last else 0.0))
        if g > best:
            best, kind = g, 2
        g = old - (abs(a - c) + abs(b - e) + (abs(d - f) if last else 0.0))
        if g > best:
            best, kind = g, 3
    return best, kind


def _three_opt(ent, pos, P, nb, reversible, i, qlen, evals, ws, max_span, k3):
    """Best improving sequential 3-opt move with hop i among the three hops cut.

    Hop i is replaced by a hop from one of its ends t2 to a near end point c (that cuts the hop
    j at c), and a third hop k is cut next to an end point near one of the two loose ends (or
    the free hop after the last path); the runs between the cuts are then swapped, reversed or
    both, whichever is shortest (without reversal: only swapped, so brushes may use it too).
    Returns (gain, qlen, evals); gain 0: no move.
    """
    n = len(pos)
    d_i = _hop(ent, P, i)
    if d_i <= EPS:
        return 0.0, qlen, evals
    best = 0.0
    bx = by = bz = bkind = -1
    for side in range(2):
        if side == 0:
            if i < 1:
                continue
            t2 = _exit_id(ent, i)
            t1 = _entry_id(ent, i + 1)
        else:
            t2 = _entry_id(ent, i + 1)
            t1 = _exit_id(ent, i) if i >= 1 else -1
        for c in nb[t2][:k3]:
            if c < 0:
                break
            evals += 1
            g1 = d_i - abs(P[c] - P[t2])
            if g1 <= EPS:
                break
            j, at_b = _hop_of(ent, pos, c)
            if j == i:
                continue
            if at_b:  # the loose end of hop j is the entry of j + 1 (none past the last)
                t4 = _entry_id(ent, j + 1) if j < n else -1
                g2 = g1 + (_hop(ent, P, j) if j < n else 0.0)
            else:
                t4 = _exit_id(ent, j) if j >= 1 else -1
                g2 = g1 + _hop(ent, P, j)
            for end in range(3):
                if end == 0:
                    if t4 < 0:
                        continue
                    cands = nb[t4][:k3]
                    t = t4
                elif end == 1:
                    if t1 < 0:
                        continue
                    cands = nb[t1][:k3]
                    t = t1
                else:
                    cands = nb[t2][:1]  # one pass: the free hop after the last path
                    t = t2
                for c2 in cands:
                    if c2 < 0:
                        break
                    evals += 1
                    if end < 2:
                        if abs(P[c2] - P[t]) >= g2:
                            break
                        k, _ = _hop_of(ent, pos, c2)
                    else:
                        k = n
                    if k == i or k == j:
                        continue
                    x, y, z = i, j, k
                    if x > y:
                        x, y = y, x
                    if y > z:
                        y, z = z, y
                    if x > y:
                        x, y = y, x
                    if z - x > max_span:
                        continue
                    gain, kind = _reconnect(ent, P, x, y, z, n, reversible)
                    if gain > best + EPS:
                        best, bx, by, bz, bkind = gain, x, y, z, kind
    if bx < 0:
        return 0.0, qlen, evals
    return best, _make_three_opt(ent, pos, bx, by, bz, bkind, qlen, ws), evals


def _make_three_opt(ent, pos, bx, by, bz, bkind, qlen, ws):
    """Make the 3-opt move of :func:`_reconnect`'s ``bkind`` on hops bx < by < bz, note it in
    the journal and queue the paths at its six ends. Returns qlen."""
    queue, queued, journal, jlen = ws
    n = len(pos)
    qlen = _queue_paths(ent, n, queue, qlen, queued, bx, bx + 1, by, by + 1)
    qlen = _queue_paths(ent, n, queue, qlen, queued, bz, bz + 1, -1, -1)
    if bkind == 0:
        move_run(ent, pos, bx + 1, by, bz, False)
        log_move(journal, jlen, 1, bx + 1, by, bz, 0)
    elif bkind == 1:
        reverse_run(ent, pos, by + 1, bz)
        log_move(journal, jlen, 0, by + 1, bz, 0, 0)
        move_run(ent, pos, bx + 1, by, bz, False)
        log_move(journal, jlen, 1, bx + 1, by, bz, 0)
    elif bkind == 2:
        move_run(ent, pos, bx + 1, by, bz, True)
        log_move(journal, jlen, 1, bx + 1, by, bz, 1)
    else:
        reverse_run(ent, pos, bx + 1, by)
        log_move(journal, jlen, 0, bx + 1, by, 0, 0)
        reverse_run(ent, pos, by + 1, bz)
        log_move(journal, jlen, 0, by + 1, bz, 0, 0)
    return qlen
