"""A batch of events applied in order on a State through the engine, before anything is stored.

:func:`step` is one fold step (the engine's ``apply_event`` for State events; other events
leave the State as it is). :func:`apply_batch` applies a batch on a State and keeps, per event,
what its commit and its broadcast need (:class:`Outcome`), as a :class:`Prepared` batch. It is
pure: the store and the open document are :class:`events.live_document.LiveDocument`'s, whose
``settle`` and ``commit`` append a prepared batch and move the document to its State.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from engine.core import STATE_EVENT_TYPES, Base, State, apply_event, state_hash
from engine.deadline import DeadlineExceeded, deadline
from engine.errors import InputError
from events.schema import ValidEvent
from events.store import StoredEvent


class EventRejected(InputError):
    """The engine refused an event of a batch (``index``); nothing of the batch was stored."""

    def __init__(self, index: int, event_type: str, reason: str):
        self.index = index
        super().__init__(f"events[{index}] ({event_type}): {reason}")


def step(
    base: Base,
    state: State,
    event_type: str,
    payload: Mapping[str, Any],
    event_id: str,
    *,
    with_diff: bool = True,
) -> tuple[State, dict | None, dict]:
    """One fold step. Events outside ``STATE_EVENT_TYPES`` (document.created, plot.*) leave the
    State as it is and never reach the engine. A replay passes ``with_diff=False``: it needs
    the States only, and the diff for clients costs two region computations."""
    if event_type not in STATE_EVENT_TYPES:
        return state, None, {"type": event_type, "applied": False, "reason": "not a state event"}
    return apply_event(base, state, event_type, dict(payload), event_id, with_diff=with_diff)


@dataclass
class Outcome:
    """One event's result: ``stored`` (with before/after States) or ``error`` (an exception).

    ``compute_ms``: how long the engine took to apply it; ``state_hash``: of ``after``,
    computed with it (off the append's path); ``encoded``: its broadcast diff, when the hub
    built it before the append."""

    stored: StoredEvent | None = None
    before: State | None = None
    after: State | None = None
    diff: dict | None = None
    report: dict | None = None
    compute_ms: float = 0.0
    duplicate: bool = False
    error: Exception | None = None
    state_hash: str | None = None
    encoded: dict | None = None


@dataclass
class Prepared:
    """A batch applied on ``start`` (the State after seq ``head``), not yet stored.

    ``outcomes`` has one entry per event (an engine error, or the States and diff); ``good``
    the indices of those to append; ``state`` the State after them all; ``next_head`` the head
    once they are stored (unless some turn out to be retries)."""

    events: Sequence[ValidEvent]
    head: int
    start: State
    outcomes: list[Outcome]
    good: list[int]
    state: State

    @property
    def next_head(self) -> int:
        return self.head + len(self.good)


def apply_batch(
    base: Base,
    start: State,
    head: int,
    events: Sequence[ValidEvent],
    *,
    time_limit: float | None = None,
    strict: bool = False,
) -> Prepared:
    """Apply ``events`` in order from ``start`` (the State after seq ``head``).

    An event the engine refuses (or that runs past ``time_limit`` seconds, None: no limit) is
    answered with its error and the others go on as if it had never been sent; with
    ``strict`` it raises :class:`EventRejected` instead (the batch stands or falls together).
    """
    out = [Outcome() for _ in events]
    good: list[int] = []
    state = start
    for i, ev in enumerate(events):
        t0 = time.perf_counter()
        try:
            with deadline(time_limit):
                new, diff, report = step(base, state, ev.type, ev.payload, ev.event_id)
        except (InputError, DeadlineExceeded) as exc:
            if strict:
                raise EventRejected(i, ev.type, str(exc)) from exc
            out[i].error = exc
            continue
        o = out[i]
        o.compute_ms = (time.perf_counter() - t0) * 1000
        o.before, o.after, o.diff, o.report = state, new, diff, report
        o.state_hash = state_hash(new)
        good.append(i)
        state = new
    return Prepared(events, head, start, out, good, state)
