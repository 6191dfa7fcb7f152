"""Crash safety: a child process appending batches is SIGKILLed at random moments, 20 times, on
one database. Afterwards SQLite's integrity check passes, every acknowledged event is there, no
batch is partial, and the seqs are gapless (the log is exactly the batches, in order)."""

import os
import random
import select
import signal
import time
import uuid

from events.store import Store

RUNS = 20


def batch(run: int, k: int) -> list[dict]:
    """Batch ``k`` of child ``run``: 1..4 events, all derived from (run, k)."""
    return [
        {
            "type": "plot.progress",
            "payload": {"job_id": f"run{run}", "line": k, "stroke": i},
            "event_id": str(uuid.uuid5(uuid.NAMESPACE_OID, f"crash/{run}/{k}/{i}")),
        }
        for i in range(1 + k % 4)
    ]


def hashes(run: int, k: int) -> list[str]:
    return [f"h{run}.{k}.{i}" for i in range(1 + k % 4)]


def _child(url: str, doc_id: str, run: int, ack_fd: int) -> None:
    # A fresh Store in the child: nothing of the parent's connections is used after fork.
    store = Store(url, migrate=False)
    head = store.head(doc_id)
    k = 0
    while True:
        stored = store.append(doc_id, batch(run, k), head, state_hashes=hashes(run, k))
        head = stored[-1].seq
        os.write(ack_fd, f"{k}\n".encode())  # acknowledged only after append returned
        k += 1


def _run_child_and_kill(url: str, doc_id: str, run: int, rng: random.Random) -> int:
    """Fork a writer, SIGKILL it at a random moment; returns how many batches it acknowledged."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:
        try:
            os.close(read_fd)
            _child(url, doc_id, run, write_fd)
        finally:
            os._exit(1)
    os.close(write_fd)
    buf = b""
    # Wait for the first acknowledgement, so the kill lands inside the append loop.
    ready, _, _ = select.select([read_fd], [], [], 30)
    assert ready, "child never acknowledged an append"
    time.sleep(rng.uniform(0.0, 0.04))
    os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    while chunk := os.read(read_fd, 65536):
        buf += chunk
    os.close(read_fd)
    acks = [int(x) for x in buf.decode().split()]
    assert acks == list(range(len(acks)))
    return len(acks)


def test_sigkill_during_appends_loses_nothing_acknowledged(tmp_path):
    url = f"sqlite:///{tmp_path / 'crash.db'}"
    store = Store(url)
    created = store.create_document(image=b"img", params={}, state_hash="h0")
    doc_id = created.document.doc_id
    store.close()  # no open connection crosses a fork

    rng = random.Random(20261212)
    expected = [(created.event.event_id, "h0")]
    unacked_commits = 0
    for run in range(RUNS):
        acked = _run_child_and_kill(url, doc_id, run, rng)
        assert acked >= 1
        store = Store(url, migrate=False)
        stored = store.read(doc_id)
        store.close()
        # Everything acknowledged is there, in order, exactly once.
        for k in range(acked):
            for e, h in zip(batch(run, k), hashes(run, k), strict=True):
                expected.append((e["event_id"], h))
        got = [(e.event_id, e.state_hash) for e in stored]
        assert got[: len(expected)] == expected
        # Beyond that, at most the one batch that committed before its ack was written — whole.
        extra = got[len(expected) :]
        if extra:
            ids = [e["event_id"] for e in batch(run, acked)]
            unacked = list(zip(ids, hashes(run, acked), strict=True))
            assert extra == unacked, "a partial or unexpected batch survived the crash"
            expected.extend(unacked)
            unacked_commits += 1
        assert [e.seq for e in stored] == list(range(1, len(stored) + 1))

    store = Store(url, migrate=False)
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
        assert conn.exec_driver_sql("PRAGMA foreign_key_check").all() == []
    stored = store.read(doc_id)
    assert [(e.event_id, e.state_hash) for e in stored] == expected
    assert store.head(doc_id) == len(stored) == store.event_count(doc_id)
    # Every stored payload is whole and valid JSON of its schema.
    for e in stored[1:]:
        assert set(e.payload) == {"job_id", "line", "stroke"}
    store.close()
    print(f"{RUNS} kills, {len(stored)} events, {unacked_commits} committed-but-unacked batches")
