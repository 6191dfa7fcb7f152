"""Replay through the real engine: a replayed session equals the live State with and without
snapshots, to any seq; a tampered log, hash or snapshot fails loudly; live documents catch up."""

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.core import BRUSHES, hash_content, state_hash
from events.live_document import LiveDocument
from events.replay import (
    ChainMismatch,
    HashMismatch,
    ReplayError,
    check_chain,
    replay,
    verify,
    write_snapshots,
)
from events.store import SeqConflict, Store
from events.store.chain import GENESIS
from tests.events_support import IMAGE, H, W, eid, lam_event, sqlite_execute


def stack_hashes(state):
    return (
        [hash_content(state.base_id, c) for c in state.undo_stack],
        [hash_content(state.base_id, c) for c in state.redo_stack],
        state.seq,
    )


@pytest.fixture
def store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'r.db'}")
    yield s
    s.close()


# --- the property: replay == live -----------------------------------------------------------

point = st.tuples(st.floats(0, W - 1), st.floats(0, H - 1)).map(list)
stroke_types = sorted(t for t in BRUSHES if t.endswith(".stroke"))


def _stroke(event_type):
    fields = {"points": st.lists(point, min_size=1, max_size=8), "radius": st.floats(1.5, 8)}
    if event_type == "freehand.stroke":
        fields["mode"] = st.sampled_from(["snap", "manual"])
    return st.fixed_dictionaries(fields).map(lambda p: (event_type, p))


session_event = st.one_of(
    st.floats(0, 1).map(lambda lam: ("threshold.set", {"lambda": lam})),
    st.just(("undo", {})),
    st.just(("redo", {})),
    st.integers(0, 50).map(lambda n: ("plot.progress", {"job_id": "j", "line": n, "stroke": 0})),
    *[_stroke(t) for t in stroke_types],
)


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    session=st.lists(session_event, min_size=1, max_size=30),
    batch_sizes=st.lists(st.integers(1, 4), min_size=1, max_size=30),
    every=st.integers(2, 7),
    data=st.data(),
)
def test_replay_equals_live_with_and_without_snapshots(session, batch_sizes, every, data):
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(f"sqlite:///{Path(tmp) / 'p.db'}")
        live, created = LiveDocument.create(store, IMAGE, snapshot_every=every)
        doc_id = created.document.doc_id
        hashes = {1: created.event.state_hash}
        events = [
            {"type": t, "payload": p, "event_id": eid("prop", i)}
            for i, (t, p) in enumerate(session)
        ]
        i = k = 0
        while i < len(events):
            n = batch_sizes[k % len(batch_sizes)]
            applied = live.submit(events[i : i + n])
            assert not any(a.duplicate for a in applied)
            hashes.update({a.event.seq: a.event.state_hash for a in applied})
            assert applied[-1].event.state_hash == state_hash(live.state)
            i, k = i + n, k + 1
        head = live.head
        assert head == len(events) + 1 and sorted(hashes) == list(range(1, head + 1))
        assert store.snapshot_seqs(doc_id) == list(range(every, head + 1, every))

        fresh = replay(store, doc_id, use_snapshots=False)
        snapped = replay(store, doc_id)
        for r in (fresh, snapped):
            assert r.state_hash == state_hash(live.state) == hashes[head]
            assert stack_hashes(r.state) == stack_hashes(live.state)
        assert fresh.snapshot_seq is None and fresh.events_applied == head
        if head >= every:
            assert snapped.snapshot_seq == head // every * every
            assert snapped.events_applied == head - snapped.snapshot_seq

        # Time travel to any seq: from the nearest snapshot, equal to the scratch replay.
        t = data.draw(st.integers(1, head), label="to_seq")
        a, b = replay(store, doc_id, t), replay(store, doc_id, t, use_snapshots=False)
        assert a.state_hash == b.state_hash == hashes[t]
        assert stack_hashes(a.state) == stack_hashes(b.state)
        assert a.snapshot_seq == (t // every * every or None)
        assert a.events_applied == t - (a.snapshot_seq or 0) < every
        assert verify(store, doc_id).snapshots == len(store.snapshot_seqs(doc_id))
        store.close()


# --- the audit check ------------------------------------------------------------------------


def _session(store, n=12, every=5):
    live, created = LiveDocument.create(store, IMAGE, snapshot_every=every)
    for i in range(n):
        live.submit([lam_event(i, round(0.05 + 0.07 * i, 2))])
        if i % 4 == 3:
            live.submit([{"type": "undo", "payload": {}, "event_id": eid("undo", i)}])
    return live


def _rechain(store, doc):
    """Recompute the document's chain hashes from what is stored: a forger who rewrote the log
    and its chain (only the state hashes can catch that, or a copy of the head's chain)."""
    prev = GENESIS
    for ev in store.read(doc):
        prev = check_chain_value(ev, prev)
        sqlite_execute(
            store,
            "UPDATE events SET chain_hash = ? WHERE doc_id = ? AND seq = ?",
            prev,
            doc,
            ev.seq,
        )


def check_chain_value(ev, prev):
    try:
        return check_chain(ev, prev)
    except ChainMismatch as err:
        return err.computed


def test_tampered_hash_is_a_loud_error(store):
    live = _session(store)
    doc = live.doc_id
    report = verify(store, doc)
    assert report.events == live.head and len(report.head_chain) == 64
    sqlite_execute(
        store, "UPDATE events SET state_hash = ? WHERE doc_id = ? AND seq = 7", "0" * 64, doc
    )
    with pytest.raises(ChainMismatch) as err:
        verify(store, doc)
    assert err.value.seq == 7 and "CHAIN MISMATCH" in str(err.value) and doc in str(err.value)
    # with the chain rewritten to match, replay still catches the state hash
    _rechain(store, doc)
    with pytest.raises(HashMismatch) as err:
        verify(store, doc)
    assert not isinstance(err.value, ChainMismatch)
    assert err.value.seq == 7 and err.value.stored == "0" * 64
    assert "HASH MISMATCH" in str(err.value) and doc in str(err.value)
    with pytest.raises(HashMismatch):
        replay(store, doc, 9, use_snapshots=False)
    # Replaying to before the damage still works.
    assert replay(store, doc, 6).seq == 6
    # the rewrite changed the head's chain hash: a copy of the old one exposes it
    assert store.read(doc)[-1].chain_hash != report.head_chain


def test_tampered_payload_is_caught_at_its_seq(store):
    live = _session(store)
    doc = live.doc_id
    sqlite_execute(
        store, "UPDATE events SET payload = ? WHERE doc_id = ? AND seq = 4", '{"lambda":0.99}', doc
    )
    with pytest.raises(HashMismatch) as err:
        verify(store, doc)
    assert err.value.seq == 4


@pytest.mark.parametrize(
    ("column", "value"),
    [
        ("payload", '{"points":[[48.0,36.0]],"radius":2.5}'),
        ("author", "someone else"),
        ("created_at", "2020-01-01T00:00:00.000000Z"),
    ],
)
def test_an_edit_that_leaves_the_state_alone_still_fails_verify(store, column, value):
    """A merge stroke's radius changed within flat ground (the drawing comes out the same), or
    its author or time rewritten: the state hashes all still match, the chain does not."""
    live = _session(store, n=3)
    stroke = {"points": [[48.0, 36.0]], "radius": 2.0}
    live.submit([{"type": "merge.stroke", "payload": stroke, "event_id": eid("merge")}])
    live.submit([lam_event(99, 0.3)])
    doc, seq = live.doc_id, live.head - 1
    before = verify(store, doc)
    sqlite_execute(
        store, f"UPDATE events SET {column} = ? WHERE doc_id = ? AND seq = ?", value, doc, seq
    )
    # the edit leaves every state hash as it was ...
    assert replay(store, doc, use_snapshots=False).state_hash == before.head_hash
    # ... and verify still fails, at the edited event
    with pytest.raises(ChainMismatch) as err:
        verify(store, doc)
    assert err.value.seq == seq


def test_a_dropped_event_breaks_the_chain(store):
    live = _session(store, n=4, every=0)
    doc = live.doc_id
    # drop event 3 and renumber the rest: the seqs are gapless again
    sqlite_execute(store, "DELETE FROM events WHERE doc_id = ? AND seq = 3", doc)
    sqlite_execute(store, "UPDATE events SET seq = seq + 1000 WHERE doc_id = ? AND seq > 3", doc)
    sqlite_execute(store, "UPDATE events SET seq = seq - 1001 WHERE doc_id = ? AND seq > 1000", doc)
    sqlite_execute(store, "UPDATE documents SET head_seq = head_seq - 1 WHERE doc_id = ?", doc)
    with pytest.raises(HashMismatch) as err:
        verify(store, doc)
    assert err.value.seq == 3


def test_tampered_snapshot_is_refused(store):
    live = _session(store, n=12, every=5)
    doc = live.doc_id
    assert store.snapshot_seqs(doc) == [5, 10, 15]
    # Put the State of seq 5 where the snapshot of seq 10 belongs.
    sqlite_execute(
        store,
        "UPDATE snapshots SET data = (SELECT data FROM snapshots WHERE doc_id = ?1 AND seq = 5) "
        "WHERE doc_id = ?1 AND seq = 10",
        doc,
    )
    with pytest.raises(HashMismatch) as err:
        replay(store, doc, 12)
    assert err.value.seq == 10 and "snapshot" in str(err.value)
    with pytest.raises(HashMismatch):
        verify(store, doc)
    # The log itself is fine: without snapshots the replay succeeds, and rebuilt snapshots work.
    assert replay(store, doc, 12, use_snapshots=False).seq == 12
    store.delete_snapshots(doc)
    assert write_snapshots(store, doc, 5) == 3
    assert replay(store, doc, 12).snapshot_seq == 10


def test_replay_range_is_checked(store):
    live = _session(store, n=2)
    with pytest.raises(ReplayError):
        replay(store, live.doc_id, live.head + 1)
    with pytest.raises(ReplayError):
        replay(store, live.doc_id, 0)


# --- live documents ---------------------------------------------------------------------------


def test_two_live_documents_catch_up_on_conflict(store):
    a, created = LiveDocument.create(store, IMAGE, snapshot_every=4)
    b = LiveDocument(store, created.document.doc_id, snapshot_every=4)
    a.submit([lam_event(1, 0.3)])
    # b is stale: without a pinned expected_seq it catches up and appends on the new head.
    out = b.submit([lam_event(2, 0.6)])
    assert out[0].event.seq == 3 and b.head == 3
    # With a pinned, stale expected_seq the client is told (after catching up).
    with pytest.raises(SeqConflict):
        a.submit([lam_event(3, 0.7)], expected_seq=2)
    assert a.head == 3 and state_hash(a.state) == state_hash(b.state)
    # A retried event comes back as a duplicate and changes nothing.
    again = a.submit([lam_event(2, 0.6)])
    assert again[0].duplicate and again[0].event.seq == 3 and a.head == 3
    assert state_hash(a.state) == replay(store, a.doc_id).state_hash


def test_a_retried_event_among_new_ones_is_answered_as_a_duplicate_and_the_log_verifies(store):
    # A retried undo in front of a new redo: applying the undo again would make the redo
    # restore 0.3 instead of 0.6, and store that State's hash.
    def history(i, kind):
        return {"type": kind, "payload": {}, "event_id": eid(kind, i)}

    live, _ = LiveDocument.create(store, IMAGE)
    live.submit([lam_event(1, 0.3), lam_event(2, 0.6)])
    undo = live.submit([history(3, "undo")])
    assert live.state.content.lam == 0.3
    out = live.submit([history(3, "undo"), history(4, "redo")])
    assert out[0].duplicate and out[0].event == undo[0].event
    assert not out[1].duplicate and out[1].event.seq == 5 and live.head == 5
    assert live.state.content.lam == 0.6
    r = replay(store, live.doc_id)  # every stored hash checked
    assert r.state_hash == state_hash(live.state)


def test_time_travel_reuses_recent_states(store):
    live = _session(store, n=12, every=5)  # 16 events, snapshots at 5, 10, 15
    a = live.state_at(12)
    assert a.snapshot_seq == 10 and a.events_applied == 2  # from the snapshot, once
    b = live.state_at(14)
    assert b.snapshot_seq == 12 and b.events_applied == 2  # from the State just replayed
    c = live.state_at(7)
    assert c.snapshot_seq == 5  # the snapshot at 5 was cached when it was written
    for r in (a, b, c):
        assert r.state_hash == replay(store, live.doc_id, r.seq, use_snapshots=False).state_hash


def test_live_document_keeps_recent_states_in_memory(store):
    live, created = LiveDocument.create(store, IMAGE, snapshot_every=0, memory_every=3)
    for i in range(8):
        live.submit([lam_event(i, round(0.1 + 0.05 * i, 2))])
    assert store.snapshot_seqs(live.doc_id) == []  # nothing stored, yet time travel is short:
    r = live.state_at(7)
    assert r.snapshot_seq == 6 and r.events_applied == 1
    assert r.state_hash == replay(store, live.doc_id, 7, use_snapshots=False).state_hash
    # Another process's appends, folded in by catch_up, are remembered too.
    other = LiveDocument(store, live.doc_id, snapshot_every=0, memory_every=3)
    other.submit([lam_event(20, 0.5)])
    live.catch_up()
    assert live.head == 10 and live.state_at(10).events_applied == 1


def test_a_prepared_batch_settles_once_and_its_snapshots_are_due(store):
    from events.schema import validate_event

    live, _ = LiveDocument.create(store, IMAGE, snapshot_every=2, memory_every=2)
    evs = [validate_event(lam_event(i, 0.2 + 0.1 * i)) for i in range(3)]
    prepared = live.apply_batch(evs)
    assert live.head == 1 and store.event_count(live.doc_id) == 1  # nothing stored yet
    outcomes = live.settle(prepared)
    assert [o.stored.seq for o in outcomes] == [2, 3, 4]
    assert live.head == 4 and state_hash(live.state) == outcomes[-1].stored.state_hash
    due = live.due_snapshots(outcomes)
    assert [seq for seq, _, _ in due] == [2, 4]
    for seq, h, state in due:
        live.write_snapshot(seq, h, state)
    assert store.snapshot_seqs(live.doc_id) == [2, 4]
    assert verify(store, live.doc_id).snapshots == 2
    with pytest.raises(SeqConflict):
        live.settle(prepared)  # not at the head any more: nothing stored twice
    assert store.event_count(live.doc_id) == 4
