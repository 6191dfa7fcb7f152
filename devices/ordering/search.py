"""Pen-up travel minimisation: the order (and direction) in which to draw a set of paths.

Only the paths' end points matter. Two starting orders are built, nearest-neighbour (nearest
free end point, from neighbour lists and a k-d tree) and greedy matching of end points
(:mod:`construct`), and local search starts from the shorter: 2-opt (reverse a run of
paths; only when paths may be reversed), Or-opt (move a run of one to three paths elsewhere,
reversed or not) and 3-opt (swap two adjacent runs of any length, reversing either where
allowed), all driven by the neighbour lists, until no move improves; then iterated local search
(a kick, repair, keep only if shorter) until the effort budget is spent. Last, when paths may
be reversed, every path's direction is re-chosen for the final order by an exact dynamic
programme. The move loop is in :mod:`_open_search` (kicks: a double bridge on three short
adjacent runs at a long hop), compiled with numba for large inputs; reversible paths from
``COMPILE_FROM`` on take the cyclic search of :mod:`_cycle_search` instead (chained k-opt,
non-sequential moves; kicks of :mod:`_kicks`: ruin and recreate of an area up to
``RUIN_MAX_PATHS`` paths, random-walk double bridges above).

The effort budget is counted in move evaluations, not seconds, so a plan is the same on every
machine. The optional wall-clock budget is only a safety net on top of that: when it cuts the
search short the result depends on the machine's speed and load.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from devices.ordering import _cycle_search, _open_search, construct
from devices.ordering._shared import KICK_TOURNEY
from devices.ordering.construct import best_directions, greedy_matching
from devices.ordering.jit import is_compiled, note_compiled

DEFAULT_EVALUATIONS = None  # budget_for(n), or cycle_budget_for(n) for the cyclic search
COMPILE_FROM = 300  # paths: from here on the local search runs compiled (numba)
NEIGHBOURS = 8  # near end points listed per end point: the open search ...
CYCLE_NEIGHBOURS = 10  # ... and the cyclic search
K3 = 8  # neighbours tried at each step of a 3-opt move in the first descent ...
K3_KICK = 4  # ... and in the repairs after kicks (cheaper repairs leave effort for more kicks)
KICK_RUN = 3  # longest run of paths a double-bridge kick of the open search moves
# the cyclic search (reversible paths from COMPILE_FROM on):
CYCLE_KICK_RUN = 12  # fallback kicks (when the walks meet): runs of up to 3 paths, half up to this
K3_CYCLE_KICK = 0  # no 3-opt in the repairs after kicks: the k-opt covers those moves
# sequential k-opt in the first descent: up to KOPT_DEPTH hops cut, KOPT_BREADTH[l] near end
# points tried at level l (entry 0 unused), chained up to KOPT_CHAIN steps
KOPT_DEPTH = 5
KOPT_BREADTH = (0, 8, 6, 5, 4, 3)
KOPT_CHAIN = 30
# ... and in the repairs after kicks, shallower, so the effort buys more kicks
KOPT_DEPTH_KICK = 4
KOPT_BREADTH_KICK = (0, 10, 6, 3)
# non-sequential moves (two cycles bridged back into one) in the repairs only, scanning up to
# this many hops for the bridge; in the first descent they leave a start the kicks do worse from
BRIDGE_SCAN_KICK = 1000
# kicks: WALK_BRIDGES double bridges at once, found by random walks of WALK_STEPS steps over
# the neighbour lists ...
WALK_STEPS = 10
WALK_BRIDGES = 3
# ... but up to RUIN_MAX_PATHS paths, ruin and recreate of RUIN_SIZE items instead (above it,
# moving the ruined items out costs long shifts). BENCHMARKS.md, Devices, has the measurements
RUIN_SIZE = 80
RUIN_MAX_PATHS = 3_000


def budget_for(n: int) -> int:
    """Default effort of the open search, in move evaluations: compiled (``COMPILE_FROM``
    paths on), 4.5 M x (10,000 / n)^0.4, at least 4.5 M, at most 9 M and 9,000 a path (fewer
    paths have cheaper evaluations: shorter reversals); interpreted, 8,000 + 40 a path. A count,
    not a time, so that the plan is the same on every machine."""
    if n >= COMPILE_FROM:
        return int(min(9_000_000, 9_000 * n, max(4_500_000, 4_500_000 * (10_000 / n) ** 0.4)))
    return int(8_000 + 40 * n)


def cycle_budget_for(n: int) -> int:
    """Default effort of the cyclic search (reversible paths, ``COMPILE_FROM`` on), in move
    evaluations (the chained k-opt counts every end point it tries): 45,000 a path below 1,000
    paths (fewer paths settle sooner), 45 M up to 5,000, then 45 M x (5,000 / n)^0.14, never
    under 3,600 a path (what the first descent alone needs). An evaluation costs about the same
    up to 5,000 paths and more beyond, as the arrays outgrow the CPU caches: the exponent keeps
    the planning time about level."""
    if n < 1_000:
        return 45_000 * n
    if n <= 5_000:
        return 45_000_000
    return int(max(3_600 * n, 45_000_000 * (5_000 / n) ** 0.14))


def _compiled_kernels(reversible: bool) -> list:
    """The compiled entry points a plan of ``COMPILE_FROM`` paths or more runs: the search
    (the cyclic one for reversible paths) and the greedy matching of the starting order."""
    search = _cycle_search.compiled() if reversible else _open_search.compiled_improve()
    return [search, construct.compiled()["_match"]]


def search_compiled(reversible: bool) -> bool:
    """Whether numba's disk cache holds the compiled kernels that plans of ``COMPILE_FROM``
    paths or more run; False on a machine's first run, when they take 20-40 s of CPU to
    compile (and after their sources changed)."""
    return all(is_compiled(kernel) for kernel in _compiled_kernels(reversible))


@dataclass(frozen=True)
class Order:
    """``order[k]`` is the path drawn k-th; ``reverse[k]`` whether it is drawn end to start."""

    order: np.ndarray  # (N,) intp
    reverse: np.ndarray  # (N,) bool
    travel: float  # pen-up length, mm, from ``origin`` through every path
    greedy_travel: float  # the same for the nearest-neighbour order (never shorter than travel)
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


def neighbour_lists(starts: np.ndarray, ends: np.ndarray, k: int):
    """End point coordinates (id 2p: start of path p, 2p + 1: its end), their k-d tree, and
    for every end point the ids of its ``k`` nearest end points of other paths, nearest first
    ((2n, k) int64, -1 where there are fewer)."""
    n = len(starts)
    pts = np.empty((2 * n, 2))
    pts[0::2], pts[1::2] = starts, ends
    tree = cKDTree(pts)
    kq = min(k + 2, 2 * n)
    _, nb = tree.query(pts, k=kq)
    nb = np.atleast_2d(nb).astype(np.int64).reshape(2 * n, kq)
    mask = (nb >> 1) != (np.arange(2 * n)[:, None] >> 1)
    idx = np.argsort(~mask, axis=1, kind="stable")[:, :k]
    out = np.take_along_axis(nb, idx, 1)
    out[~np.take_along_axis(mask, idx, 1)] = -1
    if out.shape[1] < k:
        out = np.hstack([out, np.full((2 * n, k - out.shape[1]), -1, np.int64)])
    return pts, tree, out


def _greedy(pts, tree, nbl, n: int, reversible: bool, origin: np.ndarray):
    """Nearest free end point first. The precomputed neighbour lists answer most steps; a k-d
    tree over the free end points (rebuilt as they run out) answers the rest."""
    visited = [False] * n
    order = np.empty(n, np.intp)
    reverse = np.zeros(n, bool)
    free_ids = np.arange(2 * n) if reversible else np.arange(0, 2 * n, 2)
    ftree = cKDTree(pts[free_ids])
    alive = n

    def from_tree(cur):
        nonlocal free_ids, ftree
        if alive < len(free_ids) // (6 if reversible else 3) and len(free_ids) > 64:
            keep = ~np.asarray(visited)[free_ids // 2]
            free_ids = free_ids[keep]
            ftree = cKDTree(pts[free_ids])
        kq = 8
        while True:
            kq = min(kq, len(free_ids))
            _, idx = ftree.query(cur, k=kq)
            for c in np.atleast_1d(free_ids[idx]).tolist():
                if not visited[c >> 1]:
                    return c
            kq *= 4

    e = None
    cur_id = -1
    for k in range(n):
        e = None
        if cur_id >= 0:
            for c in nbl[cur_id]:
                if c >= 0 and not visited[c >> 1] and (reversible or not c & 1):
                    e = c
                    break
        if e is None:
            e = from_tree(origin if cur_id < 0 else pts[cur_id])
        p = e >> 1
        visited[p] = True
        alive -= 1
        order[k] = p
        reverse[k] = bool(e & 1)
        cur_id = e ^ 1  # leave by the other end
    return order, reverse


def order_paths(
    starts,
    ends,
    reversible: bool = True,
    origin=(0.0, 0.0),
    max_evaluations: int | None = DEFAULT_EVALUATIONS,
    time_budget: float | None = None,
    neighbours: int | None = None,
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
    max_evaluations : int, optional
        Effort budget for the improvement phase, in candidate-move evaluations (default:
        :func:`budget_for`).
    time_budget : float, optional
        Wall-clock cap in seconds for the improvement phase: a safety net only (when it cuts
        the search short, the result depends on the machine's speed and load).
    neighbours : int, optional
        Candidate end points per end point in the neighbour lists (default
        ``CYCLE_NEIGHBOURS`` for the cyclic search, ``NEIGHBOURS`` otherwise).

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
    fast = n >= COMPILE_FROM
    cyclic = reversible and fast
    if neighbours is None:
        neighbours = CYCLE_NEIGHBOURS if cyclic else NEIGHBOURS
    pts, tree, nb = neighbour_lists(starts, ends, max(neighbours, 10))
    order, reverse = _greedy(pts, tree, nb.tolist(), n, reversible, origin)
    greedy = travel_length(starts, ends, order, reverse, origin)
    m_order, m_reverse = greedy_matching(pts, nb, reversible, origin, fast)
    if travel_length(starts, ends, m_order, m_reverse, origin) < greedy:
        order, reverse = m_order, m_reverse
    if max_evaluations is None:
        max_evaluations = cycle_budget_for(n) if cyclic else budget_for(n)
    evals = 0
    near = np.ascontiguousarray(nb[:, :neighbours])
    if cyclic and max_evaluations > 0:
        seed = n * 1009 + 1
        order, reverse, evals = _improve_cycle(
            starts, ends, near, order, reverse, origin, max_evaluations, seed, time_budget
        )
    elif n >= 3 and max_evaluations > 0:
        order, reverse, evals = _improve(
            starts, ends, near, order, reverse, reversible, origin, max_evaluations, time_budget
        )
    travel = travel_length(starts, ends, order, reverse, origin)
    if reversible:  # exact for the order found; kept unless rounding made it no better
        dp = best_directions(starts, ends, order, origin, fast)
        dp_travel = travel_length(starts, ends, order, dp, origin)
        if dp_travel < travel:
            reverse, travel = dp, dp_travel
    if fast:
        note_compiled(_compiled_kernels(reversible))
    return Order(order, reverse, travel, greedy, evals)


def _improve(starts, ends, nb, order, reverse, reversible, origin, max_evals, time_budget):
    """Run the 2-opt / Or-opt / 3-opt / iterated local search of :mod:`_open_search`: one
    local search from every path, then kicks in chunks, checking the optional wall-clock
    budget between chunks. The kicks are seeded from the size and the chunk number."""
    n = len(starts)
    t_end = None if time_budget is None else time.perf_counter() + time_budget
    ent = np.empty(n + 1, np.int64)
    ent[0] = 2 * n
    ent[1:] = 2 * np.asarray(order, np.int64) + np.asarray(reverse, bool)
    pos = np.empty(n, np.int64)
    pos[order] = np.arange(1, n + 1)
    P = np.empty(2 * n + 2, np.complex128)
    P[0 : 2 * n : 2] = starts[:, 0] + 1j * starts[:, 1]
    P[1 : 2 * n : 2] = ends[:, 0] + 1j * ends[:, 1]
    P[2 * n :] = complex(origin[0], origin[1])
    args = (ent, pos, P, nb, bool(reversible))
    improve = _open_search.compiled_improve() if n >= COMPILE_FROM else _open_search.improve
    # one local search from every path, to its end (or the whole budget) ...
    evals = int(improve(*args, 0, max_evals, True, False, 0, KICK_RUN, K3))
    # ... then kicks, in chunks so the optional wall-clock budget can stop them
    chunk = 0
    chunk_evals = max(50_000, max_evals // 20)
    while evals < max_evals:
        if t_end is not None and time.perf_counter() > t_end:
            break
        limit = min(max_evals, evals + chunk_evals)
        evals = int(
            improve(*args, evals, limit, False, True, n * 1009 + chunk + 1, KICK_RUN, K3_KICK)
        )
        chunk += 1
    return (ent[1:] >> 1).astype(np.intp), (ent[1:] & 1).astype(bool), evals


def _improve_cycle(starts, ends, nb, order, reverse, origin, max_evals, seed, time_budget):
    """Run the iterated 2-opt / Or-opt / 3-opt / k-opt of :mod:`_cycle_search` (paths
    reversible; the k-opt chained):
    the order closed into a cycle through a dummy item (its end points: the tool's start,
    id 2n, and a free end, id 2n + 1), read back into an open order from the dummy."""
    t, pos, X, Y, nb2 = cycle_arrays(starts, ends, nb, order, reverse, origin)
    improve = _cycle_search.compiled()
    t_end = None if time_budget is None else time.perf_counter() + time_budget
    evals = chunk = 0
    chunk_evals = max(50_000, max_evals // 20)
    breadth = np.array(KOPT_BREADTH, np.int64)
    breadth_kick = np.array(KOPT_BREADTH_KICK, np.int64)
    while evals < max_evals:  # in chunks, so that the optional wall-clock budget can stop it
        if chunk and t_end is not None and time.perf_counter() > t_end:
            break
        limit = max_evals if t_end is None else min(max_evals, evals + chunk_evals)
        evals, _, _ = improve(
            t,
            pos,
            X,
            Y,
            nb2,
            True,
            evals,
            limit,
            seed + chunk,
            CYCLE_KICK_RUN,
            KICK_TOURNEY,
            K3,
            K3_CYCLE_KICK,
            chunk == 0,
            KOPT_DEPTH,
            KOPT_DEPTH_KICK,
            breadth,
            KOPT_CHAIN,
            0,
            BRIDGE_SCAN_KICK,
            breadth_kick,
            WALK_STEPS,
            WALK_BRIDGES,
            RUIN_SIZE if len(starts) <= RUIN_MAX_PATHS else 0,
        )
        chunk += 1
    order, reverse = open_order(t, pos)
    return order, reverse, int(evals)


def cycle_arrays(starts, ends, nb, order, reverse, origin):
    """The cycle of :mod:`_cycle_search` for an open order: ``t`` ((n + 1,) int64 entry ids,
    the dummy first), ``pos`` ((n + 1,) int64), ``X``, ``Y`` ((2n + 2,) float end point
    coordinates, the dummy's two at ``origin``) and the neighbour lists ``nb`` ((2n, K)
    int64) with two rows added for the dummy: the tool's start gets the end points nearest
    to it, the free end none (it is at zero distance from everything)."""
    n = len(starts)
    m = n + 1
    t = np.empty(m, np.int64)
    t[0] = 2 * n + 1  # the dummy, entered by its free end, left at the tool's start
    t[1:] = 2 * np.asarray(order, np.int64) + np.asarray(reverse, bool)
    pos = np.empty(m, np.int64)
    pos[t >> 1] = np.arange(m)
    X = np.empty(2 * m)
    Y = np.empty(2 * m)
    X[0 : 2 * n : 2], Y[0 : 2 * n : 2] = starts[:, 0], starts[:, 1]
    X[1 : 2 * n : 2], Y[1 : 2 * n : 2] = ends[:, 0], ends[:, 1]
    X[2 * n :], Y[2 * n :] = origin[0], origin[1]
    k = nb.shape[1]
    nb2 = np.full((2 * m, k), -1, np.int64)
    nb2[: 2 * n] = nb
    near = np.argsort(np.hypot(X[: 2 * n] - origin[0], Y[: 2 * n] - origin[1]), kind="stable")
    nb2[2 * n, : min(k, 2 * n)] = near[:k]
    return t, pos, X, Y, nb2


def open_order(t: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The open order (and directions) of a cycle of :mod:`_cycle_search`, read from the
    dummy: forward when it is entered by its free end, else backward with every path
    flipped (the same hops, the same length)."""
    n = len(t) - 1
    d0 = pos[n]
    if t[d0] == 2 * n + 1:
        seq = np.roll(t, -d0)[1:]
    else:
        seq = (np.roll(t, -d0 - 1)[::-1] ^ 1)[1:]
    return (seq >> 1).astype(np.intp), (seq & 1).astype(bool)
