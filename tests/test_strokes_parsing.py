"""The stroke-list format has one reader: devices parse through the engine's StrokeList."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from devices.strokes import StrokeFileError, load_strokes, parse_strokes, strokes_to_json
from engine.errors import InputError
from engine.painting import PaintConfig, StrokeList, paint

MINIMAL = {
    "format": "brushgraph-strokes",
    "version": 1,
    "width": 40,
    "height": 30,
    "strokes": [{"points": [[1.5, 2.0], [10.25, 12.0]], "color": [10, 20, 30]}],
}


def test_optional_fields_take_their_documented_defaults():
    sl = StrokeList.from_json(MINIMAL)
    assert sl.background == (255, 255, 255)
    s = sl.strokes[0]
    assert s.widths.tolist() == [1.0, 1.0] and s.layer == 0 and s.segment == -1
    assert parse_strokes(MINIMAL) == sl


numbers = st.floats(-50, 500, allow_nan=False).map(lambda v: round(v, 3))
stroke_docs = st.builds(
    lambda pts, w, c, layer, seg: {
        "points": [[x, y] for x, y in pts],
        "widths": [abs(v) for v in w[: len(pts)]] + [1.0] * max(0, len(pts) - len(w)),
        "color": c,
        "layer": layer,
        "segment": seg,
    },
    st.lists(st.tuples(numbers, numbers), min_size=1, max_size=6),
    st.lists(numbers, min_size=0, max_size=6),
    st.lists(st.integers(0, 255), min_size=3, max_size=3),
    st.integers(0, 5),
    st.integers(-1, 10_000),
)


@settings(max_examples=40, deadline=None)
@given(st.lists(stroke_docs, max_size=5), st.integers(1, 4000), st.integers(1, 4000))
def test_devices_and_engine_read_every_document_alike(strokes, w, h):
    doc = {"format": "brushgraph-strokes", "version": 1, "width": w, "height": h,
           "background": [1, 2, 3], "strokes": strokes}  # fmt: skip
    ours = StrokeList.from_json(doc)
    theirs = parse_strokes(doc)
    assert type(theirs) is StrokeList and theirs == ours
    # Writing back and reading again is the identity (the devices writer is the engine's).
    assert StrokeList.from_json(json.loads(json.dumps(strokes_to_json(theirs)))) == ours


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d.update(format="svg"), "format must be 'brushgraph-strokes'"),
        (lambda d: d.update(version=3), "unsupported stroke list version 3"),
        (lambda d: d.update(height=-2), "height must be a positive number of pixels"),
        (lambda d: d.update(width=10.5), "width must be a positive number of pixels"),
        (lambda d: d.update(background=[0, 0]), "background must be three integers"),
        (lambda d: d["strokes"][0].update(points=[]), "strokes[0].points must be a non-empty"),
        (lambda d: d["strokes"][0].update(points=[[1, None]]), "points must hold finite"),
        (lambda d: d["strokes"][0].update(points=[[1, float("inf")]]), "non-finite"),
        (lambda d: d["strokes"][0].update(widths=[1, 2, 3]), "strokes[0].widths must have one"),
        (lambda d: d["strokes"][0].update(widths=[1, -2]), "finite and non-negative"),
        (lambda d: d["strokes"][0].update(color="red"), "strokes[0].color must be three"),
        (lambda d: d["strokes"][0].update(segment=1.5), "strokes[0].segment must be an integer"),
        (lambda d: d["strokes"][0].update(brush=3), "strokes[0] has unknown field 'brush'"),
        (lambda d: d["strokes"].append(7), "strokes[1] must be an object"),
    ],
)
def test_one_error_message_names_what_is_wrong(edit, words):
    d = copy.deepcopy(MINIMAL)
    edit(d)
    with pytest.raises(InputError) as engine_err:
        StrokeList.from_json(d)
    with pytest.raises(StrokeFileError) as device_err:
        parse_strokes(d)
    assert words in str(engine_err.value)
    assert str(device_err.value) == str(engine_err.value)


def test_a_painted_file_loads_on_the_device_side_unchanged(tmp_path):
    rng = np.random.default_rng(3)
    img = np.repeat(np.repeat((rng.random((6, 8, 3)) * 255).astype(np.uint8), 6, 0), 6, 1)
    sl = paint(img, PaintConfig(levels=8))
    f = tmp_path / "painting.json"
    f.write_text(json.dumps(sl.to_json()))
    assert load_strokes(f) == sl
    f.write_text(json.dumps({**sl.to_json(), "version": 9}))
    with pytest.raises(StrokeFileError, match=r"painting.json: unsupported stroke list version 9"):
        load_strokes(f)
