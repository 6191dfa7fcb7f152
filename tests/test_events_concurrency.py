"""Two processes appending to one document with optimistic concurrency (expected_seq) lose
nothing and duplicate nothing, including when they retry events they already stored. Runs on
PostgreSQL too when ``BRUSHGRAPH_TEST_POSTGRES`` names a server (see test_events_store.py)."""

import json
import os
import uuid

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from events.store import SeqConflict, Store
from tests.backends import BACKENDS


@pytest.fixture(params=BACKENDS)
def url(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'conc.db'}"
        return
    server = make_url(os.environ["BRUSHGRAPH_TEST_POSTGRES"])
    db = f"bgtest_{uuid.uuid4().hex[:12]}"
    admin = create_engine(server, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f"CREATE DATABASE {db}"))
    yield server.set(database=db).render_as_string(hide_password=False)
    with admin.connect() as conn:
        conn.execute(text(f"DROP DATABASE IF EXISTS {db} WITH (FORCE)"))
    admin.dispose()


PER_WRITER = 150


def event(writer: int, i: int) -> dict:
    return {
        "type": "plot.progress",
        "payload": {"job_id": f"w{writer}", "line": i, "stroke": writer},
        "event_id": str(uuid.uuid5(uuid.NAMESPACE_OID, f"conc/{writer}/{i}")),
    }


def _writer(url: str, doc_id: str, writer: int, out_fd: int, go_fd: int) -> None:
    store = Store(url, migrate=False)
    head = store.head(doc_id)
    os.read(go_fd, 1)  # start together, so the two really interleave
    conflicts = retries = 0
    i = 0
    while i < PER_WRITER:
        n = 1 + (i + writer) % 3  # batches of 1..3
        batch = [event(writer, j) for j in range(i, min(i + n, PER_WRITER))]
        try:
            stored = store.append(doc_id, batch, head, state_hashes=["h"] * len(batch))
        except SeqConflict as err:
            conflicts += 1
            head = err.head  # build on what is there now, then try again
            continue
        head = max(head, stored[-1].seq)
        if i % 10 == 0:
            # Resend a batch already stored, with a stale head: it must come back as stored.
            again = store.append(doc_id, batch, 1, state_hashes=["h"] * len(batch))
            assert again == stored
            retries += 1
        i += len(batch)
    os.write(out_fd, json.dumps({"conflicts": conflicts, "retries": retries}).encode())


def test_two_processes_lose_nothing_and_duplicate_nothing(url):
    store = Store(url)
    doc_id = store.create_document(image=b"img", params={}, state_hash="h").document.doc_id
    store.close()

    children = []
    go_r, go_w = os.pipe()
    for writer in (1, 2):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                os.close(r)
                _writer(url, doc_id, writer, w, go_r)
                code = 0
            finally:
                os._exit(code)
        os.close(w)
        children.append((pid, r))
    os.write(go_w, b"go")
    os.close(go_w)
    stats = []
    for pid, r in children:
        data = b""
        while chunk := os.read(r, 4096):
            data += chunk
        os.close(r)
        _, status = os.waitpid(pid, 0)
        assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, "a writer failed"
        stats.append(json.loads(data))

    store = Store(url, migrate=False)
    stored = store.read(doc_id)
    assert [e.seq for e in stored] == list(range(1, 2 * PER_WRITER + 2))
    ids = [e.event_id for e in stored[1:]]
    assert len(set(ids)) == len(ids) == 2 * PER_WRITER
    for writer in (1, 2):
        mine = [e.payload["line"] for e in stored if e.payload.get("job_id") == f"w{writer}"]
        assert mine == list(range(PER_WRITER))  # each writer's events, all there, in its order
    assert store.head(doc_id) == 2 * PER_WRITER + 1
    assert all(s["retries"] > 0 for s in stats)
    print("conflicts and retries per writer:", stats)
    store.close()
