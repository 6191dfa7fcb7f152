"""Freehand: a stroke across a flat region splits it in two along the stroke; the planar map
stays consistent with its leaf labels; snapshots and undo restore exact hashes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from engine.brushes.brush_stroke import resample
from engine.contour_graph import OUTSIDE
from engine.core import (
    apply_event,
    initial_state,
    prepare,
    region_labels,
    render_svg,
    state_faces,
    state_from_bytes,
    state_hash,
    state_to_bytes,
    unpack_snapshot,
)
from tests.brushes_support import assert_map_consistent

STROKE = [[100.3, 0.0], [101.0, 80.0], [100.0, 160.0]]


@pytest.fixture(scope="module")
def shapes_base(shapes_image):
    """The shapes image prepared, and the lowest λ (on a 0.05 grid) at which its flat
    background is a single region (the edge map is tuned elsewhere; the tests need only that)."""
    img, truth = shapes_image
    base = prepare(img)
    for lam in np.arange(0.05, 1.0, 0.05):
        lab = region_labels(base, initial_state(base, float(lam)))
        if np.unique(lab[truth == 0]).size == 1:
            return base, truth, float(lam)
    raise AssertionError("the background of the shapes image never becomes one region")


def _stroke_distance(points: np.ndarray) -> np.ndarray:
    d, _ = cKDTree(resample(np.array(STROKE), 0.25)).query(points)
    return d


@pytest.mark.parametrize("mode, radius", [("manual", 5.0), ("snap", 1.0)])
def test_freehand_splits_a_flat_region_in_two_along_the_stroke(shapes_base, mode, radius):
    base, truth, lam = shapes_base
    st0 = initial_state(base, lam)
    payload = {"points": STROKE, "radius": radius, "mode": mode}
    st1, diff, rep = apply_event(base, st0, "freehand.stroke", payload)
    assert rep["applied"], rep
    assert rep["regions_after"] == rep["regions_before"] + 1
    lab = region_labels(base, st1)
    bg = np.unique(lab[truth == 0])
    assert bg.size == 2
    left, right = lab[80, 90], lab[80, 110]
    assert left != right and {left, right} == set(bg.tolist())
    # every visible edge between the two halves lies within 2 px of the stroke
    f = state_faces(base, st1)
    g = st1.content.topology.graph
    reg = np.where(g.edge_regions == OUTSIDE, -1, f.leaf_region[np.maximum(g.edge_regions, 0)])
    between = np.flatnonzero(f.visible & (np.sort(reg, axis=1) == np.sort([left, right])).all(1))
    assert between.size
    pts = np.concatenate([g.edge_points(k) for k in between])
    assert _stroke_distance(pts).max() <= 2.0
    assert pts[:, 1].min() == 0 and pts[:, 1].max() == 160  # frame to frame
    assert diff["regions_after"] == diff["regions_before"] + 1 and diff["topology_changed"]
    added = rep["edges_added"]
    assert added and added[0] == base.graph.n_edges
    assert np.array_equal(
        np.reshape(rep["edges_added_points"][str(added[-1])], (-1, 2)), g.edge_points(added[-1])
    )
    assert_map_consistent(st1.content)
    # undo restores the exact prior hash; redo the exact later one
    st2, _, _ = apply_event(base, st1, "undo", {})
    assert state_hash(st2) == state_hash(st0)
    st3, _, _ = apply_event(base, st2, "redo", {})
    assert state_hash(st3) == state_hash(st1)
    # a snapshot rebuilds the same map from its recipe
    back = state_from_bytes(base, state_to_bytes(st3))
    assert state_hash(back) == state_hash(st3)
    assert np.array_equal(back.content.topology.labels, st1.content.topology.labels)
    assert "<path" in render_svg(base, st1)


def test_freehand_then_brushes_keep_the_map_consistent(shapes_base):
    base, truth, lam = shapes_base
    st = initial_state(base, lam)
    st, _, rep = apply_event(
        base, st, "freehand.stroke", {"points": STROKE, "radius": 4, "mode": "manual"}
    )
    assert rep["applied"]
    # a second stroke crossing the first one: both halves are cut again
    across = [[0.0, 80.3], [60.0, 81.0], [199.0, 80.6]]
    st, _, rep = apply_event(
        base, st, "freehand.stroke", {"points": across, "radius": 4, "mode": "manual"}
    )
    assert rep["applied"], rep
    assert_map_consistent(st.content)
    before = state_faces(base, st).n_regions
    st, _, rep = apply_event(
        base, st, "merge.stroke", {"points": [[95, 80], [106, 80]], "radius": 3}
    )
    assert state_faces(base, st).n_regions < before
    st, _, _ = apply_event(base, st, "threshold.set", {"lambda": min(lam + 0.3, 1.0)})
    assert_map_consistent(st.content)


def test_freehand_refuses_with_a_reason(shapes_base):
    base, _, lam = shapes_base
    st0 = initial_state(base, lam)
    far = {"points": [[100, 70], [101, 90]], "radius": 3, "mode": "manual"}
    st1, _, rep = apply_event(base, st0, "freehand.stroke", far)
    assert not rep["applied"] and "farther than its brush radius" in rep["reason"]
    assert state_hash(st1) == state_hash(st0)
    along = {"points": [[20, 0], [60, 0]], "radius": 3, "mode": "manual"}
    _, _, rep = apply_event(base, st0, "freehand.stroke", along)
    assert not rep["applied"] and "already visible" in rep["reason"]


def test_shift_turns_a_split_into_freehand(shapes_base):
    base, _, lam = shapes_base
    st0 = initial_state(base, lam)
    st1, _, rep = apply_event(
        base, st0, "split.stroke", {"points": STROKE, "radius": 1.0, "shift": True}
    )
    assert rep["behaviour"] == "freehand" and rep["applied"]
    assert rep["because"] == "shift held"
    assert state_faces(base, st1).n_regions == state_faces(base, st0).n_regions + 1


def test_snap_follows_an_image_edge_the_map_does_not_have():
    from engine.brushes.synthetic import base_from_labels

    labels = np.zeros((96, 96), np.int32)
    labels[:, 64:] = 1  # the leaves know only the strong boundary at x = 64
    grey = np.full((96, 96), 100, np.uint8)
    grey[:, 40:64] = 130  # a faint image edge at x = 40 that no leaf boundary follows
    grey[:, 64:] = 220
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 2, (96, 96, 3)).round()
    img = np.clip(np.repeat(grey[:, :, None], 3, 2) + noise, 0, 255).astype(np.uint8)
    base = base_from_labels(img, labels, {(0, 1): 0.8})
    st0 = initial_state(base)
    stroke = {"points": [[44, 0], [45, 48], [44, 96]], "radius": 8, "mode": "snap"}
    st1, _, rep = apply_event(base, st0, "freehand.stroke", stroke)
    assert rep["applied"]
    p = np.array(rep["path"])
    middle = p[(p[:, 1] > 10) & (p[:, 1] < 86)]
    assert np.abs(middle[:, 0] - 40).max() <= 1  # on the image edge, not 4 px off on the stroke
    manual = dict(stroke, mode="manual")
    _, _, rep_m = apply_event(base, st0, "freehand.stroke", manual)
    pm = np.array(rep_m["path"])
    assert np.abs(pm[(pm[:, 1] > 10) & (pm[:, 1] < 86), 0] - 44.5).max() <= 1
    lab = region_labels(base, st1)
    assert lab[48, 30] != lab[48, 50] and lab[48, 50] != lab[48, 80]


def test_svg_after_freehand_renders_back_the_new_regions():
    from bench.svg_raster import psnr, rasterize
    from engine.regions import region_colours
    from tests.conftest import small

    base = prepare(small("coffee", 200))
    st = initial_state(base, 0.1)
    h, w = base.shape
    rng = np.random.default_rng(5)
    applied = 0
    # random lines: on this busy map many only run beside edges already there, cutting off
    # slivers, and are refused; draw until four have cut regions
    for i in range(32):
        if applied >= 4:
            break
        a, b = rng.uniform([0, 0], [w, h]), rng.uniform([0, 0], [w, h])
        payload = {
            "points": [a.tolist(), ((a + b) / 2).tolist(), b.tolist()],
            "radius": 15,
            "mode": ["snap", "manual"][i % 2],
        }
        st, _, rep = apply_event(base, st, "freehand.stroke", payload)
        applied += rep["applied"]
    assert applied >= 4
    t = st.content.topology
    f = state_faces(base, st)
    expected = region_colours(t.leaf_sum, t.leaf_count, f)[region_labels(base, st)]
    assert psnr(rasterize(render_svg(base, st), w, h), expected) >= 30.0


def test_snapshot_of_a_history_stores_and_rebuilds_shared_parts_once(shapes_base):
    """Three insertions and λ changes after them: the undo history's Contents share their
    Freehand paths, so the snapshot stores each path once, and decoding rebuilds each prefix of
    the recipe once (the Contents of the history share the rebuilt maps, as the live ones do)."""
    base, _, lam = shapes_base
    st = initial_state(base, lam)
    strokes = [STROKE, [[0.0, 80.3], [60.0, 81.0], [199.0, 80.6]], [[50.2, 0.0], [50.7, 160.0]]]
    for pts in strokes:
        st, _, rep = apply_event(
            base, st, "freehand.stroke", {"points": pts, "radius": 4, "mode": "manual"}
        )
        assert rep["applied"], rep
    for k in range(4):
        st, _, _ = apply_event(base, st, "threshold.set", {"lambda": lam + 0.01 * (k + 1)})
    data = state_to_bytes(st)
    _, arrays = unpack_snapshot(data)
    stored_paths = [n for n, a in arrays.items() if a.ndim == 2]
    assert len(stored_paths) == len(strokes)  # not one copy per Content of the history
    back = state_from_bytes(base, data)
    assert state_hash(back) == state_hash(st)
    contents = [back.content, *back.undo_stack]
    assert [len(c.topology.recipe) if c.topology else 0 for c in contents] == [
        len(c.topology.recipe) if c.topology else 0 for c in [st.content, *st.undo_stack]
    ]
    # the Contents around the λ changes kept the map: one rebuilt Topology, not equal copies
    full = [c for c in contents if c.topology is not None and len(c.topology.recipe) == 3]
    assert len(full) == 5 and all(c.topology is back.content.topology for c in full)
    for c0, c1 in zip(contents, [st.content, *st.undo_stack], strict=True):
        assert state_hash(replace(back, content=c0, undo_stack=(), redo_stack=())) == state_hash(
            replace(st, content=c1, undo_stack=(), redo_stack=())
        )
