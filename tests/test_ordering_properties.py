"""Pen-up ordering: invariants (hypothesis) and known answers for the starting orders, the
local search and the direction programme of :mod:`devices.ordering`."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from devices.ordering import (
    _bridge,
    _cycle_moves,
    _cycle_search,
    _kicks,
    _kopt,
    _kopt_cycle,
    _open_moves,
    _open_search,
    _shared,
    best_directions,
    cycle_arrays,
    greedy_matching,
    hop_arrays,
    neighbour_lists,
    open_order,
    order_paths,
    search,
    travel_length,
)


def random_lines(n: int, seed: int, longest: float):
    rng = np.random.default_rng(seed)
    a = rng.uniform([0, 0], [300, 200], (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    b = a + np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(0, longest, n)[:, None]
    return a, b


def nearest_neighbour_travel(a, b, reversible: bool, origin) -> float:
    """Travel of the plain nearest-neighbour order, by brute force (independent of ours)."""
    n = len(a)
    left = set(range(n))
    cur = np.asarray(origin, float)
    total = 0.0
    while left:
        idx = np.array(sorted(left))
        d_start = np.hypot(*(a[idx] - cur).T)
        d_end = np.hypot(*(b[idx] - cur).T) if reversible else np.full(len(idx), np.inf)
        k = int(np.argmin(np.minimum(d_start, d_end)))
        p = int(idx[k])
        if d_end[k] < d_start[k]:
            total += d_end[k]
            cur = a[p]
        else:
            total += d_start[k]
            cur = b[p]
        left.remove(p)
    return total


cases = st.tuples(
    st.integers(1, 120),  # paths
    st.integers(0, 2**32 - 1),  # seed
    st.sampled_from([0.5, 5.0, 60.0]),  # longest line, mm
    st.booleans(),  # reversible
)


@settings(max_examples=60, deadline=None)
@given(cases)
def test_order_is_a_permutation_never_longer_than_nearest_neighbour(case):
    n, seed, longest, reversible = case
    a, b = random_lines(n, seed, longest)
    origin = (150.0, 0.0)
    o = order_paths(a, b, reversible=reversible, origin=origin)
    assert sorted(o.order.tolist()) == list(range(n))
    assert o.reverse.shape == (n,) and o.reverse.dtype == bool
    if not reversible:  # brushes keep their widest-end start
        assert not o.reverse.any()
    assert o.travel == pytest.approx(travel_length(a, b, o.order, o.reverse, origin))
    assert o.travel <= nearest_neighbour_travel(a, b, reversible, origin) + 1e-6
    assert o.travel <= o.greedy_travel + 1e-9


@settings(max_examples=25, deadline=None)
@given(cases)
def test_same_input_gives_the_same_order(case):
    n, seed, longest, reversible = case
    a, b = random_lines(n, seed, longest)
    o1 = order_paths(a, b, reversible=reversible)
    o2 = order_paths(a.copy(), b.copy(), reversible=reversible)
    assert (o1.order == o2.order).all() and (o1.reverse == o2.reverse).all()
    assert o1.travel == o2.travel


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 7), st.integers(0, 2**32 - 1))
def test_direction_programme_is_exact(n, seed):
    # against every one of the 2^n direction choices for a fixed order
    a, b = random_lines(n, seed, 40.0)
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    origin = np.array([10.0, 20.0])
    rev = best_directions(a, b, order, origin)
    got = travel_length(a, b, order, rev, origin)
    best = min(
        travel_length(a, b, order, np.array(r, bool), origin)
        for r in itertools.product([False, True], repeat=n)
    )
    assert got == pytest.approx(best, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 200), st.integers(0, 2**32 - 1), st.booleans())
def test_greedy_matching_is_a_permutation_and_keeps_directions(n, seed, reversible):
    a, b = random_lines(n, seed, 8.0)
    pts, _, nb = neighbour_lists(a, b, 10)
    order, reverse = greedy_matching(pts, nb, reversible, np.zeros(2))
    assert sorted(order.tolist()) == list(range(n))
    if not reversible:
        assert not reverse.any()


def test_greedy_matching_joins_a_chain_in_order():
    # segments [10i, 10i+5] on a line, shuffled: matching joins every 5 mm gap, giving one chain
    rng = np.random.default_rng(5)
    n = 50
    a = np.column_stack([10.0 * np.arange(n), np.zeros(n)])
    b = a + [5.0, 0.0]
    perm = rng.permutation(n)
    pts, _, nb = neighbour_lists(a[perm], b[perm], 10)
    order, reverse = greedy_matching(pts, nb, False, np.zeros(2))
    assert travel_length(a[perm], b[perm], order, reverse, (0, 0)) == pytest.approx(5.0 * (n - 1))


@pytest.mark.parametrize("n", [200, 2000])  # interpreted and compiled local search
def test_brush_strokes_reach_the_optimum_without_reversal(n):
    # the same segments all drawn left to right, shuffled; no reversal allowed: the best order
    # still walks them left to right with 5 mm hops
    rng = np.random.default_rng(11)
    a = np.column_stack([10.0 * np.arange(n), np.zeros(n)])
    b = a + [5.0, 0.0]
    perm = rng.permutation(n)
    o = order_paths(a[perm], b[perm], reversible=False, origin=(0, 0))
    assert not o.reverse.any()
    assert o.travel == pytest.approx(5.0 * (n - 1))


def test_local_search_improves_on_both_starts_for_random_lines():
    # 2,000 random short lines (compiled path): well below the nearest-neighbour order, and
    # below the greedy-matching start too
    a, b = random_lines(2000, 3, 10.0)
    o = order_paths(a, b, reversible=True)
    pts, _, nb = neighbour_lists(a, b, 10)
    order, reverse = greedy_matching(pts, nb, True, np.zeros(2))
    assert o.travel < 0.85 * o.greedy_travel
    assert o.travel < 0.9 * travel_length(a, b, order, reverse, (0, 0))


# ---- the move primitives and the local search of _open_search, on its own arrays ----------


def tour_arrays(a, b, order, reverse, origin):
    """The search's arrays for an order: ent (entry end point per position, ent[0] = 2n),
    pos (position of every path) and P (end points as complex, P[2n] = P[2n + 1] = origin)."""
    n = len(a)
    ent = np.concatenate([[2 * n], 2 * np.asarray(order) + np.asarray(reverse, int)]).astype(
        np.int64
    )
    pos = np.empty(n, np.int64)
    pos[np.asarray(order)] = np.arange(1, n + 1)
    P = np.empty(2 * n + 2, np.complex128)
    P[0 : 2 * n : 2] = a[:, 0] + 1j * a[:, 1]
    P[1 : 2 * n : 2] = b[:, 0] + 1j * b[:, 1]
    P[2 * n :] = complex(*origin)
    return ent, pos, P


def model_move(seq, s, e, t, flip):
    """Reference for _move_run on a list of (path, reversed) for positions 1..n."""
    run = seq[s - 1 : e]
    if flip:
        run = [(p, not r) for p, r in reversed(run)]
    rest = seq[: s - 1] + seq[e:]
    at = t if t < s else t - (e - s + 1)  # positions before the insertion point, run removed
    return rest[:at] + run + rest[at:]


moves = st.lists(
    st.tuples(st.booleans(), st.integers(0, 10**6), st.integers(0, 10**6), st.integers(0, 10**6)),
    min_size=1,
    max_size=30,
)


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 30), moves, st.booleans())
def test_reversals_and_run_moves_match_a_list_model_and_undo(n, ops, flip_any):

    ent = np.concatenate([[2 * n], 2 * np.arange(n)]).astype(np.int64)
    pos = np.arange(1, n + 1, dtype=np.int64)
    seq = [(p, False) for p in range(n)]
    journal = np.zeros((64, 5), np.int64)
    jlen = np.array([0], np.int64)
    for is_move, u, v, w in ops:
        if is_move:
            s = 1 + u % n
            e = s + v % (n - s + 1)
            outside = [t for t in range(0, n + 1) if not s - 1 <= t <= e]
            if not outside:
                continue
            t = outside[w % len(outside)]
            flip = flip_any and bool(w & 1)
            _open_moves.move_run(ent, pos, s, e, t, flip)
            _shared.log_move(journal, jlen, 1, s, e, t, int(flip))
            seq = model_move(seq, s, e, t, flip)
        else:
            lo = 1 + u % n
            hi = lo + v % (n - lo + 1)
            _open_moves.reverse_run(ent, pos, lo, hi)
            _shared.log_move(journal, jlen, 0, lo, hi, 0, 0)
            seq = seq[: lo - 1] + [(p, not r) for p, r in reversed(seq[lo - 1 : hi])] + seq[hi:]
        assert [(int(x) >> 1, bool(x & 1)) for x in ent[1:]] == seq
        assert (pos[ent[1:] >> 1] == np.arange(1, n + 1)).all()
        assert ent[0] == 2 * n
    _open_moves.undo(ent, pos, journal, jlen[0])
    assert (ent == np.concatenate([[2 * n], 2 * np.arange(n)])).all()
    assert (pos == np.arange(1, n + 1)).all()


@settings(max_examples=40, deadline=None)
@given(cases, st.booleans())
def test_local_search_and_kicks_never_lengthen_and_keep_directions(case, kicks):
    # _open_search.improve (interpreted) from a random order: every path once, the positions index
    # consistent, no path flipped without reversal, and never longer than where it started

    n, seed, longest, reversible = case
    if n < 3:
        return
    a, b = random_lines(n, seed, longest)
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    reverse = rng.random(n) < 0.5 if reversible else np.zeros(n, bool)
    origin = (150.0, 0.0)
    ent, pos, P = tour_arrays(a, b, order, reverse, origin)
    _, _, nb = neighbour_lists(a, b, 8)
    before = travel_length(a, b, order, reverse, origin)
    evals = _open_search.improve(ent, pos, P, nb, reversible, 0, 3000, True, kicks, seed + 1, 3, 8)
    assert evals >= 0
    got_order, got_rev = ent[1:] >> 1, (ent[1:] & 1).astype(bool)
    assert sorted(got_order.tolist()) == list(range(n))
    assert (pos[got_order] == np.arange(1, n + 1)).all()
    if not reversible:
        assert not got_rev.any()
    assert travel_length(a, b, got_order, got_rev, origin) <= before + 1e-9


# ---- the cyclic search of _cycle_search (reversible paths, compiled from 300 on) -------------


def cycle_length(t, X, Y):
    """Length of the cycle (the free end, id 2n + 1, at zero distance from everything)."""
    free = len(X) - 1
    total = 0.0
    for i in range(len(t)):
        a, b = int(t[i]) ^ 1, int(t[(i + 1) % len(t)])
        if free not in (a, b):
            total += float(np.hypot(X[a] - X[b], Y[a] - Y[b]))
    return total


def hops(t):
    """The cycle's hops as unordered pairs of end point ids: they fix it up to where it is
    read from and in which direction."""
    m = len(t)
    return sorted(tuple(sorted((int(t[i]) ^ 1, int(t[(i + 1) % m])))) for i in range(m))


def partners(t):
    """Each end point's partner across its hop, by the definition: the exit of position i
    and the entry of i + 1."""
    m = len(t)
    want = np.empty(2 * m, np.int64)
    for i in range(m):
        a, b = int(t[i]) ^ 1, int(t[(i + 1) % m])
        want[a], want[b] = b, a
    return want


def assert_hops_kept(t, hop, hlen, X=None, Y=None, key=None):
    """``hop`` / ``hlen`` as _cycle_moves must keep them through every move: each end
    point's hop partner, and that hop's length or -1 (unknown). The length is checked
    against the end points' coordinates (bit for bit: the search compares them with lengths
    it computes afresh) or, without coordinates, against ``key`` of the pair (a stand-in
    length planted before the moves: a hop that changed must have been forgotten)."""
    assert (hop == partners(t)).all()
    known = np.flatnonzero(hlen != -1.0)
    for e in known:
        f = int(hop[e])
        if X is None:
            want = key(e, f)
        elif len(X) - 1 in (e, f):  # the free end: zero from everything
            want = 0.0
        else:
            dx, dy = X[e] - X[f], Y[e] - Y[f]
            want = float(np.sqrt(dx * dx + dy * dy))
        assert hlen[e] == want, (e, f, hlen[e], want)


def same_way(t, items_dir) -> bool:
    """Whether every item (the dummy too) is entered as in ``items_dir``, or every one the
    other way (the same cycle stored in the array read backward: no path flipped)."""
    now = {int(x) >> 1: int(x) & 1 for x in t}
    return now == items_dir or now == {p: 1 - f for p, f in items_dir.items()}


small_cases = st.tuples(
    st.integers(4, 50),  # paths (interpreted search with 3-opt: kept small)
    st.integers(0, 2**32 - 1),  # seed
    st.sampled_from([0.5, 5.0, 60.0]),  # longest line, mm
    st.booleans(),  # reversible
)


def random_cycle(n, seed, longest, reversible, width=8):
    a, b = random_lines(n, seed, longest)
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    reverse = rng.random(n) < 0.5 if reversible else np.zeros(n, bool)
    _, _, nb = neighbour_lists(a, b, width)
    origin = np.array([150.0, 0.0])
    return a, b, origin, cycle_arrays(a, b, nb, order, reverse, origin)


def move_scratch(m, rows=64):
    """A journal (and its flips), a run buffer and an empty queue for single moves on a cycle
    of m items."""
    journal = np.zeros((rows, 5), np.int64)
    flips = np.zeros(rows, np.bool_)
    return journal, flips, np.empty(4, np.int64), np.zeros(m, np.int64), np.zeros(m, np.bool_)


def full_search(search, t, pos, hop, hlen, X, Y, nb, rev, mv, kw, journal, jlen, flips, buf):
    """``search`` (_cycle_search.local_search, interpreted or compiled) from every item of the
    cycle, with no limit on evaluations. Returns (gain, qlen, evals)."""
    m = len(t)
    queue = np.array([int(x) >> 1 for x in t[::-1]], np.int64)
    queued = np.ones(m, np.bool_)
    ws = (queue, queued, buf, journal, flips, jlen, np.empty(1, np.int64), np.zeros(m, np.bool_))
    return search(t, pos, hop, hlen, X, Y, nb, rev, m, 0, 10**12, mv, kw, ws)


@settings(max_examples=80, deadline=None)
@given(st.integers(4, 30), moves, st.booleans())
def test_cycle_moves_keep_every_item_and_undo_to_the_same_cycle(m, ops, flip_any):

    t = 2 * np.arange(m, dtype=np.int64)
    pos = np.arange(m, dtype=np.int64)
    hop, hlen = hop_arrays(t)

    def key(e, f):  # a stand-in length for the hop e - f, the same from either end
        return float(min(e, f) * 1000 + max(e, f))

    hlen[:] = [key(e, int(hop[e])) for e in range(2 * m)]
    seq = [(p, False) for p in range(m)]  # a list model of the cycle: (item, flipped)
    start = hops(t)
    journal = np.zeros((64, 5), np.int64)
    flips = np.zeros(64, np.bool_)
    jlen = np.array([0], np.int64)
    buf = np.empty(4, np.int64)
    for is_move, u, v, w in ops:
        where = {p: x for x, (p, _) in enumerate(seq)}  # the model's index of every item
        if is_move:  # a run of 1 to 3 items from position s into hop c, maybe flipped
            k = 1 + v % 3
            if k >= m - 1:
                continue
            s = u % m
            c = (s + k + w % (m - k - 1)) % m  # any hop but the two at the run
            flip = flip_any and bool(w & 1)
            x0 = where[int(t[s]) >> 1]
            step = 1 if seq[x0][1] == bool(t[s] & 1) else -1  # the model may read it backward
            run = [seq[(x0 + step * r) % m] for r in range(k)]
            rest = [seq[(x0 + step * (k + r)) % m] for r in range(m - k)]
            if step < 0:
                run = [(p, not f) for p, f in run]
                rest = [(p, not f) for p, f in rest]
            at = (c - (s + k - 1)) % m  # items of rest up to the hop
            if flip:
                run = [(p, not f) for p, f in reversed(run)]
            seq = rest[:at] + run + rest[at:]
            before = int(t[(s + k) % m]) >> 1
            flips[jlen[0]] = flip
            new = _cycle_moves.or_move(t, pos, hop, hlen, s, k, c, flip, buf)
            _shared.log_move(journal, jlen, 1, int(t[new]) >> 1, k, before, 0)
        else:  # the 2-opt move on hops i, j: items i+1 .. j reversed (or the other side)
            i, j = u % m, v % m
            if i == j:
                continue
            length = (j - i) % m
            x0 = where[int(t[(i + 1) % m]) >> 1]
            step = 1 if seq[x0][1] == bool(t[(i + 1) % m] & 1) else -1
            seq = [seq[(x0 + step * r) % m] for r in range(m)]  # items i+1 .. j first
            if step < 0:
                seq = [(p, not f) for p, f in seq]
            seq = [(p, not f) for p, f in reversed(seq[:length])] + seq[length:]
            st_, ln = _cycle_moves.two_opt_move(t, pos, hop, hlen, i, j)
            _shared.log_move(journal, jlen, 0, int(t[st_]) >> 1, ln, 0, 0)
        model = np.array([2 * p + f for p, f in seq], np.int64)
        assert hops(t) == hops(model)
        assert (pos[t >> 1] == np.arange(m)).all()
        assert_hops_kept(t, hop, hlen, key=key)
    _cycle_search.undo(t, pos, hop, hlen, journal, jlen[0], buf, flips)
    assert hops(t) == start
    assert (pos[t >> 1] == np.arange(m)).all()
    assert_hops_kept(t, hop, hlen, key=key)


@settings(max_examples=60, deadline=None)
@given(
    small_cases,
    st.sampled_from(
        [
            (8, 0, 0, 0),
            (0, 5, 0, 0),
            (8, 5, 0, 0),
            (0, 3, 0, 0),
            (0, 5, 30, 0),
            (8, 3, 4, 0),
            (0, 4, 2, 0),
            (0, 0, 0, 1000),
            (0, 4, 30, 5),
            (8, 5, 30, 1000),
        ]
    ),
)
def test_cycle_search_gains_what_it_says_and_undoes(case, depths):
    # _cycle_search.local_search (interpreted; 3-opt from k3 neighbours, sequential k-opt up to
    # kmax, chained up to `chain` steps, non-sequential moves scanning up to `scan` hops) from a
    # random cycle: the length drops by exactly the gain it reports, every item stays once,
    # nothing flips without reversal; the journal restores the starting cycle (a chain's
    # kept steps are in it, its undone ones not)

    n, seed, longest, reversible = case
    k3, kmax, chain, scan = depths
    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, longest, reversible)
    hop, hlen = hop_arrays(t)
    m = n + 1
    items_dir = {int(x) >> 1: int(x) & 1 for x in t}
    start, before = hops(t), cycle_length(t, X, Y)
    journal = np.zeros((4096, 5), np.int64)
    flips = np.zeros(4096, np.bool_)
    jlen = np.array([0], np.int64)
    buf = np.empty(4, np.int64)
    mv = np.array([k3, kmax, 5, 3, 2, 1, 1, chain, scan], np.int64)
    kw = _kopt.kopt_work(m, chain, X, Y, nb, 2 * m - 1)
    gain, _, evals = full_search(
        _cycle_search.local_search,
        t,
        pos,
        hop,
        hlen,
        X,
        Y,
        nb,
        reversible,
        mv,
        kw,
        journal,
        jlen,
        flips,
        buf,
    )
    assert gain >= 0 and evals > 0
    assert cycle_length(t, X, Y) == pytest.approx(before - gain, abs=1e-6)
    assert sorted((t >> 1).tolist()) == list(range(m))
    assert (pos[t >> 1] == np.arange(m)).all()
    if not reversible:
        assert same_way(t, items_dir)
    assert_hops_kept(t, hop, hlen, X, Y)
    _cycle_search.undo(t, pos, hop, hlen, journal, jlen[0], buf, flips)
    assert hops(t) == start
    assert_hops_kept(t, hop, hlen, X, Y)


@settings(max_examples=40, deadline=None)
@given(small_cases, st.booleans(), st.sampled_from([(0, 0), (3, 0), (10, 0), (10, 5), (10, 30)]))
def test_cycle_kicks_never_lengthen_and_read_back_as_the_same_travel(case, initial, kind):
    # _cycle_search.improve (interpreted) with kicks (adjacent runs, random-walk double bridges of
    # `walk` steps, or ruin and recreate of `ruin` items where paths may be reversed, repaired
    # with k-opt and non-sequential moves): never longer than where it started, every item
    # once, no path flipped without reversal; the open order read from the dummy has the
    # cycle's length as its travel from the origin

    walk, ruin = kind
    n, seed, longest, reversible = case
    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, longest, reversible)
    m = n + 1
    before = cycle_length(t, X, Y)
    items_dir = {int(x) >> 1: int(x) & 1 for x in t}
    breadth = np.array([0, 8, 6, 5, 4, 3], np.int64)
    kick_breadth = np.array([0, 8, 6, 3], np.int64)
    evals, kicks, kept = _cycle_search.improve(
        t,
        pos,
        X,
        Y,
        nb,
        reversible,
        0,
        3000,
        seed,
        12,
        3,
        8,
        0,
        initial,
        *(
            (4, 4, breadth, 5, 1000 if walk < 10 else 0, 1000, kick_breadth, walk, 3, ruin)
            if walk
            else ()
        ),
    )
    if m >= 10:  # kicks spend the whole budget ...
        assert evals >= 3000 and 0 <= kept <= kicks
    else:  # ... but a cycle of under 10 items gets only the local search, no kicks
        assert kicks == 0 and kept == 0
        if not walk:  # (chained k-opt on a few items may spend the budget on its own)
            assert evals < 3000
    assert cycle_length(t, X, Y) <= before + 1e-9
    assert sorted((t >> 1).tolist()) == list(range(m))
    assert (pos[t >> 1] == np.arange(m)).all()
    order, reverse = open_order(t, pos)
    assert sorted(order.tolist()) == list(range(n))
    if not reversible:  # brushes keep their widest-end start
        assert same_way(t, items_dir)
        assert not reverse.any()
    assert travel_length(a, b, order, reverse, origin) == pytest.approx(cycle_length(t, X, Y))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**32 - 1), st.booleans())
def test_open_order_reads_any_cycle_from_the_dummy(n, seed, backward):
    # the dummy anywhere, entered either way: the open order's travel is the cycle's length
    a, b, origin, (t, pos, X, Y, _) = random_cycle(n, seed, 5.0, True)
    m = n + 1
    rng = np.random.default_rng(seed)
    t = np.roll(t, int(rng.integers(0, m)))
    if backward:
        t = t[::-1] ^ 1
    pos[t >> 1] = np.arange(m)
    order, reverse = open_order(t, pos)
    assert sorted(order.tolist()) == list(range(n))
    assert travel_length(a, b, order, reverse, origin) == pytest.approx(cycle_length(t, X, Y))


@settings(max_examples=20, deadline=None)
@given(st.integers(12, 40), st.integers(0, 2**32 - 1))
def test_cycle_three_opt_breadth_stops_at_the_neighbour_lists(n, seed):
    # a 3-opt breadth above the lists' width is the lists' width (it used to read past each
    # row: the next row's ids compiled, an IndexError interpreted)

    got = []
    for k3 in (4, 9):
        _, _, _, (t, pos, X, Y, nb2) = random_cycle(n, seed, 5.0, True, width=4)
        _cycle_search.improve(t, pos, X, Y, nb2, True, 0, 2000, seed, 12, 3, k3, k3, True)
        got.append(t.copy())
    assert (got[0] == got[1]).all()


def cycles_after(t, cut, added) -> int:
    """How many cycles the end points form with each path's own edge, the hops of ``t`` not
    in ``cut`` and the ``added`` edges (brute force, for checking :mod:`_kopt`)."""
    m = len(t)
    adj = {e: [e ^ 1] for e in range(2 * m)}
    for i in range(m):
        h = tuple(sorted((int(t[i]) ^ 1, int(t[(i + 1) % m]))))
        if h not in cut:
            adj[h[0]].append(h[1])
            adj[h[1]].append(h[0])
    for a, b in added:
        adj[a].append(b)
        adj[b].append(a)
    seen, count = set(), 0
    for s in adj:
        if s in seen:
            continue
        count += 1
        stack = [s]
        while stack:
            x = stack.pop()
            if x not in seen:
                seen.add(x)
                stack.extend(adj[x])
    return count


@settings(max_examples=150, deadline=None)
@given(st.integers(3, 40), st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_kopt_one_cycle_test_and_move_agree_with_brute_force(m, k, seed):
    # any k hops cut, joined back sequentially (t2 - t3, ..., t2k - t1): _kopt says
    # "one cycle" exactly when a brute-force count finds one; a move it then makes leaves the
    # cycle with exactly the old hops minus the cut plus the added edges

    k = min(k, m)
    rng = np.random.default_rng(seed)
    t = 2 * rng.permutation(m).astype(np.int64) + rng.integers(0, 2, m)
    pos = np.empty(m, np.int64)
    pos[t >> 1] = np.arange(m)
    hop, hlen = hop_arrays(t)
    T = np.empty(2 * k, np.int64)
    for j, h in enumerate(rng.choice(m, k, replace=False)):
        a, b = int(t[h]) ^ 1, int(t[(h + 1) % m])
        T[2 * j], T[2 * j + 1] = (a, b) if rng.random() < 0.5 else (b, a)
    added = [(int(T[2 * j + 1]), int(T[(2 * j + 2) % (2 * k)])) for j in range(k)]
    if any(a == b ^ 1 for a, b in added):
        return  # an edge a path already has: the search never proposes one
    cut = {tuple(sorted((int(T[2 * j]), int(T[2 * j + 1])))) for j in range(k)}
    work = [np.empty(2 * k, np.int64) for _ in range(3)] + [np.empty(2 * k, np.bool_)]
    one = _kopt_cycle.one_cycle(t, pos, T, 2 * k, *work)
    assert one == (cycles_after(t, cut, added) == 1)
    if not one:
        return
    old = set(hops(t))
    queue = np.empty(m, np.int64)
    queued = np.zeros(m, np.bool_)
    journal = np.zeros((64, 5), np.int64)
    jlen = np.array([0], np.int64)
    _kopt_cycle.apply_kopt(t, pos, hop, hlen, T, 2 * k, journal, jlen, queue, 0, queued)
    assert sorted((t >> 1).tolist()) == list(range(m))
    assert (pos[t >> 1] == np.arange(m)).all()
    assert set(hops(t)) == (old - cut) | {tuple(sorted(e)) for e in added}
    assert jlen[0] <= 2 * (k - 1)
    assert (hop == partners(t)).all()


@settings(max_examples=25, deadline=None)
@given(st.integers(12, 60), st.integers(0, 2**32 - 1), st.sampled_from([0.5, 5.0, 60.0]))
def test_chained_kopt_gains_what_it_says_or_leaves_cycle_and_queue_as_they_were(n, seed, longest):
    # _kopt (interpreted) chained up to 30 steps, from every hop of a cycle already at a
    # local optimum of the unchained search: each call either shortens the cycle by exactly
    # the gain it reports or, having undone its chain, leaves the cycle and the queue as
    # they were (chains that end no shorter must not queue anything)

    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, longest, True)
    hop, hlen = hop_arrays(t)
    m = n + 1
    free = 2 * m - 1
    journal = np.zeros((4096, 5), np.int64)
    flips = np.zeros(4096, np.bool_)
    buf = np.empty(4, np.int64)
    mv = np.array([0, 5, 5, 3, 2, 1, 1, 0, 0], np.int64)
    jlen = np.array([-1], np.int64)
    kw = _kopt.kopt_work(m, 30, X, Y, nb, free)
    in_move = kw[-3]
    full_search(
        _cycle_search.local_search,
        t,
        pos,
        hop,
        hlen,
        X,
        Y,
        nb,
        True,
        mv,
        kw,
        journal,
        jlen,
        flips,
        buf,
    )
    chained = np.array([5, 8, 6, 5, 4, 3, 30], np.int64)  # _kopt's breadth: mv[1:]
    queue = np.zeros(m, np.int64)
    queued = np.zeros(m, np.bool_)
    for i in range(m):
        before, start = cycle_length(t, X, Y), hops(t)
        jlen = np.array([0], np.int64)
        gain, qlen, _ = _kopt.kopt_move(
            t, pos, hop, hlen, X, Y, nb, free, i, 5, chained, 0, journal, jlen, queue, 0, queued, kw
        )
        assert not in_move.any()  # the scratch is left clean (hop and hlen: below)
        assert sorted((t >> 1).tolist()) == list(range(m))
        assert (pos[t >> 1] == np.arange(m)).all()
        assert_hops_kept(t, hop, hlen, X, Y)
        if gain > 0:
            assert cycle_length(t, X, Y) == pytest.approx(before - gain, abs=1e-6)
            assert qlen > 0
            _cycle_search.undo(
                t, pos, hop, hlen, journal, jlen[0], buf, flips
            )  # the journal holds the chain
            assert hops(t) == start  # undone: go on from the same cycle
            assert_hops_kept(t, hop, hlen, X, Y)
        else:
            assert hops(t) == start and qlen == 0 and not queued.any()
        queued[:] = False


@settings(max_examples=40, deadline=None)
@given(st.integers(5, 60), st.integers(0, 2**32 - 1), st.sampled_from([0.5, 5.0, 60.0]))
def test_bridge_gains_what_it_says_or_leaves_cycle_and_queue_as_they_were(n, seed, longest):
    # _bridge.bridge_move (interpreted) from every hop of a random cycle (random cycles have many
    # splits worth bridging): either the cycle shortens by exactly the reported gain, the
    # four hops' items are queued and the journal undoes it, or nothing changed at all

    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, longest, True)
    hop, hlen = hop_arrays(t)
    m = n + 1
    journal, flips, buf, queue, queued = move_scratch(m)
    for i in range(m):
        before, start = cycle_length(t, X, Y), hops(t)
        jlen = np.array([0], np.int64)
        gain, qlen, evals = _bridge.bridge_move(
            t, pos, hop, hlen, X, Y, nb, 2 * m - 1, i, 10**6, 0, journal, jlen, queue, 0, queued
        )
        assert sorted((t >> 1).tolist()) == list(range(m))
        assert (pos[t >> 1] == np.arange(m)).all()
        if gain > 0:
            assert cycle_length(t, X, Y) == pytest.approx(before - gain, abs=1e-6)
            assert 0 < qlen <= 8 and evals > 0
            assert 2 <= jlen[0] <= 4  # a double bridge, or two 2-opt moves
            assert_hops_kept(t, hop, hlen, X, Y)
            _cycle_search.undo(t, pos, hop, hlen, journal, jlen[0], buf, flips)
            assert hops(t) == start
            assert_hops_kept(t, hop, hlen, X, Y)
        else:
            assert hops(t) == start and qlen == 0
        queued[:] = False


@settings(max_examples=40, deadline=None)
@given(st.integers(9, 60), st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_walk_kick_changes_the_length_by_its_delta_and_undoes(n, seed, steps):
    # _kicks.walk_kick (interpreted): a double bridge of four different hops, anywhere along
    # the cycle; the length changes by the delta it reports and the journal undoes it. On a
    # cycle of ten items the walks meet (nothing moves) in about 60 % of the tries, so it gets
    # up to 60 tries to make 10 kicks (10 tries failed all in 0.6 % of the cases)

    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, 5.0, True)
    hop, hlen = hop_arrays(t)
    m = n + 1
    journal, flips, buf, queue, queued = move_scratch(m)
    rng = np.array([seed | 1], np.uint64)
    made = 0
    for _ in range(60):
        if made == 10:
            break
        before, start = cycle_length(t, X, Y), hops(t)
        jlen = np.array([0], np.int64)
        ws = (queue, queued, buf, journal, flips, jlen, np.empty(1, np.int64), np.zeros(m, bool))
        delta, qlen, cost = _kicks.walk_kick(
            t, pos, hop, hlen, X, Y, nb, 2 * m - 1, rng, 3, steps, 0, ws
        )
        assert sorted((t >> 1).tolist()) == list(range(m))
        if cost == 0:  # the walks met: nothing moved
            assert hops(t) == start and qlen == 0
            continue
        made += 1
        now = hops(t)
        assert len(set(now) - set(start)) == 4  # four hops replaced
        assert cycle_length(t, X, Y) == pytest.approx(before + delta, abs=1e-6)
        assert_hops_kept(t, hop, hlen, X, Y)
        _cycle_search.undo(t, pos, hop, hlen, journal, jlen[0], buf, flips)
        assert hops(t) == start
        assert_hops_kept(t, hop, hlen, X, Y)
        queued[:] = False
    assert made > 0


@settings(max_examples=40, deadline=None)
@given(st.integers(9, 60), st.integers(0, 2**32 - 1), st.integers(1, 40), st.sampled_from([3, 10]))
def test_ruin_kick_changes_the_length_by_its_delta_and_undoes(n, seed, size, width):
    # _kicks.ruin_kick (interpreted): up to `size` items taken out and put back; every item
    # stays once, the length changes by the delta it reports, the moved items are queued,
    # its scratch marks are left clear, and the journal undoes it

    a, b, origin, (t, pos, X, Y, nb) = random_cycle(n, seed, 5.0, True)
    hop, hlen = hop_arrays(t)
    nb = np.ascontiguousarray(nb[:, :width])
    m = n + 1
    journal, flips, buf, queue, queued = move_scratch(m, rows=4 * size)
    rng = np.array([seed | 1], np.uint64)
    ruin, mark = np.empty(size, np.int64), np.zeros(m, np.bool_)
    changed = 0
    for _ in range(5):
        before, start = cycle_length(t, X, Y), hops(t)
        jlen = np.array([0], np.int64)
        ws = (queue, queued, buf, journal, flips, jlen, ruin, mark)  # as _cycle_search.workspace's
        delta, qlen, cost = _kicks.ruin_kick(
            t, pos, hop, hlen, X, Y, nb, 2 * m - 1, rng, 3, size, 0, ws
        )
        assert sorted((t >> 1).tolist()) == list(range(m))
        assert (pos[t >> 1] == np.arange(m)).all()
        assert not mark.any() and cost > 0
        assert cycle_length(t, X, Y) == pytest.approx(before + delta, abs=1e-6)
        if hops(t) != start:
            changed += 1
            assert qlen > 0 and jlen[0] > 0
        assert_hops_kept(t, hop, hlen, X, Y)
        _cycle_search.undo(t, pos, hop, hlen, journal, jlen[0], buf, flips)
        assert hops(t) == start
        assert_hops_kept(t, hop, hlen, X, Y)
        queued[:] = False
    assert size < 3 or changed > 0


def test_ruin_kicks_end_shorter_than_double_bridges_on_small_plans():
    # Compiled, through order_paths: three sets of 600 random short lines, planned with the
    # ruin-and-recreate kicks (the default up to RUIN_MAX_PATHS paths) and with random-walk
    # double bridges instead; the ruin kicks must end shorter in total

    def total(ruin_max):
        saved = search.RUIN_MAX_PATHS
        search.RUIN_MAX_PATHS = ruin_max
        try:
            out = 0.0
            for seed in range(3):
                rng = np.random.default_rng(seed)
                a = rng.uniform([0, 0], [300, 200], (600, 2))
                ang = rng.uniform(0, 2 * np.pi, 600)
                b = (
                    a
                    + np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(1, 10, 600)[:, None]
                )
                out += search.order_paths(a, b, origin=a[0]).travel
            return out
        finally:
            search.RUIN_MAX_PATHS = saved

    assert 600 <= search.RUIN_MAX_PATHS
    assert total(search.RUIN_MAX_PATHS) < total(0)


def test_bridges_shorten_cycles_no_sequential_move_improves():
    # Compiled, five sets of 400 random lines: the search with 3-opt and chained 5-opt run to
    # its end, then the same search with non-sequential moves as well must find more (and
    # gain exactly what it reports)

    ns = _cycle_search.compiled_namespace()
    search, kw_of = ns["local_search"], ns["kopt_work"]
    total = 0.0
    for seed in range(5):
        a, b, origin, (t, pos, X, Y, nb) = random_cycle(400, seed, 5.0, True)
        hop, hlen = hop_arrays(t)
        m = len(t)
        kw = kw_of(m, 30, X, Y, nb, 2 * m - 1)
        journal, flips = np.zeros((16, 5), np.int64), np.zeros(16, np.bool_)
        jlen, buf = np.array([-1], np.int64), np.empty(4, np.int64)
        for scan in (0, 1000):
            mv = np.array([8, 5, 8, 6, 5, 4, 3, 30, scan], np.int64)
            before = cycle_length(t, X, Y)
            gain, _, _ = full_search(
                search, t, pos, hop, hlen, X, Y, nb, True, mv, kw, journal, jlen, flips, buf
            )
            assert cycle_length(t, X, Y) == pytest.approx(before - gain, abs=1e-6)
            assert_hops_kept(t, hop, hlen, X, Y)
        total += gain
        assert sorted((t >> 1).tolist()) == list(range(m))
    assert total > 0.0


def test_chained_kopt_descends_below_the_unchained_one_on_random_lines():
    # The first descent alone (no kicks, compiled) from the same starting orders, over five
    # sets of 400 random lines: chaining the k-opt (LK style) must end shorter in total

    ns = _cycle_search.compiled_namespace()
    search, kw_of = ns["local_search"], ns["kopt_work"]

    def descent(seed, chain):
        a, b, origin, (t, pos, X, Y, nb) = random_cycle(400, seed, 5.0, True)
        hop, hlen = hop_arrays(t)
        m = len(t)
        mv = np.array([8, 5, 8, 6, 5, 4, 3, chain, 0], np.int64)
        kw = kw_of(m, chain, X, Y, nb, 2 * m - 1)
        journal, flips = np.zeros((16, 5), np.int64), np.zeros(16, np.bool_)
        jlen, buf = np.array([-1], np.int64), np.empty(4, np.int64)
        full_search(search, t, pos, hop, hlen, X, Y, nb, True, mv, kw, journal, jlen, flips, buf)
        return cycle_length(t, X, Y)

    plain = sum(descent(s, 0) for s in range(5))
    chained = sum(descent(s, 30) for s in range(5))
    assert chained < 0.99 * plain
