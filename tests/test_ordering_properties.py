"""Pen-up ordering: invariants (hypothesis) and known answers for the starting orders, the
local search and the direction programme of :mod:`devices.ordering`."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from devices._construct import best_directions, greedy_matching
from devices.ordering import _neighbours, order_paths, travel_length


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
    pts, _, nb = _neighbours(a, b, 10)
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
    pts, _, nb = _neighbours(a[perm], b[perm], 10)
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
    pts, _, nb = _neighbours(a, b, 10)
    order, reverse = greedy_matching(pts, nb, True, np.zeros(2))
    assert o.travel < 0.85 * o.greedy_travel
    assert o.travel < 0.9 * travel_length(a, b, order, reverse, (0, 0))
