"""The Z clearance height (``[tool] z_travel``): pen-up moves between strokes on the paper lift
only that far; trips to the wells, pen changes, homing and the end keep the full ``z_up``."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from bench.bench_devices import cosimulate
from brushgraph.commands.plot_simulate import simulator_for
from devices.estimate import estimate_seconds
from devices.gcode import fmt, to_gcode
from devices.plan import build_plan
from devices.preview import as_plotted
from devices.profiles import PROFILE_DIR, ProfileError, load_profile, parse_profile
from devices.run import PlotRun
from tests.devices_support import compare_drawing, standin_strokes


def _brush(z_travel):
    return dataclasses.replace(load_profile("brush-z"), z_travel=z_travel)


def _lift_heights(plan, prog):
    """For each pen-up after a draw step: (the next step's kind or "end", the Z lifted to)."""
    out = []
    for k, (first, last) in enumerate(prog.step_lines):
        if plan.steps[k].kind != "draw":
            continue
        lifts = [m for m in prog.moves[first : last + 1] if m.kind == "rapid" and m.target[2] > 0]
        nxt = plan.steps[k + 1].kind if k + 1 < len(plan.steps) else "end"
        out.append((nxt, lifts[-1].target[2]))
    return out


def _on_canvas(prof, xy) -> np.ndarray:
    cx, cy, cw, ch = prof.canvas
    x, y = np.asarray(xy, float).T
    return (x >= cx - 1e-6) & (x <= cx + cw + 1e-6) & (y >= cy - 1e-6) & (y <= cy + ch + 1e-6)


def test_strokes_to_strokes_lift_to_z_travel_and_well_trips_to_z_up():
    prof = _brush(2.5)
    plan = build_plan(standin_strokes("coins"), prof)
    prog = to_gcode(plan)
    lifts = _lift_heights(plan, prog)
    kinds = {nxt for nxt, _ in lifts}
    assert "draw" in kinds and kinds & {"reload", "rinse"} and "end" in kinds
    # off the paper only the end lifts in place to z_up; a trip to a well or the rinse (all
    # off the canvas) lifts to z_travel and climbs on its way
    for nxt, z in lifts:
        assert z == (prof.z_up if nxt == "end" else 2.5), nxt
    for k, step in enumerate(plan.steps):
        if step.kind in ("reload", "rinse"):
            first, _ = prog.step_lines[k]
            xy = [m for m in prog.moves[first:] if m.kind == "rapid" and "X" in prog.lines[m.line]]
            assert xy[0].target[2] == prof.z_up  # at the full lift where it leaves the canvas
    assert prog.lines[-2] == "G0X0Y0" and prog.moves[-2].target[2] == prof.z_up
    # every travel, sampled along its way: at z_up wherever it is off the canvas, never below
    # the clearance height over it
    pos = np.array([0.0, 0.0, prof.z_up])
    climbs = 0
    for m in prog.moves:
        if m.kind not in ("rapid", "feed"):
            continue
        b = np.asarray(m.target, float)
        if m.kind == "rapid" and np.hypot(*(b[:2] - pos[:2])) > 1e-9:
            way = pos + np.linspace(0.0, 1.0, 201)[:, None] * (b - pos)
            off = ~_on_canvas(prof, way[:, :2])
            assert np.all(way[off, 2] >= prof.z_up - 1e-9), prog.lines[m.line]
            assert np.all(way[:, 2] >= 2.5 - 1e-9), prog.lines[m.line]
            climbs += abs(b[2] - pos[2]) > 1e-9
        pos = b
    assert climbs > 0  # the Z moves with the travel somewhere


def test_z_travel_saves_time_and_the_simulator_draws_the_same_picture():
    strokes = standin_strokes("coins")
    full = _brush(None)
    low = _brush(2.0)
    plan_full, plan_low = build_plan(strokes, full), build_plan(strokes, low)
    prog_full, prog_low = to_gcode(plan_full), to_gcode(plan_low)
    assert f"G0Z{fmt(2.0)}" in prog_low.lines and f"G0Z{fmt(2.0)}" not in prog_full.lines
    t_full, t_low = estimate_seconds(prog_full, full), estimate_seconds(prog_low, low)
    assert t_low < t_full
    # the as-plotted preview marks only below the paper: the same plan lifted either way paints
    # the same picture (the plans themselves may differ: a dip's time depends on the lift)
    same_full = dataclasses.replace(plan_low, profile=full)
    assert np.array_equal(
        as_plotted(same_full, to_gcode(same_full)), as_plotted(plan_low, prog_low)
    )
    sim = simulator_for(low)
    run = PlotRun(plan_low, prog_low)
    t = cosimulate(run, sim)
    assert run.result.status == "finished" and sim.errors == []
    cmp = compare_drawing(plan_low, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1
    assert t_low == pytest.approx(t, rel=0.10)


def test_without_z_travel_every_lift_is_z_up():
    prof = _brush(None)
    plan = build_plan(standin_strokes("coins"), prof)
    prog = to_gcode(plan)
    assert {z for _, z in _lift_heights(plan, prog)} == {prof.z_up}


@pytest.mark.parametrize("value", [8.0, 9.0, 0.0, -1.0, "2"])
def test_a_bad_z_travel_is_refused_naming_file_and_field(value):
    d = tomllib.loads((PROFILE_DIR / "brush-z.toml").read_text())
    d["tool"]["z_travel"] = value
    with pytest.raises(ProfileError, match=r"^brush-z\.toml: \[tool\] z_travel"):
        parse_profile(d, "brush-z.toml")


def test_z_travel_must_clear_a_pen_above_z_down_and_needs_a_z_lift():
    d = tomllib.loads((PROFILE_DIR / "pen-z.toml").read_text())
    z_down = d["tool"].get("z_down", 0.0)
    d["tool"]["z_travel"] = max(z_down, 0.0)
    with pytest.raises(ProfileError, match=r"z_travel"):
        parse_profile(d, "pen-z.toml")
    s = tomllib.loads((PROFILE_DIR / "pen-servo.toml").read_text())
    s["tool"]["z_travel"] = 1.0
    with pytest.raises(ProfileError, match=r'z_travel needs lift = "z"'):
        parse_profile(s, "pen-servo.toml")
