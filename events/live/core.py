"""The live hub's protocol core, with no I/O: messages in, effects and replies out.

Like ``websockets``' own ``Protocol``, this module never touches a socket, a clock or the store.
:func:`handle` takes one raw message from a client and that client's
:class:`~events.live.session.Session` (the connection's state machine) and returns
``(effects, replies)``:

- ``replies`` are messages for this client only (errors, pong), ready to serialize;
- ``effects`` are what the I/O layer (``events.live.server``) must do: check a token and join
  (:class:`Join`), validate-append-apply-broadcast an event (:class:`Submit`), relay a cursor
  (:class:`Presence`), replay to a seq (:class:`History`), summarize regions (:class:`Regions`).

This module decides; :mod:`events.live.messages` builds every message the hub sends (these
replies, and the welcome, event, duplicate, history, regions, presence and resync messages)
from values the I/O layer hands in. The wire format is written down in ``docs/protocol.md``.
"""

from __future__ import annotations

import json
import logging
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.core import STATE_EVENT_TYPES
from events.live.messages import error
from events.live.session import Session
from events.schema import MAX_AUTHOR, EventValidationError, ValidEvent, validate_event

log = logging.getLogger("brushgraph.hub")

#: Deepest nesting of arrays and objects a message may have (a stroke's points are 5 deep).
MAX_DEPTH = 32
#: Largest absolute cursor coordinate (pixels) a client may send.
MAX_CURSOR = 1e6

#: Close codes beyond the protocol's ordinary ones (docs/protocol.md lists these).
CLOSE_UNAUTHORIZED = 4401
CLOSE_NOT_FOUND = 4404
CLOSE_HELLO_TIMEOUT = 4408
CLOSE_FULL = 4429
CLOSE_UNREPLAYABLE = 4409

CLIENT_MESSAGE_TYPES = ("hello", "intent", "cursor", "history", "regions", "ping")

#: The longest name a person may go by: hello's ``name`` and an upload's ``author``.
NAME_CHARS = min(40, MAX_AUTHOR)

_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")
_PALETTE = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324")


# --- effects -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Join:
    """Check ``token`` for the session's document; on success send a welcome and subscribe."""

    token: str
    name: str
    colour: str
    last_seq: int | None
    have_base: str | None


@dataclass(frozen=True)
class Submit:
    """Append ``event`` (validated) at ``expected_seq`` (None: at the head), apply, broadcast."""

    event: ValidEvent
    expected_seq: int | None
    ref: Any = None


@dataclass(frozen=True)
class Presence:
    """Relay this peer's cursor (image pixel coordinates, or None when it left the canvas)."""

    cursor: tuple[float, float] | None


@dataclass(frozen=True)
class History:
    """Reply with the State after ``seq`` (time travel; nothing changes)."""

    seq: int
    ref: Any = None


@dataclass(frozen=True)
class Regions:
    """Reply with the smallest and the isolated regions of the current State."""

    ref: Any = None


@dataclass(frozen=True)
class Refuse:
    """Send the error ``code`` and close the connection with ``close_code``."""

    code: str
    message: str
    close_code: int


Effect = Join | Submit | Presence | History | Regions | Refuse


def _refill(session: Session, now: float) -> bool:
    lim = session.limits
    if session.tokens < 0:
        session.tokens, session.refilled_at = lim.burst, now
    elapsed = max(0.0, now - session.refilled_at)
    session.tokens = min(lim.burst, session.tokens + elapsed * lim.rate)
    session.refilled_at = now
    if session.tokens < 1.0:
        return False
    session.tokens -= 1.0
    return True


def _ref(msg: dict) -> tuple[Any, dict | None]:
    ref = msg.get("ref")
    if ref is None:
        return None, None
    if isinstance(ref, bool) or not isinstance(ref, (str, int)) or len(str(ref)) > 64:
        return None, error(
            "bad_message", "ref must be a string or integer (≤ 64 chars)", field="ref"
        )
    return ref, None


def _opt_int(msg: dict, key: str, lo: int) -> tuple[int | None, str | None]:
    v = msg.get(key)
    if v is None:
        return None, None
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        return None, f"{key} must be an integer ≥ {lo}"
    return v, None


def handle(
    message: str | bytes, session: Session, *, now: float = 0.0
) -> tuple[list[Effect], list[dict]]:
    """Process one client message. ``now`` (seconds, any monotonic origin) feeds the rate limit.

    Never raises for anything a client can send: every problem is an ``error`` reply. Every
    message costs a rate-limit token, oversized and malformed ones included. A failure of the
    server's own (a bug) is answered ``internal`` and logged on one line.
    """
    try:
        return _handle(message, session, now)
    except Exception as exc:  # the contract: a reply, never an exception
        log.error("handle failed on a message from %s: %r", session.peer, exc)
        return [], [error("internal", "the server could not process this message")]


_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
_OPENS = np.zeros(256, np.int8)
_OPENS[[ord("["), ord("{")]] = 1
_OPENS[[ord("]"), ord("}")]] = -1


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in the valid JSON ``text`` (0 for a scalar).

    A scan at C speed (strings removed, then the brackets' running sum), so a 4,096-point
    stroke costs well under a millisecond and a client cannot make the check itself slow."""
    brackets = _NOT_BRACKET.sub("", _JSON_STRING.sub("", text))
    if not brackets:
        return 0
    steps = _OPENS[np.frombuffer(brackets.encode("ascii"), np.uint8)]
    return int(np.cumsum(steps, dtype=np.int32).max())


def message_problem(msg: Any, text: str) -> tuple[str, str] | None:
    """``(field, problem)`` for the first part of a parsed message no field may hold: nesting
    deeper than :data:`MAX_DEPTH`, or a string or object key that is not valid Unicode (a lone
    surrogate, which JSON's ``\\ud800`` escape makes and UTF-8 cannot carry). None when clean.

    ``text`` is the message's JSON text: lone surrogates come only from ``\\u`` escapes of
    D800..DFFF, so the strings are walked only when the text has one."""
    if json_depth(text) > MAX_DEPTH:
        return "message", f"nested deeper than {MAX_DEPTH} levels"
    if _SURROGATE_ESCAPE.search(text) is None:
        return None
    stack: list[tuple[Any, str]] = [(msg, "")]
    while stack:
        value, path = stack.pop()
        if isinstance(value, str):
            if not _valid_unicode(value):
                return path, "not valid Unicode (a lone surrogate)"
        elif isinstance(value, dict):
            for k, v in value.items():
                if not _valid_unicode(k):
                    return path or "message", "an object key is not valid Unicode"
                stack.append((v, f"{path}.{k}" if path else k))
        elif isinstance(value, list):
            stack.extend((v, f"{path}[{i}]") for i, v in enumerate(value) if not _number(v))
    return None


def _number(v: Any) -> bool:
    return isinstance(v, (int, float))


def _valid_unicode(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _handle(message: str | bytes, session: Session, now: float) -> tuple[list[Effect], list[dict]]:
    if not _refill(session, now):
        wait = (1.0 - session.tokens) / session.limits.rate
        return [], [error("rate_limited", "too many messages", retry_after=round(wait, 3))]
    size = (
        len(message.encode("utf-8", "surrogatepass")) if isinstance(message, str) else len(message)
    )
    if size > session.limits.max_message_bytes:
        return [], [
            error(
                "too_large",
                f"message of {size} bytes; the limit is {session.limits.max_message_bytes}",
                limit=session.limits.max_message_bytes,
            )
        ]
    if isinstance(message, (bytes, bytearray, memoryview)):
        return [], [error("bad_json", "binary frames are not accepted; send JSON text")]
    try:
        msg = json.loads(message)
    except (ValueError, RecursionError) as exc:
        return [], [error("bad_json", f"not JSON: {str(exc)[:120]}")]
    if not isinstance(msg, dict):
        return [], [error("bad_message", "a message must be a JSON object", field="type")]
    problem = message_problem(msg, message)
    ref, bad = _ref(msg)
    if problem is not None:
        where, what = problem
        if isinstance(ref, str) and not _valid_unicode(ref):
            ref = None
        return [], [error("bad_message", f"{where}: {what}", field=where, ref=ref)]
    if bad:
        return [], [bad]
    kind = msg.get("type")
    if kind not in CLIENT_MESSAGE_TYPES:
        return [], [
            error(
                "bad_message",
                f"unknown message type {kind!r} (known: {', '.join(CLIENT_MESSAGE_TYPES)})",
                field="type",
                ref=ref,
            )
        ]
    if kind == "ping":
        return [], [{"type": "pong", "ref": ref} if ref is not None else {"type": "pong"}]
    if kind == "hello":
        return _hello(msg, session, ref)
    if not session.joined:
        return [], [error("not_joined", f"{kind} before hello", ref=ref)]
    if kind == "intent":
        return _intent(msg, session, ref)
    if kind == "cursor":
        return _cursor(msg, ref)
    if kind == "history":
        seq, err = _opt_int(msg, "seq", 1)
        if err or seq is None:
            return [], [error("bad_message", err or "seq is required", field="seq", ref=ref)]
        return [History(seq, ref)], []
    return [Regions(ref)], []  # "regions"


def _hello(msg: dict, session: Session, ref: Any) -> tuple[list[Effect], list[dict]]:
    if session.joined:
        return [], [error("already_joined", "this connection already joined", ref=ref)]
    token = msg.get("token")
    if not isinstance(token, str) or not 0 < len(token) <= 200:
        why = "hello needs a token (a string of ≤ 200 chars)"
        return [Refuse("unauthorized", why, CLOSE_UNAUTHORIZED)], []
    name = msg.get("name", "")
    if not isinstance(name, str) or len(name) > NAME_CHARS:
        why = f"name must be a string of ≤ {NAME_CHARS} chars"
        return [], [error("bad_message", why, field="name")]
    colour = msg.get("colour")
    if colour is None:
        colour = _PALETTE[sum(session.peer.encode()) % len(_PALETTE)]
    elif not isinstance(colour, str) or not _COLOUR.match(colour):
        return [], [error("bad_message", "colour must be #rrggbb", field="colour", ref=ref)]
    last_seq, err = _opt_int(msg, "last_seq", 0)
    if err:
        return [], [error("bad_message", err, field="last_seq", ref=ref)]
    have_base = msg.get("have_base")
    if have_base is not None and (not isinstance(have_base, str) or len(have_base) > 128):
        return [], [error("bad_message", "have_base must be a base id", field="have_base")]
    return [Join(token, name.strip() or session.peer, colour, last_seq, have_base)], []


def _intent(msg: dict, session: Session, ref: Any) -> tuple[list[Effect], list[dict]]:
    ev = msg.get("event")
    # Errors name the event id (when there is one) so the author can match them to the intent.
    eid = ev.get("event_id") if isinstance(ev, dict) else None
    eid = eid if isinstance(eid, str) and len(eid) <= 64 else None
    if session.access != "edit":
        return [], [
            error("forbidden", "view-only access: edits are refused", ref=ref, event_id=eid)
        ]
    expected, err = _opt_int(msg, "expected_seq", 1)
    if err:
        return [], [error("bad_message", err, field="expected_seq", ref=ref, event_id=eid)]
    if not isinstance(ev, dict):
        return [], [error("bad_message", "intent needs an event object", field="event", ref=ref)]
    # The author is who joined, not what the message claims.
    envelope = {k: v for k, v in ev.items() if k != "author"}
    envelope["author"] = session.name
    try:
        valid = validate_event(envelope)
    except EventValidationError as exc:
        return [], [
            error(
                "invalid_event",
                str(exc),
                field=exc.field,
                ref=ref,
                event_id=eid,
            )
        ]
    refused = not_an_edit(valid.type)
    if refused is not None:
        return [], [error("invalid_event", refused, field="type", ref=ref, event_id=eid)]
    return [Submit(valid, expected, ref)], []


def not_an_edit(event_type: str) -> str | None:
    """Why an editor may not send ``event_type``, or None for an edit (a State event type).

    The log also holds records no editor makes: ``document.created`` (the server's, at seq 1)
    and the ``plot.*`` job records, which only the plotting path (``brushgraph plot``, the
    device runner) appends through the store. Accepting them from a client would let any
    editor forge a plot history."""
    if event_type in STATE_EVENT_TYPES:
        return None
    if event_type == "document.created":
        return "document.created is made by the server, not by editors"
    if event_type.startswith("plot."):
        return f"{event_type} is written by the plotter, not by editors"
    return f"{event_type} is not an edit (editors send: {', '.join(sorted(STATE_EVENT_TYPES))})"


def _cursor(msg: dict, ref: Any) -> tuple[list[Effect], list[dict]]:
    x, y = msg.get("x"), msg.get("y")
    if x is None and y is None:
        return [Presence(None)], []
    # Compared before any float conversion: an integer of 309 digits has none.
    ok = all(
        not isinstance(v, bool)
        and isinstance(v, (int, float))
        and -MAX_CURSOR <= v <= MAX_CURSOR
        and math.isfinite(v)
        for v in (x, y)
    )
    if not ok:
        return [], [error("bad_message", "cursor needs finite numbers x and y", field="x", ref=ref)]
    return [Presence((float(x), float(y)))], []
