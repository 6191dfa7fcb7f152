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
        (lambda d: d["canvas"].update(margin=200.0), "margin"),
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
    with pytest.raises(ProfileError, match="unknown profile 'nope'; known: brush-z"):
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
