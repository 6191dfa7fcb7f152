"""The medium model and the as-plotted preview: known programs leave the marks they should."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest
from scipy import ndimage

from devices.gcode import to_gcode
from devices.medium import program_marks
from devices.plan import Plan, PlanPath, Step, build_plan
from devices.preview import as_plotted, bed_preview
from devices.profiles import PROFILE_DIR, load_profile, parse_profile
from devices.strokes import Stroke, StrokeList

PPMM = 4.0


def _profile(name: str, edit=None):
    d = tomllib.loads((PROFILE_DIR / f"{name}.toml").read_text())
    if edit is not None:
        d = copy.deepcopy(d)
        edit(d)
    return parse_profile(d, f"{name}.toml")


def _plan(profile, paths, steps=None):
    steps = steps if steps is not None else [Step("draw", i) for i in range(len(paths))]
    return Plan(profile, paths, steps, placement=None)


def _pen_path(xy):
    return PlanPath(np.array(xy, float), None, (0, 0, 0), -1, (0,))


def _pixel(profile, x, y):
    """Row, column of machine point (x, y) mm in the bed preview."""
    cx, cy, cw, ch = profile.canvas
    return int((cy + ch - y) * PPMM), int((x - cx) * PPMM)


def _dark(img):
    return img.astype(int).sum(axis=2) < 3 * 128


@pytest.mark.parametrize("width", [0.5, 2.0])
def test_a_pen_line_has_the_pen_width_and_round_caps(width):
    prof = _profile("pen-z", lambda d: d["tool"].update(pen_width=width))
    img = bed_preview(to_gcode(_plan(prof, [_pen_path([[50, 100], [150, 100]])])), prof, PPMM)
    dark = _dark(img)
    r, c = _pixel(prof, 100, 100)
    across = dark[:, c]
    assert across.sum() == pytest.approx(width * PPMM, abs=1)  # the line's width in px
    assert np.flatnonzero(across).mean() == pytest.approx(r, abs=1)
    along = dark[r]
    length_px = along.sum()
    assert length_px == pytest.approx((100 + width) * PPMM, abs=2)  # two half-disc caps
    assert dark.sum() == pytest.approx((100 * width + np.pi * width**2 / 4) * PPMM**2, rel=0.1)


def test_pen_up_travel_leaves_nothing():
    prof = load_profile("pen-z")
    plan = _plan(prof, [_pen_path([[50, 50], [60, 50]]), _pen_path([[200, 150], [210, 150]])])
    img = bed_preview(to_gcode(plan), prof, PPMM)
    dark = _dark(img)
    assert dark.sum() == pytest.approx(2 * (10 * 0.5 + np.pi * 0.0625) * PPMM**2, rel=0.2)
    # the diagonal between the two lines stays paper
    for t in np.linspace(0.1, 0.9, 9):
        r, c = _pixel(prof, 60 + t * 140, 50 + t * 100)
        assert not dark[r - 2 : r + 3, c - 2 : c + 3].any()


def test_servo_pen_marks_only_between_its_down_and_up():
    prof = load_profile("pen-servo")
    plan = _plan(prof, [_pen_path([[50, 50], [100, 50]])])
    marks = program_marks(to_gcode(plan), prof)
    assert marks.length_mm() == pytest.approx(50.0)
    assert (marks.width == 0.5).all() and (marks.colour == 0).all()


def _brush_strokes(colours_widths, size=(100, 100)):
    strokes = [
        Stroke.make([[10, 20 + 30 * i], [90, 20 + 30 * i]], [w, w], c)
        for i, (c, w) in enumerate(colours_widths)
    ]
    return StrokeList(size[0], size[1], (255, 255, 255), tuple(strokes))


def test_a_dip_then_a_stroke_paints_the_wells_colour_at_the_depths_width():
    prof = load_profile("brush-z")
    red, blue = prof.wells[2].colour, prof.wells[4].colour
    # 1 mm per px: widths in px are widths in mm
    sl = _brush_strokes([(red, 5.0), (blue, 2.0)])
    plan = build_plan(sl, prof, scale=1.0, offset=(150.0, 100.0))
    img = as_plotted(plan, to_gcode(plan), PPMM)
    assert img.shape == (400, 400, 3)
    for (colour, width), y in zip([(red, 5.0), (blue, 2.0)], (20, 50), strict=True):
        col = img[:, int(50 * PPMM)]
        hit = (np.abs(col.astype(int) - colour).sum(axis=1) <= 6).nonzero()[0]
        assert len(hit) == pytest.approx(width * PPMM, abs=2)
        assert hit.mean() == pytest.approx(y * PPMM, abs=2)
    painted = np.abs(img.astype(int) - 255).sum(axis=2) > 6
    inner = ndimage.binary_erosion(painted, iterations=2)  # anti-aliased rims left out
    colours = {tuple(c) for c in img[inner].tolist()}
    assert colours <= {red, blue}


def test_a_rinsed_brush_leaves_nothing_and_a_new_dip_paints_again():
    prof = load_profile("brush-z")
    z = np.array([-2.5, -2.5])
    path = PlanPath(np.array([[150.0, 150.0], [250.0, 150.0]]), z, (0, 0, 0), 0, (0,))
    rinsed = _plan(prof, [path], [Step("reload", 0), Step("rinse", 0), Step("draw", 0)])
    assert len(program_marks(to_gcode(rinsed), prof)) == 0
    redipped = _plan(prof, [path], [Step("reload", 0), Step("rinse", 0), Step("reload", 5)])
    redipped.steps.append(Step("draw", 0))
    marks = program_marks(to_gcode(redipped), prof)
    assert len(marks) >= 1 and {tuple(c) for c in marks.colour.tolist()} == {prof.wells[5].colour}
    assert marks.length_mm() == pytest.approx(100.0)
    assert np.allclose(marks.width, 5.0)  # depth -2.5 is the 5 mm mark


def test_a_brush_before_any_dip_leaves_nothing():
    prof = load_profile("brush-z")
    path = PlanPath(
        np.array([[150.0, 150.0], [250.0, 150.0]]), np.array([-1.0, -1.0]), (0,) * 3, 0, (0,)
    )
    assert len(program_marks(to_gcode(_plan(prof, [path])), prof)) == 0


def test_fading_paint_gets_lighter_along_the_painted_length():
    prof = _profile("brush-z", lambda d: d["tool"].update(opacity=0.8, fade=0.5))
    path = PlanPath(
        np.array([[100.0 + 10 * k, 150.0] for k in range(26)]), np.full(26, -2.5), (0,) * 3, 0, (0,)
    )
    plan = _plan(prof, [path], [Step("reload", 0), Step("draw", 0)])
    img = bed_preview(to_gcode(plan), prof, PPMM)
    r = _pixel(prof, 0, 150)[0]
    grey = [int(img[r, _pixel(prof, x, 150)[1]].mean()) for x in (110, 200, 330)]
    well = prof.wells[0].colour[0]  # a dark grey well
    assert well < grey[0] < grey[1] < grey[2] < 255  # partial opacity, fading with length
    assert grey[0] == pytest.approx(255 - 0.8 * (255 - well), abs=6)


def test_as_plotted_keeps_the_images_orientation_when_the_plan_turns_it():
    prof = load_profile("pen-z")  # a landscape canvas: a portrait image is turned on the bed
    sl = StrokeList(100, 200, (255, 255, 255), (Stroke.make([[5, 5], [30, 5]], [1, 1], (0, 0, 0)),))
    plan = build_plan(sl, prof)
    assert plan.placement.rotate
    img = as_plotted(plan, to_gcode(plan), PPMM)
    k = plan.placement.scale * PPMM
    assert img.shape[:2] == (round(200 * k), round(100 * k))
    rows, cols = np.nonzero(_dark(img))
    assert rows.mean() == pytest.approx(5 * k, abs=2)  # near the top
    assert cols.min() == pytest.approx(5 * k - 1, abs=2) and cols.max() == pytest.approx(
        30 * k + 1, abs=2
    )


def test_several_pens_plot_as_layers_with_a_pause_and_their_own_ink():
    from bench.bench_devices import cosimulate
    from brushgraph.commands.plot_simulate import simulator_for
    from devices.run import Paused, PlotRun

    pens = [{"color": [0, 0, 0], "width": 0.3}, {"color": [220, 30, 30], "width": 1.0}]
    prof = _profile("pen-z", lambda d: d.update(pens=pens))
    strokes = tuple(
        Stroke.make(
            [[10, 10 + 10 * i], [90, 10 + 10 * i]], [1, 1], (200, 40, 40) if i % 2 else (9, 9, 9)
        )
        for i in range(8)
    )
    plan = build_plan(StrokeList(100, 100, (255, 255, 255), strokes), prof)
    assert [s.index for s in plan.steps if s.kind == "pen"] == [0, 1]  # one change per pen
    prog = to_gcode(plan)
    assert prog.lines.count("M0") == 2
    marks = program_marks(prog, prof)
    by_colour = {tuple(c): set() for c in marks.colour.tolist()}
    for c, w in zip(marks.colour.tolist(), marks.width[:, 0].tolist(), strict=True):
        by_colour[tuple(c)].add(w)
    assert by_colour == {(0, 0, 0): {0.3}, (220, 30, 30): {1.0}}
    sim = simulator_for(prof)
    run = PlotRun(plan, prog)
    changes = []

    def change_pen(ev, t):
        # the board holds on each M0 until the run's cycle start: the operator's resume
        if isinstance(ev, Paused):
            changes.append((ev.pen, sim.state))
            run.resume()

    cosimulate(run, sim, t_max=3600.0, on_event=change_pen)
    assert run.result is not None and run.result.status == "finished" and sim.errors == []
    assert changes == [(0, "Hold"), (1, "Hold")]


def _swept_area_mm2(a, b, w0: float, w1: float, k: int = 200) -> float:
    """The area a round brush of width w0 -> w1 (mm) covers moving from a to b (mm), by
    sampling its discs along the way on a 1/k mm grid (a 10 x 6 mm field)."""
    ys, xs = np.mgrid[0 : 6 : 1 / k, 0 : 10 : 1 / k] + 0.5 / k
    inside = np.zeros(xs.shape, bool)
    for t in np.linspace(0.0, 1.0, 400):
        cx, cy = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        r = (w0 + t * (w1 - w0)) / 2
        inside |= (xs - cx) ** 2 + (ys - cy) ** 2 <= r * r
    return float(inside.sum()) / k / k


@pytest.mark.parametrize(
    "a, b, w0, w1",
    [((3.0, 3.0), (4.0, 3.0), 2.0, 0.5), ((3.0, 3.0), (6.0, 3.4), 2.3, 0.6)],
)
def test_a_tapering_brush_mark_covers_the_area_the_brush_sweeps(a, b, w0, w1):
    from devices.medium import Marks
    from devices.preview import render_marks

    marks = Marks(
        np.array([a], float),
        np.array([b], float),
        np.array([[w0, w1]]),
        np.zeros((1, 3), np.uint8),
        np.ones(1),
        np.zeros(1, np.int64),
    )
    img = render_marks(marks, (40, 24), np.array([[PPMM, 0, 0], [0, PPMM, 0]]), PPMM)
    ink = ((255 - img[..., 0].astype(float)) / 255).sum() / PPMM**2
    # at 4 px/mm (short capped pieces had overpainted such tapers by 7-14 %)
    assert ink == pytest.approx(_swept_area_mm2(a, b, w0, w1), rel=0.05)
