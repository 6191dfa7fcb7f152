"""Bounded brush work (issue 23, item 2): strokes capped in length and points, a deadline that
only refuses, and version-8 Bases that keep their unbounded rules."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.brushes import bounds
from engine.brushes.brush_stroke import BrushStroke
from engine.core import apply_event, initial_state, state_hash
from engine.deadline import DeadlineExceeded, deadline
from engine.errors import InputError
from events.live.messages import error_for
from tests.brushes_support import bear_on_snow


@pytest.fixture(scope="module")
def scene():
    base, _ = bear_on_snow()
    return base, initial_state(base, 0.5)


def zigzag(n: int, amp: float) -> list[list[float]]:
    return [[10 + 140 * i / (n - 1), 50 + amp * (i % 2)] for i in range(n)]


@pytest.mark.parametrize("kind", ["split.stroke", "merge.stroke", "smooth.stroke"])
def test_a_stroke_longer_than_the_cap_is_refused_naming_its_length(scene, kind):
    base, st = scene
    cap = bounds.max_stroke_length(base.shape)
    pts = zigzag(200, 60.0)  # 200 × 60 px ≫ 4 × (120 + 160)
    with pytest.raises(InputError, match=rf"trace \d+ px; a stroke may be at most {cap:.0f} px"):
        apply_event(base, st, kind, {"points": pts, "radius": 4})


def test_version_8_bases_keep_taking_long_strokes(scene):
    base, st = scene
    old = replace(base, engine_version="8")
    st8 = replace(st, base_id=old.base_id)
    new, _, rep = apply_event(old, st8, "merge.stroke", {"points": zigzag(200, 60.0), "radius": 4})
    assert rep["action"] == "merge"


@pytest.mark.parametrize("radius", [0.5, 6.0, 512.0])
@pytest.mark.parametrize("kind", sorted(bounds.MAX_POINTS))
def test_bounded_strokes_keep_their_ends_and_respect_the_point_cap(kind, radius):
    rng = np.random.default_rng(7)
    pts = np.cumsum(rng.normal(0, 0.4, (4096, 2)), axis=0) + 60
    s = bounds.bounded_stroke(BrushStroke(points=pts, radius=radius), (1024, 1024), kind)
    assert s.points.shape[0] <= bounds.MAX_POINTS[kind]
    assert np.array_equal(s.points[0], pts[0]) and np.allclose(s.points[-1], pts[-1])
    # every kept point lies on the drawn polyline's path (resampling, not smoothing)
    step = np.linalg.norm(np.diff(s.points, axis=0), axis=1)
    assert step.max() <= max(bounds.spacing_for(radius), 2.0) * 1.0001 + bounds.arc_length(pts) / (
        bounds.MAX_POINTS[kind] - 1
    )


def test_a_deadline_only_refuses_and_leaves_the_state_as_it_was(scene):
    base, st = scene
    payload = {"points": [[60, 41], [60, 80], [60, 120]], "radius": 6, "mode": "snap"}
    before = state_hash(st)
    with pytest.raises(DeadlineExceeded, match="nothing changed"):
        with deadline(1e-9):
            apply_event(base, st, "freehand.stroke", payload)
    assert state_hash(st) == before
    free, _, rep = apply_event(base, st, "freehand.stroke", payload)
    with deadline(60.0):
        timed, _, rep2 = apply_event(base, st, "freehand.stroke", payload)
    assert rep["applied"] and rep2 == rep
    assert state_hash(timed) == state_hash(free) != before


def test_the_hub_answers_a_deadline_with_a_typed_error():
    err = error_for(DeadlineExceeded(2.0, "freehand live wire"), "r1")
    assert err["code"] == "too_costly" and err["ref"] == "r1"
    assert "2000 ms" in err["message"]


def test_a_stroke_too_long_to_snap_is_used_as_drawn_and_says_so(scene, monkeypatch):
    base, st = scene
    payload = {"points": [[30, 41], [32, 80], [30, 120]], "radius": 16, "mode": "snap"}
    _, _, snapped = apply_event(base, st, "freehand.stroke", payload)
    assert snapped["mode"] == "snap" and "note" not in snapped
    # the crops of this stroke (about 50 x 110 px) exceed a bound of 2,000 px
    monkeypatch.setattr(bounds, "LIVE_WIRE_PIXELS", 2000)
    _, _, rep = apply_event(base, st, "freehand.stroke", payload)
    assert rep["applied"] and rep["mode"] == "manual", rep
    assert "too long to snap" in rep["note"]
