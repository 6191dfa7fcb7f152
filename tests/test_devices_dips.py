"""A brush's dips (devices.dips, devices.plan): each colour is painted in runs of one dip each,
as few dips as the paint allows, each run ending where the trip back to the well is short; the
paint on the brush never runs out within a run, in the plan and in the as-plotted preview."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skimage import data

import devices.dips as dips_module
import devices.plan as plan_module
from devices.dips import dip_runs, move_seconds
from devices.gcode import to_gcode
from devices.hardcopy import tool_drawing
from devices.medium import program_marks
from devices.plan import build_plan
from devices.profiles import load_profile
from devices.strokes import Stroke, StrokeList

RED = (200, 40, 40)  # brush-z's red well
RATE, ACC = 5000.0 / 60.0, 300.0  # brush-z's travel: mm/s, mm/s²


def _rows(rows, width=2.0) -> StrokeList:
    """One red stroke per ((x0, y0), (x1, y1)) px, drawn at 1 px = 1 mm (``scale=1.0``)."""
    strokes = tuple(Stroke.make(np.array(r, float), np.full(2, width), RED) for r in rows)
    return StrokeList(340, 280, (255, 255, 255), strokes)


def _runs(plan) -> list[list]:
    """The paths painted after each dip, in order."""
    runs = []
    for s in plan.steps:
        if s.kind == "reload":
            runs.append([])
        elif s.kind == "draw":
            runs[-1].append(plan.paths[s.index])
    return runs


def test_a_row_out_and_the_row_back_share_a_dip_so_each_run_ends_by_the_well():
    # four pairs of 120 mm rows: one painted away from the wells (left to right), the one 4 mm
    # below it back towards them. 960 mm of paint is four dips at least; the four that end by
    # the well pair each row with its way back.
    rows = []
    for y in (40.0, 90.0, 140.0, 190.0):
        rows.append(((20.0, y), (140.0, y)))
        rows.append(((140.0, y + 4.0), (20.0, y + 4.0)))
    plan = build_plan(_rows(rows[::2] + rows[1::2]), load_profile("brush-z"), scale=1.0)
    runs = _runs(plan)
    assert len(runs) == plan.stats["reloads"] == 4
    for run in runs:
        assert len(run) == 2
        first, last = run
        assert first.xy[-1, 0] > first.xy[0, 0]  # out, away from the wells
        assert abs(last.xy[-1, 0] - first.xy[0, 0]) < 1e-6  # and back to where it started
        assert abs(last.xy[0, 1] - first.xy[0, 1]) == pytest.approx(4.0)


def test_strokes_are_packed_into_the_fewest_dips_the_paint_allows():
    # 130, 130, 120 and 120 mm: two dips (130 + 120 each), where painting them nearest first
    # (the 130s side by side, then the 120s) would need three
    rows = [((20.0, 40.0), (150.0, 40.0)), ((20.0, 44.0), (150.0, 44.0))]
    rows += [((20.0, 200.0), (140.0, 200.0)), ((20.0, 204.0), (140.0, 204.0))]
    prof = load_profile("brush-z")
    plan = build_plan(_rows(rows), prof, scale=1.0)
    runs = _runs(plan)
    assert plan.stats["reloads"] == 2
    assert sorted(round(sum(p.length for p in run)) for run in runs) == [250, 250]
    drawn = sorted(p.strokes[0] for run in runs for p in run)
    assert drawn == [0, 1, 2, 3]


def test_travel_time_is_that_of_the_longer_axis():
    # each axis has its own rate and acceleration: a diagonal takes as long as its longer side
    a = np.zeros(2)
    assert move_seconds(a, [200.0, 150.0], RATE, ACC) == move_seconds(a, [200.0, 0.0], RATE, ACC)
    assert move_seconds(a, [200.0, 0.0], RATE, ACC) == pytest.approx(200 / RATE + RATE / ACC)
    # a short move never reaches the rate: its time is continuous where it just does
    ramp = RATE * RATE / ACC
    assert move_seconds(a, [ramp * (1 - 1e-9), 0], RATE, ACC) == pytest.approx(
        move_seconds(a, [ramp, 0], RATE, ACC)
    )


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(70, 400),
            st.floats(40, 260),
            st.floats(-1, 1),
            st.floats(-1, 1),
            st.floats(1, 250),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_runs_hold_every_stroke_once_within_a_dip_and_beat_a_dip_each(spec):
    starts = np.array([(x, y) for x, y, *_ in spec])
    direction = np.array([(dx, dy) for _, _, dx, dy, _ in spec]) + [[1e-3, 0.0]]
    lengths = np.array([n for *_, n in spec])
    ends = starts + direction / np.hypot(*direction.T)[:, None] * lengths[:, None]
    well = np.array([30.0, 140.0])
    runs = dip_runs(starts, ends, lengths, well, 250.0, RATE, ACC, 2.5)
    assert sorted(k for r in runs for k in r) == list(range(len(spec)))
    assert all(lengths[r].sum() <= 250.0 + 1e-9 for r in runs)

    def seconds(run):
        hops = [
            move_seconds(ends[a], starts[b], RATE, ACC)
            for a, b in zip(run[:-1], run[1:], strict=True)
        ]
        out = move_seconds(well, starts[run[0]], RATE, ACC)
        return 2.5 + out + sum(hops) + move_seconds(ends[run[-1]], well, RATE, ACC)

    assert sum(seconds(r) for r in runs) <= sum(seconds([k]) for k in range(len(spec))) + 1e-6
    assert runs == dip_runs(starts, ends, lengths, well, 250.0, RATE, ACC, 2.5)


@pytest.fixture(scope="module")
def painted():
    """A palette painting of skimage coffee for brush-z, and that profile with paint that
    fades to a tenth over its reload length."""
    prof = dataclasses.replace(load_profile("brush-z"), fade=0.9)
    image = cv2.resize(data.coffee(), (150, 100), interpolation=cv2.INTER_AREA)
    return tool_drawing(image, prof), prof


def test_the_paint_never_runs_out_within_a_run_in_the_plan_or_the_preview(painted):
    strokes, prof = painted
    plan = build_plan(strokes, prof)
    runs = _runs(plan)
    assert len(runs) > 1
    assert all(sum(p.length for p in run) <= prof.reload_length + 1e-6 for run in runs)
    # the preview reads the G-code: a mark made more than reload_length after its dip would be
    # fainter than a tenth of the paint's opacity (or gone)
    marks = program_marks(to_gcode(plan), prof)
    assert len(marks) and marks.alpha.min() >= prof.opacity * (1 - prof.fade) - 1e-9
    assert marks.alpha.max() == pytest.approx(prof.opacity)


def test_a_brush_keeps_the_width_its_stroke_asks_for(monkeypatch):
    # a 3 mm row whose width steps 0.04 mm up and down every 2 mm: the tone of a row is its
    # width, so the plan keeps the steps (depth within DEPTH_TOLERANCE, not the 0.1 mm
    # tolerance of x and y, which would paint a flat 3 mm)
    x = np.arange(20.0, 121.0)
    widths = 3.0 + 0.04 * ((x // 2) % 2)
    prof = load_profile("brush-z")
    sl = StrokeList(
        340, 280, (255, 255, 255), (Stroke.make(np.column_stack([x, x * 0 + 50]), widths, RED),)
    )

    def worst_width_error() -> float:
        path = build_plan(sl, prof, scale=1.0).paths[0]
        z = np.interp(x, path.xy[:, 0] - path.xy[0, 0] + x[0], path.z)
        return float(np.abs(prof.width_for_depth(z) - widths).max())

    assert worst_width_error() <= 0.021
    monkeypatch.setattr(plan_module, "DEPTH_TOLERANCE", prof.tolerance)
    assert worst_width_error() >= 0.035


def test_runs_stay_whole_and_within_a_dip_when_only_near_neighbours_are_tried(monkeypatch):
    # a painting's thousands of short strokes: joins and moves between near neighbours only
    monkeypatch.setattr(dips_module, "NEIGHBOURS", 8)
    rng = np.random.default_rng(7)
    starts = rng.uniform([70, 40], [400, 260], (300, 2))
    ends = starts + rng.uniform(-20, 20, (300, 2))
    lengths = np.hypot(*(ends - starts).T)
    well = np.array([30.0, 140.0])
    runs = dip_runs(starts, ends, lengths, well, 250.0, RATE, ACC, 2.5)
    assert sorted(k for r in runs for k in r) == list(range(300))
    assert all(lengths[r].sum() <= 250.0 + 1e-9 for r in runs)
    assert len(runs) <= int(np.ceil(lengths.sum() / 250.0)) + 3  # near the least the paint needs
