"""The event fold: one step ``(Base, State, event) -> (State, diff, report)``.

:data:`STEPS` is the one table of the State events: each type's step takes
``(base, state, payload, event_id)`` and returns the new State and the report fields. Edits
(λ, the brushes, paint settings) are Content handlers ``(base, content, payload, event_id) ->
(Content, report)`` made undoable by :func:`engine.core.state.edited`; undo and redo move the
stacks. :data:`STATE_EVENT_TYPES` and :data:`BRUSHES` are read off the table, and the event
schema (``events.schema``) is checked against it by the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

from engine.brushes import HANDLERS as BRUSH_HANDLERS
from engine.core.base import Base
from engine.core.state import Content, State, edited, history_step
from engine.core.views import diff_contents
from engine.errors import InputError
from engine.limits import MAX_ENHANCE_LEVELS, MIN_ENHANCE_LEVELS
from engine.versions import quiet_no_ops

ContentHandler = Callable[[Base, Content, dict, str], tuple[Content, dict]]
Step = Callable[[Base, State, dict, str], tuple[State, dict]]


def _threshold_set(base: Base, content: Content, payload: dict, event_id: str):
    lam = payload.get("lambda")
    if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not 0.0 <= lam <= 1.0:
        raise InputError(f"threshold.set: 'lambda' must be a number in [0, 1], got {lam!r}")
    new = replace(content, lam=float(lam))
    report = {"action": "threshold", "applied": new.lam != content.lam}
    return (content if _unchanged(base, report) else new), report


def _paint_configured(base: Base, content: Content, payload: dict, event_id: str):
    from engine.painting import PaintConfig  # painting is optional for vectorizing

    config = payload.get("config")
    if not isinstance(config, dict):
        raise InputError("paint.configured: 'config' must be an object of paint settings")
    new = replace(content, paint=PaintConfig.from_payload(config).to_payload())
    report = {"action": "paint", "applied": new.paint != content.paint}
    return (content if _unchanged(base, report) else new), report


def _unchanged(base: Base, report: dict) -> bool:
    """Whether a settings edit's own Content is to be kept: it changed nothing, and ``base``'s
    version keeps the history then (:func:`engine.versions.quiet_no_ops`; before it, such an
    edit was pushed on the undo stack and cleared redo, and stored logs replay so)."""
    return not report["applied"] and quiet_no_ops(base)


def _paint_enhanced(base: Base, content: Content, payload: dict, event_id: str):
    from engine.brushes.brush_stroke import parse_stroke

    levels = payload.get("levels")
    lo, hi = MIN_ENHANCE_LEVELS, MAX_ENHANCE_LEVELS
    if isinstance(levels, bool) or not isinstance(levels, int) or not lo <= levels <= hi:
        raise InputError(
            f"paint.enhanced: 'levels' must be an integer in {lo}..{hi}, got {levels!r}"
        )
    brush = {"points": payload.get("mask_points"), "radius": payload.get("radius")}
    stroke = parse_stroke(brush, "paint.enhanced (mask_points)", base.shape)
    enhancement = {"mask_points": stroke.points.tolist(), "radius": stroke.radius, "levels": levels}
    new = replace(content, enhancements=content.enhancements + (enhancement,))
    return new, {"action": "enhance", "applied": True}


def _edit(handler: ContentHandler) -> Step:
    """The step of an edit: the handler's Content, made undoable."""

    def step(base: Base, state: State, payload: dict, event_id: str) -> tuple[State, dict]:
        new, report = handler(base, state.content, payload, event_id)
        return edited(state, new), report

    return step


def _history(event_type: str) -> Step:
    """The step of ``undo`` or ``redo``."""

    def step(base: Base, state: State, payload: dict, event_id: str) -> tuple[State, dict]:
        moved = history_step(state, back=event_type == "undo")
        if moved is None:
            report = {"action": event_type, "applied": False, "reason": f"nothing to {event_type}"}
            return replace(state, seq=state.seq + 1), report
        return moved, {"action": event_type, "applied": True}

    return step


#: Handlers for brush events: type -> fn(base, content, payload, event_id) -> (Content, report).
BRUSHES: dict[str, ContentHandler] = dict(BRUSH_HANDLERS)

#: Every State event type and its step.
STEPS: dict[str, Step] = {
    "threshold.set": _edit(_threshold_set),
    **{event_type: _edit(handler) for event_type, handler in BRUSHES.items()},
    "undo": _history("undo"),
    "redo": _history("redo"),
    "paint.configured": _edit(_paint_configured),
    "paint.enhanced": _edit(_paint_enhanced),
}

STATE_EVENT_TYPES = frozenset(STEPS)


def apply_event(
    base: Base,
    state: State,
    event_type: str,
    payload: dict,
    event_id: str = "",
    *,
    with_diff: bool = True,
) -> tuple[State, dict | None, dict]:
    """Apply one event; returns the new State, its diff and a report for clients.

    ``with_diff=False`` skips the diff (None is returned in its place): a replay needs only
    the States, and the diff costs two region computations. Raises :class:`InputError` for
    an event the engine cannot apply (unknown type, bad value); the State is then unchanged
    (it is immutable).
    """
    if state.base_id != base.base_id:
        raise InputError("state belongs to another image")
    step = STEPS.get(event_type)
    if step is None:
        raise InputError(f"unknown event type {event_type!r}")
    new_state, fields = step(base, state, payload, event_id)
    report: dict[str, Any] = {"type": event_type, **fields}
    diff = diff_contents(base, state.content, new_state.content) if with_diff else None
    return new_state, diff, report
