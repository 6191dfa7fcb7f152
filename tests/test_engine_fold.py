"""The fold's one table of State events agrees with the event schema and the brushes."""

from __future__ import annotations

from dataclasses import replace

import pytest

from engine.brushes import HANDLERS
from engine.core import BRUSHES, STATE_EVENT_TYPES, STEPS, apply_event, initial_state, prepare
from engine.errors import InputError
from events import schema
from tests.conftest import small


def test_every_state_event_has_a_schema_and_every_schema_type_a_home():
    assert STATE_EVENT_TYPES == frozenset(STEPS)
    assert STATE_EVENT_TYPES <= set(schema.EVENT_TYPES)
    outside = set(schema.EVENT_TYPES) - STATE_EVENT_TYPES
    assert outside == {"document.created", "plot.started", "plot.progress", "plot.finished"}
    assert BRUSHES == HANDLERS and set(BRUSHES) <= STATE_EVENT_TYPES


def test_events_outside_the_table_are_refused_and_change_nothing():
    base = prepare(small("camera", 48))
    state = initial_state(base)
    for event_type in ("plot.started", "document.created", "thresholds.set", ""):
        with pytest.raises(InputError, match="unknown event type"):
            apply_event(base, state, event_type, {})
    assert state.seq == 0 and not state.undo_stack


def test_an_edit_clears_redo_and_a_failed_undo_only_advances_seq():
    base = prepare(small("camera", 48))
    s0 = initial_state(base, lam=0.5)
    s1, _, rep = apply_event(base, s0, "undo", {})
    assert rep == {"type": "undo", "action": "undo", "applied": False, "reason": "nothing to undo"}
    assert s1.content is s0.content and s1.seq == 1
    s2, _, _ = apply_event(base, s1, "threshold.set", {"lambda": 0.2})
    s3, _, _ = apply_event(base, s2, "undo", {})
    assert s3.content is s0.content and len(s3.redo_stack) == 1
    s4, diff, _ = apply_event(base, s3, "threshold.set", {"lambda": 0.7})
    assert s4.redo_stack == () and diff["lambda"] == 0.7 and s4.seq == 4


@pytest.mark.parametrize("kind", ["threshold", "paint"])
def test_an_edit_that_changes_nothing_keeps_undo_and_redo(kind):
    """Set a value, set another, undo, then set the value already in force: the report says it
    changed nothing, so redo still brings the other back and undo does not take a step that
    did nothing (on a version-11 Base it did, and a stored log of one replays so)."""
    base = prepare(small("camera", 48))

    def set_(state, v):
        if kind == "threshold":
            return apply_event(base, state, "threshold.set", {"lambda": v})
        return apply_event(base, state, "paint.configured", {"config": {"levels": v}})

    first, second = (0.4, 0.6) if kind == "threshold" else (6, 9)
    s1 = set_(initial_state(base), first)[0]
    s2 = set_(s1, second)[0]
    s3 = apply_event(base, s2, "undo", {})[0]
    s4, _, report = set_(s3, first)
    assert report["applied"] is False
    assert s4.content is s3.content and s4.undo_stack == s3.undo_stack and s4.seq == s3.seq + 1
    s5, _, redo = apply_event(base, s4, "redo", {})
    assert redo["applied"] is True and s5.content is s2.content

    old = replace(base, engine_version="11")
    t1 = apply_event(old, initial_state(old), "threshold.set", {"lambda": 0.4})[0]
    t2 = apply_event(old, t1, "threshold.set", {"lambda": 0.6})[0]
    t3 = apply_event(old, t2, "undo", {})[0]
    t4 = apply_event(old, t3, "threshold.set", {"lambda": 0.4})[0]
    assert t4.redo_stack == () and len(t4.undo_stack) == len(t3.undo_stack) + 1


def test_the_engine_version_changelog_reaches_the_current_version():
    from engine.versions import CHANGELOG, ENGINE_VERSION

    assert list(CHANGELOG) == [str(v) for v in range(1, int(ENGINE_VERSION) + 1)]
