"""The painting's compiled loops, through the functions that call them, against plain
references built from scipy / numpy: the nearest-region fill of the segmentation, hole filling
inside boxes, and chain tracing."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from engine.painting import segmentation, thinning, tokens


def _masks(draw, lo=1, hi=28) -> np.ndarray:
    h, w = draw(st.integers(lo, hi)), draw(st.integers(lo, hi))
    seed = draw(st.integers(0, 2**31 - 1))
    density = draw(st.floats(0.02, 0.98))
    return np.random.default_rng(seed).random((h, w)) < density


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_filling_from_the_nearest_label_matches_the_euclidean_feature_transform(data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31 - 1)))
    h, w = data.draw(st.integers(2, 40)), data.draw(st.integers(2, 40))
    labels = rng.integers(1, 6, (h, w)).astype(np.int32)
    labels[rng.random((h, w)) < data.draw(st.floats(0.05, 0.95))] = 0
    if not (labels > 0).any():
        labels[0, 0] = 3
    _, (ii, jj) = ndi.distance_transform_edt(labels == 0, return_indices=True)
    got = segmentation.fill_from_nearest(labels, labels == 0)
    # Same labels, ties included (the feature transform's choice among equally near pixels);
    # the labelled pixels keep theirs.
    assert np.array_equal(got, labels[ii, jj])


def _enclosed_reference(m: np.ndarray) -> np.ndarray:
    """Step 2 of the thesis's hole filling, pixel by pixel, on one box."""
    h, w = m.shape
    out = m.copy()

    def lr(i, j):
        return not m[i, j] and m[i, :j].any() and m[i, j + 1 :].any()

    def ud(i, j):
        return not m[i, j] and m[:i, j].any() and m[i + 1 :, j].any()

    def run(i, j, axis):
        cells = []
        a, b = (i, j)
        while 0 <= a < h and 0 <= b < w and not m[a, b]:
            cells.append((a, b))
            a, b = (a - 1, b) if axis == 0 else (a, b - 1)
        a, b = (i + 1, j) if axis == 0 else (i, j + 1)
        while 0 <= a < h and 0 <= b < w and not m[a, b]:
            cells.append((a, b))
            a, b = (a + 1, b) if axis == 0 else (a, b + 1)
        return cells

    for i in range(h):
        for j in range(w):
            if lr(i, j) and ud(i, j):
                if all(lr(a, b) for a, b in run(i, j, 0)) and all(
                    ud(a, b) for a, b in run(i, j, 1)
                ):
                    out[i, j] = True
    return out


def _crowded_reference(m: np.ndarray) -> np.ndarray:
    """Step 1 of the thesis's hole filling: a false pixel with more than five true 8-neighbours
    (outside the array: false) becomes true."""
    ring = np.ones((3, 3), int)
    ring[1, 1] = 0
    return m | (ndi.convolve(m.astype(int), ring, mode="constant") > 5)


@settings(max_examples=120, deadline=None)
@given(st.data())
def test_fill_holes_follows_the_rule_inside_each_box(data):
    m = _masks(data.draw, 1, 22)
    h, w = m.shape
    cuts = sorted(data.draw(st.sets(st.integers(1, max(w - 1, 1)), max_size=3))) if w > 1 else []
    xs = [0, *[c for c in cuts if 0 < c < w], w]
    boxes = np.array([[0, h, xs[k], xs[k + 1]] for k in range(len(xs) - 1)], np.int64)
    got = segmentation.fill_holes(m, boxes)
    crowded = _crowded_reference(m)  # over the whole array, as the boxes' neighbours count
    want = np.concatenate([_enclosed_reference(crowded[:, a:b]) for _, _, a, b in boxes], 1)
    assert np.array_equal(got, want)


def _trace_reference(ridge: np.ndarray) -> list[list[tuple[int, int]]]:
    """Chains by the documented rule with scipy's graph tools: 5x5-window links, branch points
    (>= 3 points on the window's outer ring) only to touching branch points; each chain from
    its point with fewest links (then raster order) by path length, closed loops by angle."""
    pts = np.argwhere(ridge)
    n = len(pts)
    index = {tuple(p): k for k, p in enumerate(pts)}
    branch = tokens.classify(ridge)[pts[:, 0], pts[:, 1]] >= tokens.BRANCH
    rows, cols, wts = [], [], []
    for p, (y, x) in enumerate(pts):
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                q = index.get((y + dy, x + dx))
                if q is None or q == p or branch[p] != branch[q]:
                    continue
                if branch[p] and max(abs(dy), abs(dx)) != 1:
                    continue
                rows.append(p)
                cols.append(q)
                wts.append(np.hypot(dy, dx))
    graph = coo_matrix((wts, (rows, cols)), shape=(n, n)).tocsr()
    degree = np.bincount(rows, minlength=n)
    _, comp = connected_components(graph, directed=False)
    chains = []
    for c in np.unique(comp):
        members = np.flatnonzero(comp == c)
        start = members[np.lexsort((members, degree[members]))[0]]
        key = dijkstra(graph, indices=start)[members] if len(members) > 1 else np.zeros(1)
        loop = degree[members].min() >= 4 and not branch[members].any() and len(members) >= 8
        if loop:
            cy, cx = pts[members, 0].mean(), pts[members, 1].mean()
            key = np.arctan2(pts[members, 0] - cy, pts[members, 1] - cx)
        order = members[np.lexsort((members, key))]
        chains.append([tuple(pts[k]) for k in order])
    return sorted(chains, key=lambda ch: ch[0])


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_trace_chains_matches_a_graph_library_reference(data):
    m = _masks(data.draw, 4, 30)
    ridge, _ = thinning.rosenfeld_thin(m)
    pts, chain = tokens.trace_chains(ridge)
    got = [[tuple(p) for p in pts[chain == c]] for c in np.unique(chain)]
    assert got == _trace_reference(ridge)
    # Chains are numbered by their first point in raster order.
    firsts = [ch[0] for ch in got]
    assert firsts == sorted(firsts)


def test_segment_luminance_fills_small_pockets_from_the_nearest_region():
    # Two flat halves and a speckle of lone pixels too small to be regions of their own.
    img = np.zeros((40, 40, 3), np.uint8)
    img[:, 20:] = 200
    img[::7, ::7] = 100
    labels = segmentation.segment_luminance(img, 6, min_region=25)
    assert labels.min() > 0
    assert len(np.unique(labels)) == 2
    assert (labels[:, :19] == labels[0, 0]).all() and (labels[:, 21:] == labels[0, 39]).all()
