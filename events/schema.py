"""The event schema: one payload definition per event type, validation, and the JSON Schema export.

Every event a client can send is an envelope ``{"type", "payload", "event_id", "schema_version",
"author"}``. Each event type has numbered payload versions; the newest is what clients send and
what the engine's fold (``engine.core.apply_event``) reads. A payload is validated (strictly: no
string-to-number coercion, no NaN, no unknown fields) before anything is stored, and the error
names the field, e.g.
``split.stroke v1: payload.points[3][0]: Input should be a valid number``.

The payload definitions (:mod:`events.payloads`) are the single source: ``events/schema.json``
is generated from them (``python -m events.schema --write``) for clients, and a test checks it
is current.

Validated payloads are *normalized* (defaults filled in, integers given for floats turned into
floats) and serialized canonically (:func:`canonical_json`), so the same intent always yields the
same stored bytes; idempotent retries compare these normalized forms.
"""

from __future__ import annotations

import argparse
import json
import sys
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError, create_model

from engine.errors import InputError
from events.payloads import CURRENT_VERSION, EVENT_TYPES, MAX_COORD, PAYLOADS, UPCASTERS

__all__ = [
    "CURRENT_VERSION",
    "EVENT_TYPES",
    "MAX_AUTHOR",
    "MAX_COORD",
    "PAYLOADS",
    "SCHEMA_JSON_PATH",
    "UPCASTERS",
    "EventValidationError",
    "ValidEvent",
    "canonical_event_id",
    "canonical_json",
    "json_schema",
    "json_schema_text",
    "upcast",
    "validate_event",
    "validate_payload",
]

SCHEMA_JSON_PATH = Path(__file__).with_name("schema.json")

MAX_AUTHOR = 200


class EventValidationError(InputError):
    """An event that does not match its schema. ``field`` is a dotted path such as
    ``payload.points[3][0]`` (or ``type`` / ``event_id`` / ``schema_version``)."""

    def __init__(self, event_type: str | None, field: str, message: str):
        self.event_type = event_type
        self.field = field
        self.message = message
        where = f"{event_type}: " if event_type else ""
        super().__init__(f"{where}{field}: {message}")


@dataclass(frozen=True, slots=True)
class ValidEvent:
    """An event that passed validation: payload normalized, event id canonical (lower-case UUID).

    Only :func:`validate_event` makes these; the store trusts them without validating again.
    """

    type: str
    payload: dict[str, Any]
    event_id: str
    schema_version: int
    author: str = ""
    #: ``canonical_json(payload)``: the exact text stored (computed once, compared on retries).
    payload_json: str = field(default="", repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.payload_json:
            object.__setattr__(self, "payload_json", canonical_json(self.payload))


def canonical_json(obj: Any) -> str:
    """The one serialization used for stored payloads: sorted keys, no spaces, no NaN."""
    return json.dumps(
        obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )


def _field_path(loc: tuple[Any, ...]) -> str:
    path = "payload"
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else f".{part}"
    return path


def validate_payload(event_type: str, payload: Any, schema_version: int | None = None) -> dict:
    """Validate ``payload`` for ``event_type`` and return it normalized (a new dict, JSON-ready).

    Raises :class:`EventValidationError` naming the first bad field.
    """
    versions = PAYLOADS.get(event_type) if isinstance(event_type, str) else None
    if versions is None:
        known = ", ".join(EVENT_TYPES)
        raise EventValidationError(
            None, "type", f"unknown event type {event_type!r} (known: {known})"
        )
    version = CURRENT_VERSION[event_type] if schema_version is None else schema_version
    if isinstance(version, bool) or not isinstance(version, int) or version not in versions:
        raise EventValidationError(
            event_type,
            "schema_version",
            f"unsupported schema_version {schema_version!r} (supported: {sorted(versions)})",
        )
    if not isinstance(payload, dict):
        raise EventValidationError(
            event_type, "payload", f"must be a JSON object, got {type(payload).__name__}"
        )
    model = versions[version]
    try:
        value = model.model_validate(payload)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        raise EventValidationError(
            f"{event_type} v{version}", _field_path(tuple(err["loc"])), err["msg"]
        ) from None
    normalized = value.model_dump(mode="json", by_alias=True)
    _check_with_engine(event_type, normalized)
    return normalized


def _check_with_engine(event_type: str, payload: dict) -> None:
    """Deeper checks owned by the engine (its config objects), used once the engine has them."""
    try:
        if event_type == "paint.configured":
            from engine.painting.config import PaintConfig  # engine, lazily

            check, field = PaintConfig.from_payload, "payload.config"
            arg = payload["config"]
        elif event_type == "document.created":
            from engine.core import PrepareParams

            check, field = PrepareParams.from_dict, "payload.params"
            arg = payload["params"]
        else:
            return
    except ImportError:
        return
    try:
        check(arg)
    except (ValueError, TypeError, KeyError) as exc:
        raise EventValidationError(event_type, field, str(exc)) from None


def upcast(event_type: str, schema_version: int, payload: dict) -> dict:
    """Bring a stored payload of an older version to the current version (identity if current)."""
    while schema_version < CURRENT_VERSION[event_type]:
        payload = UPCASTERS[(event_type, schema_version)](payload)
        schema_version += 1
    return payload


def validate_event(obj: Any, *, default_event_id: str | None = None) -> ValidEvent:
    """Validate one envelope ``{"type", "payload", "event_id"?, "schema_version"?, "author"?}``.

    ``event_id`` must be a UUID string; when it is missing, ``default_event_id`` is used (callers
    derive one deterministically; nothing here invents randomness).
    """
    if not isinstance(obj, dict):
        raise EventValidationError(
            None, "event", f"must be a JSON object, got {type(obj).__name__}"
        )
    unknown = sorted(set(obj) - {"type", "payload", "event_id", "schema_version", "author"})
    if unknown:
        raise EventValidationError(obj.get("type"), unknown[0], "unknown envelope field")
    event_type = obj.get("type")
    if event_type is None:
        raise EventValidationError(None, "type", "missing")
    payload = validate_payload(event_type, obj.get("payload", {}), obj.get("schema_version"))
    raw_id = obj.get("event_id", default_event_id)
    event_id = canonical_event_id(raw_id, event_type)
    author = obj.get("author", "")
    if not isinstance(author, str) or len(author) > MAX_AUTHOR:
        raise EventValidationError(
            event_type, "author", f"must be a string of ≤ {MAX_AUTHOR} chars"
        )
    version = obj.get("schema_version") or CURRENT_VERSION[event_type]
    return ValidEvent(event_type, payload, event_id, version, author)


def canonical_event_id(raw: Any, event_type: str | None = None) -> str:
    """``raw`` as a lower-case hyphenated UUID string, or an error naming ``event_id``."""
    if raw is None:
        raise EventValidationError(event_type, "event_id", "missing (a client-generated UUID)")
    if not isinstance(raw, str):
        raise EventValidationError(event_type, "event_id", "must be a UUID string")
    try:
        return str(uuid.UUID(raw))
    except ValueError:
        raise EventValidationError(event_type, "event_id", f"not a UUID: {raw[:60]!r}") from None


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of an event envelope, one branch per type and version."""
    branches = []
    for event_type, versions in PAYLOADS.items():
        for version, model in versions.items():
            name = "".join(p.capitalize() for p in event_type.replace(".", "_").split("_"))
            branches.append(
                create_model(
                    f"{name}V{version}Event",
                    __config__=ConfigDict(extra="forbid"),
                    __doc__=(model.__doc__ or "").strip(),
                    type=(Literal[event_type], ...),  # type: ignore[valid-type]
                    schema_version=(Literal[version], version),  # type: ignore[valid-type]
                    event_id=(uuid.UUID, ...),
                    author=(Annotated[str, Field(max_length=MAX_AUTHOR)], ""),
                    payload=(model, ...),
                )
            )
    adapter = TypeAdapter(Union[tuple(branches)])  # noqa: UP007 (a runtime tuple of models)
    schema = adapter.json_schema(by_alias=True)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "brushgraph/events/schema.json",
        "title": "brushgraph event",
        "description": (
            "An event envelope as a client sends it. The server adds doc_id, seq, created_at "
            "and state_hash. Generated from events/schema.py; do not edit."
        ),
        "x-current-versions": CURRENT_VERSION,
        **schema,
    }


def json_schema_text() -> str:
    return json.dumps(json_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m events.schema", description="Print or write events/schema.json."
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help=f"write {SCHEMA_JSON_PATH.name}")
    group.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    args = parser.parse_args(argv)
    text = json_schema_text()
    if args.write:
        SCHEMA_JSON_PATH.write_text(text, encoding="utf-8")
    elif args.check:
        current = SCHEMA_JSON_PATH.read_text(encoding="utf-8") if SCHEMA_JSON_PATH.exists() else ""
        if current != text:
            print(
                f"{SCHEMA_JSON_PATH} is stale: run python -m events.schema --write", file=sys.stderr
            )
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
