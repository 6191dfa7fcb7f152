"""Event schema: every type validates, errors name the field, the JSON Schema export is current."""

import json
import uuid

import pytest
from hypothesis import given
from hypothesis import strategies as st

from engine.limits import MAX_POINTS
from events import schema
from events.schema import EventValidationError, validate_event, validate_payload

EID = "0b8f6a1e-5a8e-4e39-9d0e-3f7f1c2b9a10"

GOOD = {
    "document.created": {"image_sha256": "a" * 64, "params": {"max_side": 256}, "title": "cat"},
    "threshold.set": {"lambda": 0.25},
    "split.stroke": {"points": [[1, 2], [3.5, 4]], "radius": 6},
    "merge.stroke": {"points": [[1, 2]], "radius": 0.5},
    "smooth.stroke": {"points": [[0, 0], [10, 10]], "radius": 512},
    "freehand.stroke": {"points": [[0, 0], [5, 1]], "radius": 2, "mode": "snap"},
    "undo": {},
    "redo": {},
    "paint.configured": {"config": {}},
    "paint.enhanced": {"mask_points": [[4, 4]], "radius": 10, "levels": 6},
    "plot.started": {"job_id": "job-1", "profile": "a4-pen"},
    "plot.progress": {"job_id": "job-1", "line": 10, "stroke": 2},
    "plot.finished": {"job_id": "job-1", "status": "aborted", "reason": "user pressed stop"},
}


def test_every_type_has_a_good_example_and_validates():
    assert set(GOOD) == set(schema.EVENT_TYPES)
    for event_type, payload in GOOD.items():
        v = validate_event({"type": event_type, "payload": payload, "event_id": EID})
        assert v.type == event_type
        assert v.schema_version == schema.CURRENT_VERSION[event_type]
        # normalized payloads validate to themselves (a fixed point)
        assert validate_payload(event_type, v.payload) == v.payload


def test_normalization_fills_defaults_and_floats():
    p = validate_payload("split.stroke", {"points": [[1, 2]], "radius": 3})
    assert p == {"points": [[1.0, 2.0]], "radius": 3.0, "shift": False}
    assert json.dumps(p["points"][0]) == "[1.0, 2.0]"
    assert validate_event({"type": "undo", "payload": {}, "event_id": EID.upper()}).event_id == EID


@pytest.mark.parametrize(
    ("event_type", "payload", "field"),
    [
        ("split.stroke", {"points": [[1, 2], [3, "x"]], "radius": 3}, "payload.points[1][1]"),
        ("split.stroke", {"points": [[1, 2, 3]], "radius": 3}, "payload.points[0]"),
        ("split.stroke", {"points": [], "radius": 3}, "payload.points"),
        ("split.stroke", {"points": [[0, 0]] * 4097, "radius": 3}, "payload.points"),
        ("split.stroke", {"points": [[0, 0]], "radius": 0.4}, "payload.radius"),
        ("split.stroke", {"points": [[0, 0]], "radius": 513}, "payload.radius"),
        ("split.stroke", {"points": [[0, 0]], "radius": 3, "shift": 1}, "payload.shift"),
        ("split.stroke", {"points": [[0, 0]], "radius": "3"}, "payload.radius"),
        ("split.stroke", {"points": [[float("nan"), 0]], "radius": 3}, "payload.points[0][0]"),
        ("merge.stroke", {"points": [[0, 0]], "radius": 3, "shift": True}, "payload.shift"),
        ("threshold.set", {"lambda": 1.5}, "payload.lambda"),
        ("threshold.set", {"lambda": True}, "payload.lambda"),
        ("threshold.set", {}, "payload.lambda"),
        ("freehand.stroke", {"points": [[0, 0]], "radius": 3, "mode": "auto"}, "payload.mode"),
        ("undo", {"steps": 2}, "payload.steps"),
        ("paint.enhanced", {"mask_points": [[0, 0]], "radius": 3, "levels": 2.5}, "payload.levels"),
        ("plot.progress", {"job_id": "j", "line": -1, "stroke": 0}, "payload.line"),
        ("plot.finished", {"job_id": "j", "status": "done"}, "payload.status"),
        ("plot.started", {"job_id": "bad id!", "profile": "p"}, "payload.job_id"),
        ("document.created", {"image_sha256": "xyz", "params": {}}, "payload.image_sha256"),
    ],
)
def test_bad_payloads_name_the_field(event_type, payload, field):
    with pytest.raises(EventValidationError) as err:
        validate_event({"type": event_type, "payload": payload, "event_id": EID})
    assert err.value.field == field
    assert field in str(err.value) and event_type in str(err.value)


@pytest.mark.parametrize(
    ("envelope", "field"),
    [
        ({"type": "split.brush", "payload": {}, "event_id": EID}, "type"),
        ({"payload": {}, "event_id": EID}, "type"),
        ({"type": "undo", "payload": {}}, "event_id"),
        ({"type": "undo", "payload": {}, "event_id": "not-a-uuid"}, "event_id"),
        ({"type": "undo", "payload": {}, "event_id": 7}, "event_id"),
        ({"type": "undo", "payload": [], "event_id": EID}, "payload"),
        ({"type": "undo", "payload": {}, "event_id": EID, "schema_version": 9}, "schema_version"),
        ({"type": "undo", "payload": {}, "event_id": EID, "seq": 3}, "seq"),
        ({"type": "undo", "payload": {}, "event_id": EID, "author": 5}, "author"),
    ],
)
def test_bad_envelopes_name_the_field(envelope, field):
    with pytest.raises(EventValidationError) as err:
        validate_event(envelope)
    assert err.value.field == field


def test_paint_config_is_checked_by_the_engine():
    from engine.painting.config import PaintConfig

    PaintConfig.from_payload({})  # the default config is valid
    with pytest.raises(EventValidationError) as err:
        validate_payload("paint.configured", {"config": {"no_such_setting": 1}})
    assert err.value.field == "payload.config"
    assert "no_such_setting" in str(err.value)


def test_document_params_are_checked_by_the_engine():
    with pytest.raises(EventValidationError) as err:
        validate_payload("document.created", {"image_sha256": "a" * 64, "params": {"max_side": 3}})
    assert err.value.field == "payload.params"


def test_exported_json_schema_is_current_and_covers_every_type():
    on_disk = schema.SCHEMA_JSON_PATH.read_text(encoding="utf-8")
    assert on_disk == schema.json_schema_text(), "run: python -m events.schema --write"
    doc = json.loads(on_disk)
    consts = {
        doc["$defs"][b["$ref"].split("/")[-1]]["properties"]["type"]["const"] for b in doc["anyOf"]
    }
    assert consts == set(schema.EVENT_TYPES)
    split = doc["$defs"]["SplitStroke"]["properties"]
    assert split["points"]["maxItems"] == MAX_POINTS
    assert split["radius"]["minimum"] == 0.5 and split["radius"]["maximum"] == 512
    assert schema.main(["--check"]) == 0


coord = st.floats(-1000, 1000, allow_nan=False) | st.integers(-1000, 1000)
stroke_payloads = st.fixed_dictionaries(
    {
        "points": st.lists(st.lists(coord, min_size=2, max_size=2), min_size=1, max_size=50),
        "radius": st.floats(0.5, 512) | st.integers(1, 512),
    },
    optional={"shift": st.booleans()},
)


@given(stroke_payloads, st.uuids())
def test_canonical_form_is_stable(payload, eid):
    v = validate_event({"type": "split.stroke", "payload": payload, "event_id": str(eid)})
    again = validate_event(
        {"type": "split.stroke", "payload": json.loads(v.payload_json), "event_id": str(eid)}
    )
    assert again.payload_json == v.payload_json
    assert again.event_id == str(uuid.UUID(str(eid)))
    assert [[float(x), float(y)] for x, y in payload["points"]] == v.payload["points"]
