"""Ridge sets and thinning (thesis chapter 5) on random blobs and shapes with known axes."""

from __future__ import annotations

import numpy as np
import skimage.draw
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi

from engine.painting import segmentation, thinning
from engine.painting.thinning import DEGREE, REMOVABLE, neighbourhood_codes

EIGHT = np.ones((3, 3), bool)


@st.composite
def blobs(draw) -> np.ndarray:
    """A union of a few random ellipses and rectangles on a small canvas."""
    h = draw(st.integers(12, 48))
    w = draw(st.integers(12, 48))
    m = np.zeros((h, w), bool)
    for _ in range(draw(st.integers(1, 5))):
        r, c = draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))
        if draw(st.booleans()):
            rr, cc = skimage.draw.ellipse(
                r, c, draw(st.integers(1, 12)), draw(st.integers(1, 12)), shape=m.shape,
                rotation=draw(st.floats(0, np.pi)),
            )  # fmt: skip
        else:
            rr, cc = skimage.draw.rectangle(
                (r, c), extent=(draw(st.integers(1, 20)), draw(st.integers(1, 20))), shape=m.shape
            )
        m[rr, cc] = True
    return m


def check_skeleton(before: np.ndarray, after: np.ndarray, cuts: int) -> None:
    assert not (after & ~before).any(), "thinning only removes points"
    n_before = ndi.label(before, EIGHT)[1]
    lab_after, n_after = ndi.label(after, EIGHT)
    # No component disappears, and without crossing cuts none splits (connectivity kept).
    lab_before = ndi.label(before, EIGHT)[0]
    assert set(np.unique(lab_before[after])) == set(range(1, n_before + 1))
    assert n_after <= n_before + cuts
    if cuts == 0:
        assert n_after == n_before
    # At most 3 neighbours per point (the thesis's guarantee) ...
    deg = DEGREE[neighbourhood_codes(after)][after]
    assert deg.size == 0 or deg.max() <= 3
    # ... and one pixel wide: no 2x2 block, no point that could still go without disconnecting.
    blocks = after[:-1, :-1] & after[1:, :-1] & after[:-1, 1:] & after[1:, 1:]
    assert not blocks.any()
    assert not REMOVABLE[neighbourhood_codes(after)][after].any()


@settings(max_examples=80, deadline=None)
@given(blobs())
def test_thinning_blobs_gives_one_pixel_wide_connected_axes(m):
    out, cuts = thinning.rosenfeld_thin(m)
    check_skeleton(m, out, cuts)


@settings(max_examples=60, deadline=None)
@given(blobs())
def test_thinning_the_ridge_set_of_smoothed_blobs(m):
    mask = segmentation.expand_shrink(segmentation.fill_holes(np.pad(m, 3)), 2)
    ridge = thinning.ridge_set(thinning.distance_transform(mask))
    out, cuts = thinning.rosenfeld_thin(ridge)
    check_skeleton(ridge, out, cuts)
    assert not (out & ~mask).any()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.booleans(), min_size=10, max_size=10), min_size=10, max_size=10))
def test_thinning_arbitrary_pixel_sets(rows):
    m = np.array(rows, bool)
    out, cuts = thinning.rosenfeld_thin(m)
    check_skeleton(m, out, cuts)


def test_crossing_is_cut_to_three_neighbours():
    m = np.zeros((15, 15), bool)
    for i in range(15):
        m[i, i] = m[i, 14 - i] = True  # an X: the centre has 4 diagonal neighbours
    out, cuts = thinning.rosenfeld_thin(m)
    assert cuts >= 1
    check_skeleton(m, out, cuts)


def test_crossing_cut_does_not_split_a_junction():
    # A mask hypothesis found: the crowded point's neighbour with the fewest neighbours was a
    # junction of three branches, and cutting it split one component into three.
    rows = [
        [0, 0, 0, 0, 1, 0, 0, 0, 0, 0],
        [0, 0, 1, 0, 1, 0, 0, 0, 0, 0],
        [1, 0, 1, 0, 0, 1, 1, 1, 0, 0],
        [1, 1, 0, 1, 1, 0, 0, 1, 0, 0],
        [0, 0, 0, 1, 1, 0, 1, 0, 0, 1],
        [0, 1, 1, 0, 1, 1, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 1, 0, 0, 0, 0],
        [1, 0, 0, 1, 0, 1, 1, 1, 0, 1],
        [1, 1, 1, 1, 0, 1, 0, 1, 0, 0],
    ]
    m = np.array(rows, bool)
    out, cuts = thinning.rosenfeld_thin(m)
    assert cuts >= 1
    check_skeleton(m, out, cuts)


def test_thick_line_thins_to_its_centre_row():
    m = np.zeros((9, 30), bool)
    m[3:6, 2:28] = True
    out, cuts = thinning.rosenfeld_thin(m)
    assert cuts == 0
    rows = np.flatnonzero(out.any(1))
    assert list(rows) == [4] or set(rows) <= {3, 4, 5}
    assert out[4, 5:25].all()


def test_distance_transform_counts_the_pixel_itself():
    m = np.zeros((11, 11), bool)
    m[2:9, 2:9] = True  # 7x7 square
    d = thinning.distance_transform(m)
    assert d[2, 5] == 1.0 and d[5, 5] == 4.0
    ridge = thinning.ridge_set(d)
    assert ridge[5, 5] and ridge.sum() == 1


def test_ridge_of_a_bar_is_its_axis():
    m = np.zeros((20, 50), bool)
    m[5:14, 3:47] = True  # 9 rows: axis on row 9
    ridge = thinning.ridge_set(thinning.distance_transform(m))
    assert set(np.flatnonzero(ridge.any(1))) == {9}
    cols = np.flatnonzero(ridge[9])
    assert cols.min() <= 3 + 5 and cols.max() >= 46 - 5


def test_hole_filling_rules():
    m = np.zeros((12, 12), bool)
    m[2:10, 2:10] = True
    m[5, 5] = False  # a pin hole: 8 true neighbours > 5
    m[3:5, 7:9] = False  # a 2x2 hole: enclosed in row and column
    out = segmentation.fill_holes(m)
    assert out[5, 5] and out[3:5, 7:9].all()
    notch = m.copy()
    notch[2:5, 5] = False  # a notch open to the outside stays open at its mouth
    assert not segmentation.fill_holes(notch)[2, 5]
