"""A brush plan uses up the paint on the brush before it dips again: a short stroke later in
the order that the paint left can do goes first, so no dip is wasted."""

from __future__ import annotations

import numpy as np

from devices.plan import build_plan
from devices.profiles import load_profile
from devices.strokes import Stroke, StrokeList

RED = (200, 40, 40)  # brush-z's red well


def _strokes() -> StrokeList:
    # four 200 mm rows near the red well, four 40 mm ones beyond them by the long rows' ends
    # (1 px = 1 mm): the nearest-first order paints the long ones first; 250 mm of paint does
    # one long and one short row per dip
    rows = [((20.0, y), (220.0, y)) for y in (100.0, 120.0, 140.0, 160.0)]
    rows += [((180.0, y), (220.0, y)) for y in (20.0, 40.0, 60.0, 80.0)]
    strokes = tuple(Stroke.make(np.array(r), np.full(2, 2.0), RED) for r in rows)
    return StrokeList(300, 200, (255, 255, 255), strokes)


def _painted_between_dips(plan) -> list[float]:
    out = []
    for s in plan.steps:
        if s.kind == "reload":
            out.append(0.0)
        elif s.kind == "draw":
            out[-1] += plan.paths[s.index].length
    return out


def test_short_strokes_use_up_the_paint_left_instead_of_a_dip_of_their_own():
    prof = load_profile("brush-z")
    assert prof.reload_length == 250.0
    plan = build_plan(_strokes(), prof, scale=1.0)
    assert plan.stats["reloads"] == 4  # 8 strokes, 960 mm: four dips of 240 mm
    assert all(240.0 - 1e-6 <= p <= 250.0 for p in _painted_between_dips(plan))


def test_every_stroke_is_drawn_once_and_no_dip_is_overdrawn():
    prof = load_profile("brush-z")
    plan = build_plan(_strokes(), prof, scale=1.0)
    drawn = sorted(plan.paths[s.index].strokes[0] for s in plan.steps if s.kind == "draw")
    assert drawn == list(range(8))
    assert max(_painted_between_dips(plan)) <= prof.reload_length
