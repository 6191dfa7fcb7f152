"""Pen-up travel minimisation: the order (and direction) in which to draw a set of paths.

Only the paths' end points matter. The order is built greedily (nearest free end point, found
with a k-d tree) and then improved by 2-opt (reverse a run of paths; only when paths may be
reversed) and Or-opt (move a run of one to three paths elsewhere, reversed or not), both driven by
neighbour lists from the same k-d tree, until no move improves or the effort budget is spent.

The effort budget is counted in move evaluations, not seconds, so a plan is the same on every
machine; an optional wall-clock budget caps the time on top of that.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

DEFAULT_EVALUATIONS = 3_000_000


@dataclass(frozen=True)
class Order:
    """``order[k]`` is the path drawn k-th; ``reverse[k]`` whether it is drawn end to start."""

    order: np.ndarray  # (N,) intp
    reverse: np.ndarray  # (N,) bool
    travel: float  # pen-up length, mm, from ``origin`` through every path
    greedy_travel: float
    evaluations: int


def travel_length(starts, ends, order, reverse, origin=None) -> float:
    """Pen-up length (mm) of drawing paths in ``order``; from ``origin`` if given.

    ``starts``, ``ends``: (N, 2) float end points of each path; ``order``: (N,) ints;
    ``reverse``: (N,) bool, True where the k-th drawn path runs from its end to its start.
    """
    starts = np.asarray(starts, float)[order]
    ends = np.asarray(ends, float)[order]
    rev = np.asarray(reverse, bool)[:, None]
    entry = np.where(rev, ends, starts)
    exit_ = np.where(rev, starts, ends)
    hops = np.hypot(*(entry[1:] - exit_[:-1]).T).sum()
    if origin is not None and len(entry):
        hops += float(np.hypot(*(entry[0] - np.asarray(origin, float))))
    return float(hops)


def _greedy(starts: np.ndarray, ends: np.ndarray, reversible: bool, origin: np.ndarray):
    n = len(starts)
    if reversible:
        pts = np.empty((2 * n, 2))
        pts[0::2], pts[1::2] = starts, ends
    else:
        pts = starts.copy()
    ids = np.arange(len(pts))
    visited = np.zeros(n, bool)
    order = np.empty(n, np.intp)
    reverse = np.zeros(n, bool)
    tree, tree_ids = cKDTree(pts), ids
    alive = len(pts)
    cur = origin
    for k in range(n):
        # Rebuild the tree over the free end points once most of it is spent, so queries
        # never wade through visited points.
        if alive < len(tree_ids) // 3 and len(tree_ids) > 64:
            keep = ~visited[tree_ids // 2] if reversible else ~visited[tree_ids]
            tree_ids = tree_ids[keep]
            tree = cKDTree(pts[tree_ids])
        kq = 8
        while True:
            kq = min(kq, len(tree_ids))
            _, idx = tree.query(cur, k=kq)
            idx = np.atleast_1d(idx)
            cand = tree_ids[idx]
            paths = cand // 2 if reversible else cand
            free = np.flatnonzero(~visited[paths])
            if len(free):
                e = int(cand[free[0]])
                break
            kq *= 4
        p = e // 2 if reversible else e
        rev = reversible and (e & 1) == 1
        visited[p] = True
        alive -= 2 if reversible else 1
        order[k] = p
        reverse[k] = rev
        cur = starts[p] if rev else ends[p]
    return order, reverse


def order_paths(
    starts,
    ends,
    reversible: bool = True,
    origin=(0.0, 0.0),
    max_evaluations: int = DEFAULT_EVALUATIONS,
    time_budget: float | None = None,
    neighbours: int = 8,
) -> Order:
    """Order paths to minimise pen-up travel.

    Parameters
    ----------
    starts, ends : (N, 2) array_like of float
        First and last point of every path, mm.
    reversible : bool
        Whether a path may be drawn end to start (pens yes, brushes no).
    origin : (2,) array_like
        Where the tool is before the first path.
    max_evaluations : int
        Effort budget for the improvement phase, in candidate-move evaluations.
    time_budget : float, optional
        Wall-clock cap in seconds for the improvement phase (makes the result machine-dependent).
    neighbours : int
        Candidate end points per end point in the neighbour lists.

    Returns
    -------
    Order
    """
    starts = np.asarray(starts, float).reshape(-1, 2)
    ends = np.asarray(ends, float).reshape(-1, 2)
    origin = np.asarray(origin, float)
    n = len(starts)
    if n == 0:
        return Order(np.zeros(0, np.intp), np.zeros(0, bool), 0.0, 0.0, 0)
    order, reverse = _greedy(starts, ends, reversible, origin)
    greedy = travel_length(starts, ends, order, reverse, origin)
    if n < 3 or max_evaluations <= 0:
        return Order(order, reverse, greedy, greedy, 0)
    order, reverse, evals = _improve(
        starts, ends, order, reverse, reversible, origin, max_evaluations, time_budget, neighbours
    )
    travel = travel_length(starts, ends, order, reverse, origin)
    return Order(order, reverse, travel, greedy, evals)


def _improve(starts, ends, order, reverse, reversible, origin, max_evals, time_budget, kn):
    """2-opt + Or-opt with neighbour lists and a queue of paths to look at ("don't-look bits").

    Positions 0..n: position 0 is the fixed origin, position q >= 1 holds path ``ordr[q]``
    entered at ``A[q]`` and left at ``B[q]`` (complex numbers, for cheap distances).
    """
    n = len(starts)
    t_end = None if time_budget is None else time.perf_counter() + time_budget
    S = (starts[:, 0] + 1j * starts[:, 1]).tolist()
    E = (ends[:, 0] + 1j * ends[:, 1]).tolist()
    o = complex(origin[0], origin[1])
    ordr = [-1] + order.tolist()
    rv = [False] + reverse.tolist()
    A = [o] + [E[p] if r else S[p] for p, r in zip(order.tolist(), reverse.tolist(), strict=True)]
    B = [o] + [S[p] if r else E[p] for p, r in zip(order.tolist(), reverse.tolist(), strict=True)]
    pos = np.empty(n, np.intp)
    pos[order] = np.arange(1, n + 1)

    # Neighbour lists over end points: id 2p is the start of path p, 2p + 1 its end.
    pts = np.empty((2 * n, 2))
    pts[0::2], pts[1::2] = starts, ends
    k = min(kn + 2, 2 * n)
    _, nb = cKDTree(pts).query(pts, k=k)
    nbl = [[int(c) for c in row if c >> 1 != i >> 1][:kn] for i, row in enumerate(nb.tolist())]
    P = [complex(x, y) for x, y in pts.tolist()]

    def ends_of(q):
        """End point ids (entry, exit) of the path at position q."""
        p = ordr[q]
        return (2 * p + 1, 2 * p) if rv[q] else (2 * p, 2 * p + 1)

    def reverse_run(lo, hi):
        """Reverse positions lo..hi (inclusive), flipping every path in it."""
        a, b = A[lo : hi + 1], B[lo : hi + 1]
        A[lo : hi + 1] = b[::-1]
        B[lo : hi + 1] = a[::-1]
        ordr[lo : hi + 1] = ordr[lo : hi + 1][::-1]
        rv[lo : hi + 1] = [not r for r in rv[lo : hi + 1][::-1]]
        pos[ordr[lo : hi + 1]] = np.arange(lo, hi + 1)

    def move_run(s, e, t, flip):
        """Move positions s..e to just after position t (t outside s-1..e), maybe flipped."""
        seg_o, seg_r, seg_a, seg_b = ordr[s : e + 1], rv[s : e + 1], A[s : e + 1], B[s : e + 1]
        if flip:
            seg_o, seg_a, seg_b = seg_o[::-1], seg_b[::-1], seg_a[::-1]
            seg_r = [not r for r in seg_r[::-1]]
        for lst, seg in ((ordr, seg_o), (rv, seg_r), (A, seg_a), (B, seg_b)):
            if t > e:
                lst[s : t + 1] = lst[e + 1 : t + 1] + seg
            else:
                lst[t + 1 : e + 1] = seg + lst[t + 1 : s]
        lo, hi = (s, t) if t > e else (t + 1, e)
        pos[ordr[lo : hi + 1]] = np.arange(lo, hi + 1)

    queue = list(range(n - 1, -1, -1))
    queued = [True] * n
    evals = 0
    eps = 1e-9

    def push_path(p):
        if p >= 0 and not queued[p]:
            queued[p] = True
            queue.append(p)

    def push(q):
        if 1 <= q <= n:
            push_path(ordr[q])

    while queue and evals < max_evals:
        if t_end is not None and (evals & 0x3FF) == 0 and time.perf_counter() > t_end:
            break
        p = queue.pop()
        queued[p] = False
        q = int(pos[p])
        improved = False

        # 2-opt on the edges into and out of this path: edge i joins B[i] -> A[i+1].
        if reversible:
            for i in (q - 1, q):
                if i >= n:
                    continue
                bi, ai1 = B[i], A[i + 1]
                d_old = abs(bi - ai1)
                # new edge B[i] -> B[j]: candidates near B[i] that are exits
                cands = nbl[ends_of(i)[1]] if i >= 1 else ()
                for c in cands:
                    evals += 1
                    dc = abs(P[c] - bi)
                    if dc >= d_old:
                        break
                    j = int(pos[c >> 1])
                    if ends_of(j)[1] != c or j == i:
                        continue
                    lo, hi = (i, j) if i < j else (j, i)
                    gain = abs(B[lo] - A[lo + 1]) - abs(B[lo] - B[hi])
                    if hi < n:
                        gain += abs(B[hi] - A[hi + 1]) - abs(A[lo + 1] - A[hi + 1])
                    if gain > eps:
                        reverse_run(lo + 1, hi)
                        for x in (lo, lo + 1, hi, hi + 1):
                            push(x)
                        improved = True
                        break
                if improved:
                    break
                # new edge A[i+1] -> A[j+1]: candidates near A[i+1] that are entries
                for c in nbl[ends_of(i + 1)[0]]:
                    evals += 1
                    dc = abs(P[c] - ai1)
                    if dc >= d_old:
                        break
                    r = int(pos[c >> 1])
                    if ends_of(r)[0] != c:
                        continue
                    j = r - 1
                    if j == i:
                        continue
                    lo, hi = (i, j) if i < j else (j, i)
                    gain = (
                        abs(B[lo] - A[lo + 1])
                        + abs(B[hi] - A[hi + 1])
                        - abs(B[lo] - B[hi])
                        - abs(A[lo + 1] - A[hi + 1])
                    )
                    if gain > eps:
                        reverse_run(lo + 1, hi)
                        for x in (lo, lo + 1, hi, hi + 1):
                            push(x)
                        improved = True
                        break
                if improved:
                    break
        if improved:
            push(q)
            continue

        # Or-opt: move the run q..e (1 to 3 paths) between t and t+1.
        for length in (1, 2, 3):
            s, e = q, q + length - 1
            if e > n:
                break
            remove = abs(B[s - 1] - A[s])
            if e < n:
                remove += abs(B[e] - A[e + 1]) - abs(B[s - 1] - A[e + 1])
            if remove <= eps:
                continue
            best = None
            entry_id, exit_id = ends_of(s)[0], ends_of(e)[1]
            for from_entry, near, c_list in (
                (True, A[s], nbl[entry_id]),
                (False, B[e], nbl[exit_id]),
            ):
                for c in c_list:
                    evals += 1
                    if abs(P[c] - near) >= remove:
                        break
                    r = int(pos[c >> 1])
                    if s <= r <= e:
                        continue
                    is_exit = ends_of(r)[1] == c
                    # Which insertion does this candidate propose?
                    if from_entry:
                        t, flip = (r, False) if is_exit else (r - 1, True)
                    else:
                        t, flip = (r, True) if is_exit else (r - 1, False)
                    if s - 1 <= t <= e or (flip and not reversible):
                        continue
                    if t < n:
                        base = abs(B[t] - A[t + 1])
                        add = (
                            abs(B[t] - B[e]) + abs(A[s] - A[t + 1])
                            if flip
                            else abs(B[t] - A[s]) + abs(B[e] - A[t + 1])
                        ) - base
                    else:
                        add = abs(B[t] - B[e]) if flip else abs(B[t] - A[s])
                    gain = remove - add
                    if gain > eps and (best is None or gain > best[0]):
                        best = (gain, t, flip)
            if best is not None:
                _, t, flip = best
                touched = [ordr[x] for x in (s - 1, e + 1, t, t + 1) if 1 <= x <= n]
                touched += ordr[s : e + 1]
                move_run(s, e, t, flip)
                for x in touched:
                    push_path(x)
                improved = True
                break

    order = np.asarray(ordr[1:], np.intp)
    reverse = np.asarray(rv[1:], bool)
    return order, reverse, evals
