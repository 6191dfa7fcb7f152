"""The stand-in stroke lists and the drawing comparison of tests/devices_support.py."""

from __future__ import annotations

import numpy as np

from tests.devices_support import compare_drawing, painted_strokes, standin_strokes


def test_standin_is_a_valid_stroke_list_starting_at_the_widest_end():
    sl = standin_strokes("coins")
    assert len(sl.strokes) > 20
    for s in sl.strokes:
        assert s.widths[0] >= s.widths[-1]
        assert (s.points[:, 0] >= 0).all() and (s.points[:, 0] <= sl.width).all()
        assert (s.points[:, 1] >= 0).all() and (s.points[:, 1] <= sl.height).all()


def test_painted_strokes_parse():
    sl = painted_strokes("chelsea")
    assert len(sl.strokes) > 50
    assert all(0 <= c <= 255 for s in sl.strokes for c in s.colour)


def test_compare_drawing_sees_strays_gaps_and_repeats():
    from bench.bench_devices import cosimulate
    from brushgraph.commands.plot_simulate import simulator_for
    from devices.gcode import to_gcode
    from devices.plan import build_plan
    from devices.profiles import load_profile
    from devices.run import PlotRun
    from simulators.toolpath import Segment

    prof = load_profile("pen-z")
    plan = build_plan(painted_strokes("chelsea"), prof)
    sim = simulator_for(prof)
    cosimulate(PlotRun(plan, to_gcode(plan)), sim)
    good = compare_drawing(plan, sim)
    assert good["stray"] <= 0.1 and good["missing"] <= 0.1 and np.allclose(good["ratios"], 1)
    # drop the first drawn XY segment: something planned is now missing
    k = next(i for i, s in enumerate(sim.segments) if s.touch and s.start[:2] != s.end[:2])
    seg = sim.segments.pop(k)
    assert compare_drawing(plan, sim)["missing"] > 0.1
    sim.segments.insert(k, seg)
    # draw a stray line and repeat a stroke
    sim.segments.append(Segment((1.0, 1.0, 0.0), (5.0, 1.0, 0.0), 0, 0, True, 0))
    run = [s for s in sim.segments if s.line in (seg.line - 1, seg.line, seg.line + 1)]
    sim.segments += run
    bad = compare_drawing(plan, sim)
    assert bad["stray"] > 0.1 and (bad["ratios"] > 1.5).any()
