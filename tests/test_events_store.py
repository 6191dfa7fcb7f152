"""The event store on a real SQLite file: appends, idempotency, optimistic concurrency, tokens,
snapshots, export/import. (No engine needed: state hashes here are opaque strings.)

With ``BRUSHGRAPH_TEST_POSTGRES=postgresql+psycopg://user@host/db`` (a server the tests may
create databases on) every backend-neutral test runs on PostgreSQL as well."""

import os
import sqlite3
import traceback
import uuid

import pytest

from events.schema import EventValidationError
from events.store import (
    DocumentNotFound,
    EventIdConflict,
    PartlyStored,
    SeqConflict,
    SnapshotMismatch,
    Store,
    StoreError,
)

IMAGE = b"\x89PNG fake bytes: the store treats images as opaque blobs"


def ev(i, doc="d"):
    eid = str(uuid.uuid5(uuid.NAMESPACE_OID, f"{doc}/{i}"))
    return {"type": "threshold.set", "payload": {"lambda": (i % 100) / 100}, "event_id": eid}


def stroke(i):
    eid = str(uuid.uuid5(uuid.NAMESPACE_OID, f"stroke/{i}"))
    return {
        "type": "split.stroke",
        "payload": {"points": [[i, 0], [i + 1, 5]], "radius": 4},
        "event_id": eid,
        "author": "ann",
    }


@pytest.fixture
def store(new_url):
    s = Store(new_url())
    yield s
    s.close()


@pytest.fixture
def sqlite_store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'events.db'}")
    yield s
    s.close()


@pytest.fixture
def doc(store):
    return store.create_document(image=IMAGE, params={"max_side": 64}, title="t", state_hash="h1")


def seqs(store, doc_id):
    return [e.seq for e in store.read(doc_id)]


def test_create_document_writes_seq_1_and_the_image(store, doc):
    d = doc.document
    assert d.head_seq == 1 and doc.event.seq == 1 and doc.event.type == "document.created"
    assert doc.event.payload["image_sha256"] == d.image_sha256
    assert store.get_image(d.image_sha256) == (IMAGE, "application/octet-stream")
    assert store.get_document(d.doc_id) == d
    assert [x.doc_id for x in store.list_documents()] == [d.doc_id]
    # The same image twice is stored once.
    other = store.create_document(image=IMAGE, params={"max_side": 64}, state_hash="h1")
    assert other.document.image_sha256 == d.image_sha256
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("SELECT count(*) FROM images").scalar() == 1


def test_tokens_grant_edit_or_view_and_are_stored_hashed(sqlite_store, tmp_path):
    store = sqlite_store
    doc = store.create_document(image=IMAGE, params={"max_side": 64}, state_hash="h1")
    d = doc.document.doc_id
    assert store.check_token(d, doc.edit_token) == "edit"
    assert store.check_token(d, doc.view_token) == "view"
    assert store.check_token(d, "guess") is None
    assert store.check_token("no-such-doc", doc.edit_token) is None
    store.close()
    raw = b"".join(p.read_bytes() for p in tmp_path.iterdir() if p.name.startswith("events.db"))
    assert doc.edit_token.encode() not in raw and doc.view_token.encode() not in raw
    s2 = Store(f"sqlite:///{tmp_path / 'events.db'}")
    new_edit, _ = s2.reset_tokens(d)
    assert s2.check_token(d, doc.edit_token) is None and s2.check_token(d, new_edit) == "edit"
    s2.close()


def test_appends_are_gapless_and_read_back(store, doc):
    d = doc.document.doc_id
    first = store.append(d, [ev(0)], 1, state_hashes=["a"])
    batch = store.append(d, [ev(i) for i in range(1, 6)], 2, state_hashes=list("bcdef"))
    free = store.append(d, [stroke(0)], None, state_hashes=["g"])  # at whatever the head is
    assert [e.seq for e in first + batch + free] == list(range(2, 9))
    assert seqs(store, d) == list(range(1, 9)) and store.head(d) == 8
    assert [e.seq for e in store.read(d, 3, to_seq=6)] == [4, 5, 6]
    assert [e.seq for e in store.read(d, 0, limit=2)] == [1, 2]
    assert free[0].payload == {"points": [[0.0, 0.0], [1.0, 5.0]], "radius": 4.0, "shift": False}
    assert free[0].author == "ann" and free[0].state_hash == "g"
    assert store.read(d, 2)[0] == batch[0]
    assert store.get_event(batch[2].event_id) == batch[2]


def test_stale_expected_seq_is_a_conflict_and_stores_nothing(store, doc):
    d = doc.document.doc_id
    store.append(d, [ev(0)], 1, state_hashes=["a"])
    with pytest.raises(SeqConflict) as err:
        store.append(d, [ev(1), ev(2)], 1, state_hashes=["b", "c"])
    assert (err.value.expected, err.value.head) == (1, 2)
    assert seqs(store, d) == [1, 2]
    assert store.get_event(ev(1)["event_id"]) is None


def test_retry_returns_the_stored_event(store, doc):
    d = doc.document.doc_id
    stored = store.append(d, [ev(0), ev(1)], 1, state_hashes=["a", "b"])
    store.append(d, [ev(2)], 3, state_hashes=["c"])
    # A retry after a lost reply: stale expected_seq, and even a different claimed state hash.
    again = store.append(d, [ev(0), ev(1)], 1, state_hashes=["x", "y"])
    assert again == stored
    # Normalization makes an int and a float lambda the same payload.
    e = ev(7)
    e["payload"] = {"lambda": 0}
    first = store.append(d, [e], None, state_hashes=["z"])
    e["payload"] = {"lambda": 0.0}
    assert store.append(d, [e], None, state_hashes=["z"]) == first
    assert seqs(store, d) == list(range(1, 6))


def test_partly_retried_batch_appends_only_the_new_events(store, doc):
    d = doc.document.doc_id
    old = store.append(d, [ev(0)], 1, state_hashes=["a"])
    out = store.append(d, [ev(0), ev(1)], 2, state_hashes=["a", "b"])
    assert out[0] == old[0] and out[1].seq == 3
    assert seqs(store, d) == [1, 2, 3]


def test_same_event_id_other_payload_is_a_conflict(store, doc):
    d = doc.document.doc_id
    store.append(d, [ev(0)], 1, state_hashes=["a"])
    changed = dict(ev(0), payload={"lambda": 0.99})
    with pytest.raises(EventIdConflict):
        store.append(d, [changed], 2, state_hashes=["b"])
    other_doc = store.create_document(image=b"other", params={}, state_hash="h")
    with pytest.raises(EventIdConflict):
        store.append(other_doc.document.doc_id, [ev(0)], 1, state_hashes=["a"])
    assert seqs(store, d) == [1, 2] and seqs(store, other_doc.document.doc_id) == [1]


def test_one_bad_event_stores_nothing_of_its_batch(store, doc):
    d = doc.document.doc_id
    bad = dict(stroke(3), payload={"points": [[0, 0]], "radius": 9999})
    with pytest.raises(EventValidationError) as err:
        store.append(d, [stroke(1), stroke(2), bad, stroke(4)], 1, state_hashes=list("abcd"))
    assert err.value.field == "payload.radius"
    with pytest.raises(EventValidationError):
        store.append(d, [ev(1), ev(1)], 1, state_hashes=["a", "a"])
    with pytest.raises(EventValidationError):
        created = {
            "type": "document.created",
            "payload": doc.event.payload,
            "event_id": ev(5)["event_id"],
        }
        store.append(d, [created], 1, state_hashes=["a"])
    with pytest.raises(StoreError):
        store.append(d, [ev(1)], 1, state_hashes=[])
    assert seqs(store, d) == [1]


def test_unknown_document(store):
    with pytest.raises(DocumentNotFound):
        store.append("nope", [ev(0)], None, state_hashes=["a"])
    with pytest.raises(DocumentNotFound):
        store.append("nope", [ev(0)], 0, state_hashes=["a"])
    with pytest.raises(DocumentNotFound):
        store.read("nope")
    with pytest.raises(DocumentNotFound):
        store.get_document("nope")
    assert store.event_count() == 0


def test_sqlite_connections_are_durable_wal_with_foreign_keys(sqlite_store, tmp_path):
    store = sqlite_store
    store.create_document(image=IMAGE, params={"max_side": 64}, state_hash="h1")
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 2  # FULL
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 30_000
    relaxed = Store(f"sqlite:///{tmp_path / 'events.db'}", sqlite_synchronous="NORMAL")
    with relaxed.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 1
    relaxed.close()
    with pytest.raises(StoreError):
        Store(f"sqlite:///{tmp_path / 'x.db'}", sqlite_synchronous="SOMETIMES")
    # Foreign keys are enforced: an event for a missing document is refused by the database.
    raw = sqlite3.connect(tmp_path / "events.db")
    raw.execute("PRAGMA foreign_keys=ON")
    with pytest.raises(sqlite3.IntegrityError):
        raw.execute(
            "INSERT INTO events VALUES ('ghost', 1, 'e', 'undo', 1, '{}', '', 't', 'h', 'c')"
        )
    raw.close()


def test_snapshots_must_agree_with_the_log(store, doc):
    d = doc.document.doc_id
    store.append(d, [ev(i) for i in range(4)], 1, state_hashes=["a", "b", "c", "d"])
    assert store.put_snapshot(d, 3, "f1", "b", b"state@3")
    assert not store.put_snapshot(d, 3, "f1", "b", b"state@3")  # already there
    store.put_snapshot(d, 5, "f1", "d", b"state@5")
    with pytest.raises(SnapshotMismatch):
        store.put_snapshot(d, 4, "f1", "not-c", b"state@4")
    with pytest.raises(StoreError):
        store.put_snapshot(d, 99, "f1", "x", b"")
    assert store.nearest_snapshot(d, 4, "f1").seq == 3
    assert store.nearest_snapshot(d, 5, "f1").data == b"state@5"
    assert store.nearest_snapshot(d, 2, "f1") is None
    assert store.nearest_snapshot(d, 5, "f2") is None  # another encoder's snapshots are ignored
    assert store.snapshot_seqs(d) == [3, 5]
    assert store.delete_snapshots(d) == 2 and store.snapshot_seqs(d) == []


def test_export_and_import_reproduce_the_log(store, doc, new_url):
    d = doc.document.doc_id
    store.append(d, [stroke(i) for i in range(3)], 1, state_hashes=["a", "b", "c"])
    bundle = store.export_document(d)
    with pytest.raises(StoreError):
        store.import_document(bundle)  # the same document is already here
    other = Store(new_url("other"))
    imported = other.import_document(bundle)
    assert imported.document == store.get_document(d)
    assert other.read(d) == store.read(d)
    assert other.check_token(d, imported.edit_token) == "edit"
    assert other.check_token(d, doc.edit_token) is None  # tokens are not exported
    tampered = dict(bundle, image={"media_type": "x", "data": b"other bytes"})
    third = Store(new_url("third"))
    with pytest.raises(StoreError):
        third.import_document(tampered)
    gap = dict(bundle, events=[bundle["events"][0], bundle["events"][2]])
    with pytest.raises(StoreError):
        third.import_document(gap)
    assert third.list_documents() == []
    other.close()
    third.close()


@pytest.mark.parametrize("round_", range(4))
def test_processes_opening_a_new_database_at_once_migrate_it_once(new_url, round_):
    # Six processes, four rounds: a process that read the revision before another committed
    # a step re-ran that step, which three processes in one round caught only now and then.
    url = new_url(f"racing{round_}")
    pids = []
    for _ in range(6):
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                Store(url).close()
                code = 0
            except BaseException:
                traceback.print_exc()  # the child's reason, in the test's captured stderr
            finally:
                os._exit(code)
        pids.append(pid)
    for pid in pids:
        _, status = os.waitpid(pid, 0)
        assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    store = Store(url)
    from events.store import migrations

    assert migrations.current_revision(store.engine) == migrations.HEAD
    assert store.create_document(image=b"x", params={}, state_hash="h").event.seq == 1
    store.close()


def test_a_batch_mixing_stored_and_new_events_can_be_refused_whole(store, doc):
    # The new events' hashes were computed as if the stored one applied again in this batch.
    d = doc.document.doc_id
    old = store.append(d, [ev(0)], 1, state_hashes=["a"])
    with pytest.raises(PartlyStored) as err:
        store.append(d, [ev(0), ev(1)], 2, state_hashes=["a", "b"], partial=False)
    assert err.value.stored == {ev(0)["event_id"]: old[0]}
    assert seqs(store, d) == [1, 2]
    # All of them stored already is a plain retry, even with partial=False.
    assert store.append(d, [ev(0)], 1, state_hashes=["x"], partial=False) == old


def test_locked_append_holds_other_writers_off_until_it_ends(store, doc, tmp_path):
    import threading

    d = doc.document.doc_id
    other = Store(store.url)  # another writer, as another process would be
    done = threading.Event()
    try:
        with store.locked(d) as append:
            t = threading.Thread(
                target=lambda: (other.append(d, [ev(9)], None, state_hashes=["z"]), done.set())
            )
            t.start()
            assert not done.wait(0.5), "another writer appended inside the lock"
            assert store.read(d)[-1].seq == 1  # the head cannot move under the lock
            out = append([ev(0)], 1, state_hashes=["a"])
        t.join(30)
        assert done.is_set()
        assert out[0].seq == 2 and seqs(store, d) == [1, 2, 3]
        # A block that raises stores nothing.
        with pytest.raises(RuntimeError), store.locked(d) as append:
            append([ev(1)], 3, state_hashes=["b"])
            raise RuntimeError("the engine failed")
        assert seqs(store, d) == [1, 2, 3]
    finally:
        other.close()


def test_every_write_path_chains_each_event_to_the_one_before(store, doc, new_url):
    """Fast appends (with and without an expected head), the careful path after a conflict or a
    retried duplicate, a locked append and an import all store the chain ``verify`` recomputes."""
    from events.replay import check_chain
    from events.store.chain import GENESIS

    d = doc.document.doc_id
    store.append(d, [ev(0), ev(1)], 1, state_hashes=["a", "b"])
    store.append(d, [ev(2)], None, state_hashes=["c"])
    with pytest.raises(SeqConflict):
        store.append(d, [ev(3)], 1, state_hashes=["d"])
    store.append(d, [ev(2), ev(3)], None, state_hashes=["c", "d"])  # careful: 2 is stored
    with store.locked(d) as append:
        append([ev(4)], 5, state_hashes=["e"])
    prev = GENESIS
    stored = store.read(d)
    assert [e.seq for e in stored] == [1, 2, 3, 4, 5, 6]
    for e in stored:
        prev = check_chain(e, prev)
    assert len({e.chain_hash for e in stored}) == 6
    bundle = store.export_document(d)
    assert [e["chain_hash"] for e in bundle["events"]] == [e.chain_hash for e in stored]
    # the same log imported elsewhere keeps its chain; an altered one is refused
    with Store(new_url("other")) as other:
        bundle["events"][3]["author"] = "mallory"
        with pytest.raises(StoreError, match="line 4: chain hash"):
            other.import_document(bundle)
        assert other.list_documents() == []
        bundle["events"][3]["author"] = stored[3].author
        other.import_document(bundle)
        assert [e.chain_hash for e in other.read(d)] == [e.chain_hash for e in stored]
