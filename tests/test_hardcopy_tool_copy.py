"""devices.hardcopy.tool_copy: a brush copy over its plot time is painted again with fewer,
longer strokes before its rows are widened, one just over it a pitch step wider first; one with
time to spare is painted in finer rows within its time; a pen copy's outlines take their time
out of the hatching's."""

from __future__ import annotations

import numpy as np
import skimage.data

from devices.hardcopy import (
    PAINTING_SHARE,
    REDRAW_VERTICAL,
    STEP_OVERSHOOT,
    finer_pitches,
    hard_copy,
    tool_copy,
    tool_drawing,
)
from devices.profiles import load_profile
from engine.hardcopy import drawn_length_mm
from engine.hardcopy.palette import VERTICAL_COST, top_pitch_mm
from engine.image import resize_to_max_side
from engine.painting.strokes import stroke_list_hash


def test_a_brush_copy_over_its_time_first_paints_fewer_strokes_at_the_same_rows():
    prof = load_profile("brush-z")
    img = resize_to_max_side(skimage.data.coffee(), 120)
    free = 1000.0  # minutes: a painted-length budget that binds nothing
    raised = REDRAW_VERTICAL[0] * VERTICAL_COST
    default = hard_copy(tool_drawing(img, prof, plot_minutes=free), prof)
    cheaper = hard_copy(tool_drawing(img, prof, plot_minutes=free, vertical_cost=raised), prof)
    assert len(cheaper.strokes.strokes) < len(default.strokes.strokes)
    assert cheaper.plan.stats["reloads"] <= default.plan.stats["reloads"]
    assert cheaper.seconds < default.seconds  # fewer lifts and dips

    # a plot time the default painting is over and the raised vertical cost's is within
    minutes = (cheaper.seconds + default.seconds) / 2 / 60
    assert cheaper.plan.stats["drawn_mm"] < PAINTING_SHARE * minutes * prof.feed_draw
    said = []
    copy = tool_copy(img, prof, plot_minutes=minutes, notice=said.append)
    assert any("drawing again" in s for s in said)
    assert copy.seconds <= minutes * 60
    # the raised vertical cost's painting whole: no budget cut widened its rows
    assert stroke_list_hash(copy.strokes) == stroke_list_hash(cheaper.strokes)


def test_a_brush_copy_just_over_its_time_is_painted_a_pitch_step_wider_at_the_same_cost():
    prof = load_profile("brush-z")
    img = resize_to_max_side(skimage.data.coffee(), 120)
    default = hard_copy(tool_drawing(img, prof, plot_minutes=1000.0), prof)
    # a plot time the default painting is over by half of STEP_OVERSHOOT
    minutes = default.seconds / 60 / (1 + STEP_OVERSHOOT / 2)
    full = PAINTING_SHARE * minutes * prof.feed_draw
    painted = drawn_length_mm(default.strokes, default.plan.placement.scale)
    assert painted < full  # the time's budget binds nothing: the first painting is the default
    copy = tool_copy(img, prof, plot_minutes=minutes)
    assert copy.seconds <= minutes * 60
    wider = tool_drawing(img, prof, plot_minutes=minutes, budget=painted * (1 - 1e-6) / full)
    assert stroke_list_hash(copy.strokes) == stroke_list_hash(wider)
    # the same vertical cost, rows a step apart wider: fewer painted mm, not fewer strokes
    assert drawn_length_mm(copy.strokes, copy.plan.placement.scale) < painted


def test_a_pen_copy_with_outlines_keeps_the_outlines_time_out_of_the_hatching():
    from devices.hardcopy import document_outlines, mm_per_px
    from engine.core import PrepareParams, apply_event, initial_state, prepare

    prof = load_profile("pen-z")
    img = resize_to_max_side(skimage.data.chelsea(), 160)
    base = prepare(img, PrepareParams(max_side=160))
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.3})
    outlines = document_outlines(base, state, prof)
    assert outlines is not None and outlines.strokes
    alone = hard_copy(tool_drawing(img, prof, plot_minutes=1000.0), prof)
    # a plot time the full-tone hatching alone would fill, so the outlines must come out of it
    minutes = alone.seconds / 60
    with_outlines = tool_drawing(img, prof, outlines, plot_minutes=minutes)
    hatch_only = tool_drawing(img, prof, plot_minutes=minutes)
    mm = mm_per_px(img.shape[1], img.shape[0], prof)
    hatched_with = drawn_length_mm(with_outlines, mm) - drawn_length_mm(outlines, mm)
    assert hatched_with < 0.99 * drawn_length_mm(hatch_only, mm)
    said = []
    copy = tool_copy(img, prof, outlines, plot_minutes=minutes, notice=said.append)
    assert copy.seconds <= minutes * 60, said


def _row_pitch_mm(copy) -> float:
    """The top layer's row pitch of a palette copy, mm: the least gap between the rows its
    strokes start on (each starts at a row's centre)."""
    starts = sorted({round(float(s.points[0, 1]), 3) for s in copy.strokes.strokes if s.layer})
    return float(np.diff(starts).min()) * copy.plan.placement.scale


def test_a_brush_copy_with_time_to_spare_paints_finer_rows_and_stays_within_its_time():
    prof = load_profile("brush-z")
    img = resize_to_max_side(skimage.data.coffee(), 120)
    scale = 1.0  # mm per px: a 120 x 80 mm copy
    own = top_pitch_mm(prof.brush_range)
    ladder = finer_pitches(prof)
    assert ladder == sorted(ladder, reverse=True) and own > ladder[0] >= ladder[-1]
    assert ladder[-1] >= 2 * prof.brush_range[0]
    painting = tool_drawing(img, prof, plot_minutes=1000.0, scale=scale)
    default = hard_copy(painting, prof, scale=scale)
    assert abs(_row_pitch_mm(default) - own) < 0.05

    # no time for a row more: the painter's own rows, the same plan as before
    tight = default.seconds / 60 * 1.02
    copy = tool_copy(img, prof, plot_minutes=tight, scale=scale)
    assert stroke_list_hash(copy.strokes) == stroke_list_hash(default.strokes)

    pitches = []
    for spare in (1.25, 20.0):  # a quarter more time, then plenty
        minutes = default.seconds / 60 * spare
        copy = tool_copy(img, prof, plot_minutes=minutes, scale=scale)
        assert copy.seconds <= minutes * 60
        pitch = min(ladder, key=lambda p: abs(p - _row_pitch_mm(copy)))
        asked = tool_drawing(img, prof, plot_minutes=minutes, scale=scale, pitch_mm=pitch)
        assert stroke_list_hash(copy.strokes) == stroke_list_hash(asked)
        assert copy.plan.stats["drawn_mm"] > default.plan.stats["drawn_mm"]
        pitches.append(pitch)
    assert own > pitches[0] > pitches[1] == ladder[-1]  # finer rows as the time allows
