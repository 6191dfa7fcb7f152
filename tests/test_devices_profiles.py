"""Machine profiles and stroke files: the shipped ones load, bad ones fail naming the field."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from devices.profiles import PROFILE_DIR, ProfileError, all_profiles, load_profile, parse_profile
from devices.strokes import StrokeFileError, load_strokes, parse_strokes


def test_shipped_profiles_cover_the_three_machine_kinds():
    kinds = {(p.kind, p.lift) for p in all_profiles()}
    assert {("pen", "z"), ("pen", "servo"), ("brush", "z")} <= kinds
    brush = load_profile("brush-z")
    assert len(brush.wells) >= 2 and not brush.reversible
    depth = brush.depth_for_width(np.array([0.1, 1.0, 5.0, 50.0]))
    assert (np.diff(depth) <= 0).all()  # wider brush, deeper press


def _raw(name="brush-z"):
    return tomllib.loads((PROFILE_DIR / f"{name}.toml").read_text())


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d.pop("bed"), "missing table [bed]"),
        (lambda d: d["feeds"].update(draw=-3), "[feeds] draw must be a positive number"),
        (lambda d: d["feeds"].update(draw="fast"), "[feeds] draw must be a number"),
        (lambda d: d.pop("wells"), "needs at least one [[wells]]"),
        (lambda d: d["tool"].update(reversible=True), "not reversible"),
        (lambda d: d["tool"].update(width_mm=[1, 2]), "same length"),
        (lambda d: d["tool"].update(lift="servo"), 'lift = "z"'),
        (lambda d: d["canvas"].update(width=1000.0), "does not fit"),
        (lambda d: d.update(dialect="marlin"), "dialect must be one of grbl"),
        (lambda d: d["wells"][0].update(x=-5.0), "off the bed"),
        (lambda d: d["wells"][1].update(color=[1, 2, 300]), "color must be three integers"),
        (lambda d: d["wells"][1].update(color=[1, 2.5, 3]), "[wells #2] color must be three"),
        (lambda d: d.update(wells=5), "wells must be a list of [[wells]] tables"),
        (lambda d: d["canvas"].update(margin=200.0), "margin"),
        (lambda d: d["feeds"].update(drow=5.0), "[feeds] drow: unknown field"),
        (lambda d: d.update(baudrate=9600), "brush-z.toml: baudrate: unknown field"),
        (lambda d: d["wells"][2].update(colour=[1, 2, 3]), "[wells #3] colour: unknown field"),
        (lambda d: d["tool"].update(servo_up=40), "[tool] servo_up: unknown field, or one"),
        (lambda d: d["bed"].update(width=float("inf")), "[bed] width must be a finite number"),
        (lambda d: d["tool"].update(z_up=float("nan")), "z_up must be a finite number"),
        (
            lambda d: d["tool"].update(width_mm=[1.0, float("inf")]),
            "width_mm must hold finite numbers only",
        ),
    ],
)
def test_bad_profiles_name_the_field(edit, words):
    d = copy.deepcopy(_raw())
    edit(d)
    with pytest.raises(ProfileError) as info:
        parse_profile(d, "brush-z.toml")
    assert words in str(info.value)
    assert "brush-z.toml" in str(info.value)


def test_servo_profile_needs_distinct_positions():
    d = _raw("pen-servo")
    d["tool"]["servo_down"] = d["tool"]["servo_up"]
    with pytest.raises(ProfileError, match="must differ"):
        parse_profile(d, "x.toml")


def test_unknown_and_broken_profiles(tmp_path):
    known = "known: axidraw-v3, axidraw-v3-a3, brush-z"
    with pytest.raises(ProfileError, match=f"unknown profile 'nope'; {known}"):
        load_profile("nope")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ProfileError, match="bad.toml: not valid TOML"):
        load_profile(bad)


def test_profiles_command_lists_one_line_each():
    out = subprocess.run(
        [sys.executable, "-m", "brushgraph", "profiles"], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert len(out) == len(all_profiles())
    assert any(line.startswith("brush-z") and "wells" in line for line in out)


GOOD = {
    "format": "brushgraph-strokes",
    "version": 1,
    "width": 100,
    "height": 50,
    "background": [255, 255, 255],
    "strokes": [
        {"points": [[1, 2], [3, 4]], "widths": [2, 1], "color": [1, 2, 3], "layer": 0, "segment": 1}
    ],
}


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d.update(format="svg"), "format must be 'brushgraph-strokes'"),
        (lambda d: d.update(version=2), "unsupported stroke list version 2"),
        (lambda d: d.update(width=0), "width must be a positive number"),
        (lambda d: d["strokes"][0].update(widths=[1]), "strokes[0].widths must have one number"),
        (lambda d: d["strokes"][0].update(color=[0, 0, 256]), "strokes[0].color must be three"),
        (lambda d: d["strokes"][0].update(points=[[1, 2, 3]]), "strokes[0].points must be"),
        (lambda d: d["strokes"][0].update(points=[[1, "x"], [2, 2]]), "strokes[0].points"),
        (lambda d: d["strokes"][0].update(widths=[1, -1]), "non-negative"),
        (lambda d: d["strokes"][0].update(layer="top"), "strokes[0].layer must be an integer"),
        (lambda d: d.update(strokes={}), "strokes must be a list"),
    ],
)
def test_bad_stroke_lists_name_the_field(edit, words):
    d = copy.deepcopy(GOOD)
    edit(d)
    with pytest.raises(StrokeFileError) as info:
        parse_strokes(d)
    assert words in str(info.value)


def test_stroke_file_errors_name_the_file(tmp_path):
    f = tmp_path / "s.json"
    f.write_text("{not json")
    with pytest.raises(StrokeFileError, match="s.json: not valid JSON"):
        load_strokes(f)
    f.write_text(json.dumps(GOOD))
    sl = load_strokes(f)
    assert sl.strokes[0].points.shape == (2, 2) and sl.width == 100
    with pytest.raises(StrokeFileError, match="does not exist"):
        load_strokes(tmp_path / "missing.json")


@pytest.mark.parametrize(
    "name, edit, words",
    [
        ("pen-z", lambda d: d["tool"].update(pen_width=0), "[tool] pen_width must be a positive"),
        (
            "pen-z",
            lambda d: d["tool"].update(pen_width=-1.0),
            "[tool] pen_width must be a positive",
        ),
        ("pen-z", lambda d: d["tool"].update(pen_width=500.0), "wider than the canvas room"),
        ("pen-z", lambda d: d["tool"].update(pen_color=[0, 0]), "[tool] pen_color must be three"),
        ("pen-z", lambda d: d.update(pens=[{"color": [0, 0, 255]}]), "[pens #1] width is missing"),
        ("pen-z", lambda d: d.update(pens=[{"color": [1, 2, 3], "width": 0}]), "[pens #1] width"),
        ("pen-z", lambda d: d.update(paper={"color": [255, 255]}), "[paper] color must be three"),
        ("brush-z", lambda d: d["tool"].update(width_mm=[0, 2, 5, 10]), "width_mm must be a pos"),
        ("brush-z", lambda d: d["tool"].update(depth_z=[0.5, -1, -2, -3]), "depth_z must fall"),
        ("brush-z", lambda d: d["tool"].update(opacity=1.5), "opacity and fade"),
        ("brush-z", lambda d: d["tool"].update(fade=-0.1), "[tool] fade must be at least 0"),
    ],
)
def test_bad_hard_copy_fields_name_the_file_and_field(name, edit, words):
    d = copy.deepcopy(_raw(name))
    edit(d)
    with pytest.raises(ProfileError) as info:
        parse_profile(d, f"{name}.toml")
    assert words in str(info.value) and f"{name}.toml" in str(info.value)


def test_hard_copy_fields_default_and_parse():
    pen = load_profile("pen-z")
    assert [(p.colour, p.width) for p in pen.pens] == [((0, 0, 0), 0.5)]
    assert pen.paper == (255, 255, 255)
    brush = load_profile("brush-z")
    assert brush.brush_range == (0.5, 10.0) and brush.opacity == 1.0 and brush.fade == 0.0
    # the width for a depth inverts the depth for a width; above the paper nothing marks
    w = np.array([0.5, 1.3, 4.0, 10.0])
    assert np.allclose(brush.width_for_depth(brush.depth_for_width(w)), w)
    assert brush.width_for_depth(0.5) == 0.0
    d = _raw("pen-z")
    d["pens"] = [{"color": [0, 0, 0], "width": 0.3}, {"color": [200, 0, 0], "width": 0.8}]
    d["paper"] = {"color": [250, 245, 230]}
    two = parse_profile(d, "x.toml")
    assert [p.width for p in two.pens] == [0.3, 0.8] and two.paper == (250, 245, 230)


@pytest.mark.parametrize(
    "name, edit, words",
    [
        ("brush-z", lambda t: t[: t.index("[[wells]]")], "needs at least one [[wells]]"),
        ("pen-z", lambda t: t.replace("pen_width = 0.5", "pen_width = 0"), "pen_width must be"),
        (
            "pen-z",
            lambda t: t.replace(
                "width = 300.0\nheight = 200.0\nmargin = 10.0",
                "width = 20.0\nheight = 20.0\nmargin = 9.9",
            ),
            "wider than the canvas room",
        ),
    ],
)
def test_bad_profiles_get_one_line_and_exit_2_from_plot(tmp_path, name, edit, words):
    text = (PROFILE_DIR / f"{name}.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(edit(text))
    assert path.read_text() != text
    strokes = tmp_path / "s.json"
    strokes.write_text(json.dumps(GOOD))
    r = subprocess.run(
        [sys.executable, "-m", "brushgraph", "plot", str(strokes), "--profile", str(path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "bad.toml" in lines[0]
