"""The web editor's Detail slider: equal steps of it change the drawing by similar factors
(events/live/detail.py), where equal steps of λ itself do not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.core import apply_event, initial_state, prepare, state_faces
from events.live.detail import cut_regions, detail_scale
from tests.conftest import small

STEPS = 10  # equal slider steps measured: positions 0, 0.1, ..., 1


def _regions(base, lam: float) -> int:
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    return state_faces(base, state).n_regions


def _spread(regions: list[int]) -> float:
    """Largest over smallest per-step region factor (natural log); inf if a step changes
    nothing."""
    steps = np.abs(np.diff(np.log(regions)))
    return float("inf") if steps.min() == 0 else float(steps.max() / steps.min())


@pytest.fixture(scope="module", params=["coffee", "chelsea", "astronaut", "rocket"])
def base(request):
    return prepare(small(request.param, 256))


@pytest.fixture(scope="module")
def table(base):
    return detail_scale(base)


def test_the_table_runs_from_one_region_to_every_leaf(base, table):
    lam, regions = np.array(table["lambda"]), np.array(table["regions"])
    assert table["steps"] == 200 and lam.shape == regions.shape == (201,)
    assert table["n_leaves"] == base.n_leaves
    assert lam[-1] == 0.0 and regions[-1] == base.n_leaves and regions[0] == 1
    assert np.all(np.diff(lam) <= 0) and np.all(np.diff(regions) >= 0)
    # each position's cut has about n_leaves ** position regions
    target = base.n_leaves ** (np.arange(201) / 200)
    assert np.all(np.abs(regions - np.round(target)) <= np.maximum(1, 0.05 * target))


def test_equal_slider_steps_multiply_the_drawn_regions_by_similar_factors(base, table):
    stride = table["steps"] // STEPS
    even = [_regions(base, table["lambda"][i * stride]) for i in range(STEPS + 1)]
    raw = [_regions(base, 1.0 - i / STEPS) for i in range(STEPS + 1)]
    assert even == sorted(even) and raw == sorted(raw)
    # the table's region counts are the drawing's: the State at a position's λ has them
    assert even == [table["regions"][i * stride] for i in range(STEPS + 1)]
    # the slider's steps: the largest at most 2.5 times the smallest (in log factor), no step
    # more than 3x the regions; λ's own steps are at least 8 times as uneven, one step of
    # them at least 5x the regions (at the fine end most leaves part below λ 0.1)
    assert _spread(even) <= 2.5, even
    assert max(b / a for a, b in zip(even, even[1:], strict=False)) <= 3.0, even
    assert _spread(raw) >= 8.0, raw
    assert max(b / a for a, b in zip(raw, raw[1:], strict=False)) >= 5.0, raw


@settings(max_examples=60, deadline=None)
@given(lam=st.floats(0.0, 1.0))
def test_cut_regions_counts_the_merges_above_lambda(base, lam):
    h = base.hierarchy
    merges = h.altitudes[h.n_leaves :]
    n = int(cut_regions(h.n_leaves, merges, lam))
    assert n == h.n_leaves - int(np.sum(merges[np.isfinite(merges)] <= lam))
    assert 1 <= n <= h.n_leaves
