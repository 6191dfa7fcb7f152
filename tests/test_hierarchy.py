"""The hierarchy of an edge map: its fields, its ultrametric, and the shapes it recovers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.ndimage as ndi
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.sparse.csgraph import connected_components

from engine import edges
from engine.errors import InputError
from engine.hierarchy import build_hierarchy, calibrate
from tests.test_edges import boundary_mask, shapes_image, small_astronaut


def regions_at(h, lam: float) -> tuple[int, np.ndarray]:
    """Regions of the cut at λ: leaf regions joined across every boundary with strength ≤ λ."""
    keep = h.pair_strength <= lam
    adj = sp.coo_matrix(
        (np.ones(int(keep.sum())), (h.pair_a[keep], h.pair_b[keep])), shape=(h.n_leaves,) * 2
    )
    n, leaf_region = connected_components(adj, directed=False)
    return n, leaf_region[h.labels]


def cut_with(h, n_regions: int) -> np.ndarray | None:
    """The region image of the hierarchy's level with exactly ``n_regions`` regions, if any."""
    for lam in np.unique(h.pair_strength)[::-1]:
        n, regions = regions_at(h, float(lam) - 1e-7)
        if n == n_regions:
            return regions
        if n > n_regions:
            return None
    return None


def adjacent_pairs(labels: np.ndarray) -> set[tuple[int, int]]:
    pairs = set()
    for a, b in ((labels[:-1], labels[1:]), (labels[:, :-1], labels[:, 1:])):
        diff = a != b
        lo = np.minimum(a[diff], b[diff])
        hi = np.maximum(a[diff], b[diff])
        pairs |= set(zip(lo.tolist(), hi.tolist(), strict=True))
    return pairs


def check_fields(h, shape) -> None:
    assert h.labels.shape == shape and h.labels.dtype == np.int32
    assert h.labels.min() == 0 and h.labels.max() == h.n_leaves - 1
    assert len(np.unique(h.labels)) == h.n_leaves
    assert h.pair_a.dtype == np.int32 and h.pair_b.dtype == np.int32
    assert h.pair_strength.dtype == np.float32
    assert np.all(h.pair_a < h.pair_b)
    keys = h.pair_a.astype(np.int64) * h.n_leaves + h.pair_b
    assert np.all(np.diff(keys) > 0)  # sorted lexicographically, no duplicates
    assert set(zip(h.pair_a.tolist(), h.pair_b.tolist(), strict=True)) == adjacent_pairs(h.labels)
    if len(h.pair_strength):
        assert h.pair_strength.min() > 0 and h.pair_strength.max() <= 1.0
    # a binary tree over the leaves whose altitudes never decrease towards the root
    assert len(h.parents) == 2 * h.n_leaves - 1
    inner = np.arange(len(h.parents) - 1)
    assert np.all(h.altitudes[h.parents[inner]] >= h.altitudes[inner] - 1e-12)


def test_fields_on_a_photo():
    img = small_astronaut(96)
    h = build_hierarchy(edges.edge_strength(img))
    check_fields(h, img.shape[:2])
    assert h.n_leaves > 20


def assert_shapes_recovered(h, truth: np.ndarray) -> None:
    """A level of ``h`` has exactly the five regions of :func:`shapes_image`'s truth, each
    overlapping its true region by > 98 %, every boundary pixel within 1.5 px of a true one."""
    dist_to_true = ndi.distance_transform_edt(~boundary_mask(truth))
    found = cut_with(h, 5)
    assert found is not None, "no level of the hierarchy has exactly five regions"
    for k in range(5):
        t = truth == k
        r = found == np.bincount(found[t]).argmax()
        assert (t & r).sum() / (t | r).sum() > 0.98, k
    assert dist_to_true[boundary_mask(found)].max() <= 1.5


def test_known_shapes_are_recovered_at_a_level():
    img, truth = shapes_image()
    assert_shapes_recovered(build_hierarchy(edges.edge_strength(img)), truth)


def test_cuts_are_nested():
    img = small_astronaut(64)
    h = build_hierarchy(edges.edge_strength(img))
    levels = np.quantile(h.pair_strength, [0.2, 0.5, 0.8, 0.95])
    previous = None
    for lam in levels:
        n, regions = regions_at(h, float(lam))
        if previous is not None:
            # each finer region lies inside one coarser region
            pairs = np.unique(np.stack([previous.ravel(), regions.ravel()], axis=1), axis=0)
            assert len(np.unique(pairs[:, 0])) == len(pairs)
        previous = regions
    assert regions_at(h, 1.0)[0] == 1


def test_deterministic():
    img = small_astronaut(64)
    s = edges.edge_strength(img)
    a, b = build_hierarchy(s), build_hierarchy(s.copy())
    for field in ("labels", "pair_a", "pair_b", "pair_strength", "parents", "altitudes"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_orientation_is_accepted_and_keeps_the_leaves():
    img, _ = shapes_image(64)
    s = edges.edge_strength(img)
    plain = build_hierarchy(s)
    oriented = build_hierarchy(s, orientation=edges.orientation(s))
    check_fields(oriented, s.shape)
    assert np.array_equal(plain.labels, oriented.labels)


def test_flat_map_is_one_region():
    h = build_hierarchy(np.zeros((16, 16), np.float32))
    check_fields(h, (16, 16))
    assert h.n_leaves == 1 and len(h.pair_a) == 0


@settings(max_examples=20, deadline=None)
@given(st.integers(4, 40), st.integers(4, 40), st.integers(0, 2**32 - 1))
def test_random_smooth_maps_give_valid_hierarchies(h_, w_, seed):
    rng = np.random.default_rng(seed)
    s = ndi.gaussian_filter(rng.random((h_, w_)), 1.0).astype(np.float32)
    check_fields(build_hierarchy(s), (h_, w_))


@pytest.mark.parametrize(
    "bad, orientation",
    [
        (np.zeros((8,), np.float32), None),
        (np.zeros((8, 8, 3), np.float32), None),
        (np.zeros((1, 8), np.float32), None),
        (np.zeros((8, 8), np.uint8), None),
        (np.full((8, 8), np.nan, np.float32), None),
        (np.zeros((8, 8), np.float32), np.zeros((8, 9), np.float32)),
    ],
)
def test_bad_input_is_refused(bad, orientation):
    with pytest.raises(InputError):
        build_hierarchy(bad, orientation=orientation)


@pytest.mark.parametrize("min_area", [12, 40])
def test_min_area_removes_small_regions_and_keeps_the_shapes(min_area):
    img, truth = shapes_image(seed=1)
    s = edges.edge_strength(img)
    plain = build_hierarchy(s, min_area=0)
    h = build_hierarchy(s, min_area=min_area)
    check_fields(h, s.shape)
    assert np.bincount(plain.labels.ravel()).min() < min_area  # there was something to remove
    assert np.bincount(h.labels.ravel()).min() >= min_area
    assert h.n_leaves < plain.n_leaves
    # each new leaf is a union of old leaves
    pairs = np.unique(np.stack([plain.labels.ravel(), h.labels.ravel()], axis=1), axis=0)
    assert len(pairs) == plain.n_leaves
    regions = cut_with(h, 5)
    assert regions is not None
    for k in range(5):
        t = truth == k
        r = regions == np.bincount(regions[t]).argmax()
        assert (t & r).sum() / (t | r).sum() > 0.98, k


def test_multiscale_mode_keeps_the_invariants_and_the_shapes():
    img, truth = shapes_image(seed=2)
    s = edges.edge_strength(img)
    coarser = edges.coarser_strengths(img, (0.7,))
    assert coarser[0].shape == s.shape and coarser[0].dtype == np.float32
    h = build_hierarchy(s, coarser=coarser)
    check_fields(h, s.shape)
    assert_recovers_shapes(h, truth)
    with pytest.raises(InputError):
        build_hierarchy(s, coarser=[s[:-1]])
    with pytest.raises(InputError):
        edges.coarser_strengths(img, (1.5,))


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.integers(2, 50), elements=st.floats(0.0, 5.0)))
def test_calibration_is_strictly_increasing_into_the_unit_interval(x):
    y = calibrate(x)
    assert np.all((y >= 0) & (y < 1))
    order = np.argsort(x, kind="stable")
    xs, ys = x[order], y[order]
    assert np.all(np.diff(ys)[np.diff(xs) > 1e-9] > 0)


def test_strengths_are_absolute_not_stretched_per_image():
    # the same shapes at a third of the contrast: the same cuts exist, at lower strengths
    img, _ = shapes_image(seed=4)
    faint = np.rint(128 + (img.astype(np.float64) - 128) / 3).astype(np.uint8)
    h, f = build_hierarchy(edges.edge_strength(img)), build_hierarchy(edges.edge_strength(faint))
    assert f.pair_strength.max() < 0.9 * h.pair_strength.max()


def assert_recovers_shapes(h, truth: np.ndarray, n: int = 5) -> None:
    """The cut into ``n`` regions matches the ``n`` shapes of ``truth`` (IoU > 0.97 each)."""
    regions = cut_with(h, n)
    assert regions is not None
    for k in range(n):
        t = truth == k
        r = regions == np.bincount(regions[t]).argmax()
        assert (t & r).sum() / (t | r).sum() > 0.97, k
