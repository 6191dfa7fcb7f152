"""G-code for each kind of machine, run on the simulated board in simulated time."""

from __future__ import annotations

import numpy as np
import pytest

from bench.bench_devices import cosimulate
from brushgraph.commands.plot_simulate import simulator_for
from devices.adapter import adapter_for
from devices.estimate import estimate_seconds
from devices.gcode import resume_program, to_gcode
from devices.plan import build_plan
from devices.profiles import load_profile
from devices.run import PlotRun
from tests.devices_support import compare_drawing, painted_strokes, standin_strokes


@pytest.mark.parametrize("name", ["pen-z", "pen-servo", "brush-z"])
def test_each_profile_plots_its_plan_on_the_simulator(name):
    prof = load_profile(name)
    plan = build_plan(standin_strokes("coins"), prof)
    prog = adapter_for(prof).emit(plan)
    assert all(len(line) < 80 for line in prog.lines)
    sim = simulator_for(prof)
    run = PlotRun(plan, prog)
    t = cosimulate(run, sim)
    assert run.result.status == "finished", run.result
    assert sim.errors == [] and sim.dropped_bytes == 0
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1
    # the estimate stays close to the simulated time (the benchmark measures it exactly)
    assert estimate_seconds(prog, prof) == pytest.approx(t, rel=0.10)


def test_servo_pen_lifts_with_m3_and_dwells():
    prof = load_profile("pen-servo")
    prog = to_gcode(build_plan(painted_strokes("chelsea"), prof))
    downs = [i for i, line in enumerate(prog.lines) if line == f"M3S{prof.servo_down}"]
    assert downs and all(prog.lines[i + 1] == "G4P0.15" for i in downs)
    assert not any(line.startswith("G0Z") or "Z" in line for line in prog.lines)


def test_brush_depth_follows_stroke_width_and_wells_are_visited():
    prof = load_profile("brush-z")
    sl = standin_strokes("coins")
    plan = build_plan(sl, prof)
    # a wider stroke point is painted deeper
    for p in plan.paths:
        src = sl.strokes[p.strokes[0]]
        w0 = src.widths[0] * plan.placement.scale
        assert p.z[0] == pytest.approx(prof.depth_for_width(w0))
    prog = to_gcode(plan)
    assert prog.lines[0] == "$H"  # the profile homes
    well = prof.wells[plan.steps[0].index]
    assert any(line == f"G0X{well.x:g}Y{well.y:g}" for line in prog.lines)
    assert sum(1 for s in plan.steps if s.kind == "rinse") >= 1


def test_resume_restores_modal_state_and_travels_pen_up():
    prof = load_profile("pen-z")
    plan = build_plan(painted_strokes("chelsea"), prof)
    prog = to_gcode(plan)
    step = len(plan.steps) // 2
    lines = resume_program(plan, prog, step)
    assert lines[0] == "G21G90G94G17" and lines[1] == "G0Z3"
    first = prog.step_lines[step][0]
    assert lines[2] == prog.lines[first] and lines[2].startswith("G0X")  # travel, pen up
    # the first feed move names its feed again (GRBL forgot it when it reset)
    g1 = next(line for line in lines if line.startswith("G1"))
    assert "F" in g1
    assert len(lines) == 2 + len(prog.lines) - first


def test_dry_run_prints_the_plan(tmp_path):
    import json
    import subprocess
    import sys

    from devices.strokes import strokes_to_json

    f = tmp_path / "s.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    out = tmp_path / "p.gcode"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "brushgraph",
            "plot",
            str(f),
            "--profile",
            "pen-z",
            "--dry-run",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    text = proc.stdout
    assert "paths" in text and "segments" in text and "pen-up" in text and "estimated" in text
    lines = out.read_text().splitlines()
    assert lines[0] == "G21G90G94G17" and len(lines) > 100
    n_paths = int(text.split(" -> ")[1].split(" paths")[0])
    assert n_paths == len(build_plan(painted_strokes("chelsea"), load_profile("pen-z")).paths)
    assert np.isfinite(float(text.split("estimated ")[1].split(" min")[0]))


def test_move_seconds_add_up_to_the_estimate_and_time_each_move():
    from devices.estimate import move_seconds

    prof = load_profile("brush-z")
    plan = build_plan(standin_strokes("coins"), prof)
    prog = to_gcode(plan)
    start, per_move = move_seconds(prog, prof)
    assert per_move.shape == (len(prog.moves),) and np.all(per_move >= 0)
    assert start + per_move.sum() == pytest.approx(estimate_seconds(prog, prof), rel=1e-12)
    # a dip's rest in the paint takes its dwell and its line's few ms; homing takes its
    # cycle, the longest move
    dwells = [k for k, m in enumerate(prog.moves) if m.kind == "dwell" and m.seconds > 0]
    assert dwells
    for k in dwells:
        assert prog.moves[k].seconds < per_move[k] < prog.moves[k].seconds + 0.05
    assert int(np.argmax(per_move)) == prog.lines.index("$H")
