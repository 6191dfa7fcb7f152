"""Migrations: a database made with the first schema upgrades with its data intact, and the
models are exactly what the migrations build."""

import sqlite3

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory

from events.store import Store, make_engine, migrations
from events.store.tables import Model


def test_head_constant_is_the_newest_revision():
    script = ScriptDirectory(str(migrations.SCRIPT_LOCATION))
    assert script.get_heads() == [migrations.HEAD]
    revs = [r.revision for r in script.walk_revisions()]
    assert revs[-1] == "0001" and len(revs) == len(set(revs))


def test_models_match_the_migrated_schema(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'm.db'}")
    migrations.upgrade(engine)
    with engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Model.metadata)
    assert diff == []
    engine.dispose()


def test_upgrade_from_the_first_schema_keeps_the_data(tmp_path):
    path = tmp_path / "old.db"
    engine = make_engine(f"sqlite:///{path}")
    migrations.upgrade(engine, "0001")
    assert migrations.current_revision(engine) == "0001"
    engine.dispose()
    # Write a document the way a schema-1 build did, with plain SQL.
    raw = sqlite3.connect(path)
    assert "snapshots" not in {r[0] for r in raw.execute("SELECT name FROM sqlite_master")}
    raw.execute(
        "INSERT INTO images VALUES ('%s', 'image/png', 3, x'010203', '2026-01-01T00:00:00Z')"
        % ("ab" * 32)
    )
    raw.execute(
        "INSERT INTO documents VALUES ('6d3f1c3e-0000-4000-8000-000000000001', 'old', ?, "
        "'{}', 3, ?, ?, '2026-01-01T00:00:00Z')",
        ("ab" * 32, "e" * 64, "v" * 64),
    )
    rows = [
        (
            1,
            "00000000-0000-4000-8000-000000000001",
            "document.created",
            '{"image_sha256":"%s","params":{},"title":"old"}' % ("ab" * 32),
        ),
        (2, "00000000-0000-4000-8000-000000000002", "threshold.set", '{"lambda":0.5}'),
        (3, "00000000-0000-4000-8000-000000000003", "undo", "{}"),
    ]
    for seq, eid, typ, payload in rows:
        raw.execute(
            "INSERT INTO events VALUES ('6d3f1c3e-0000-4000-8000-000000000001', ?, ?, ?, 1, ?, "
            "'old-author', '2026-01-01T00:00:00Z', ?)",
            (seq, eid, typ, payload, f"hash{seq}"),
        )
    raw.commit()
    raw.close()

    store = Store(f"sqlite:///{path}")  # opening upgrades to head
    assert migrations.current_revision(store.engine) == migrations.HEAD
    doc_id = "6d3f1c3e-0000-4000-8000-000000000001"
    events = store.read(doc_id)
    assert [(e.seq, e.event_id, e.type) for e in events] == [(s, i, t) for s, i, t, _ in rows]
    assert events[1].payload == {"lambda": 0.5} and events[2].author == "old-author"
    assert store.get_document(doc_id).title == "old"
    # The upgraded database works: appends continue gapless, and the new table is usable.
    new = store.append(
        doc_id,
        [{"type": "redo", "payload": {}, "event_id": "00000000-0000-4000-8000-000000000004"}],
        3,
        state_hashes=["hash4"],
    )
    assert new[0].seq == 4
    assert store.put_snapshot(doc_id, 4, "fmt", "hash4", b"snapshot bytes")
    assert store.nearest_snapshot(doc_id, 4, "fmt").data == b"snapshot bytes"
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
        assert conn.exec_driver_sql("PRAGMA foreign_key_check").all() == []
    store.close()


def test_upgrade_chains_an_existing_log_as_the_store_would_have(tmp_path, new_url):
    """A log written before events were chained (revision 0004) gets, on upgrade, exactly the
    chain hashes the store writes today, so it verifies; an edit afterwards is caught. On
    SQLite and, with BRUSHGRAPH_TEST_POSTGRES, on PostgreSQL."""
    from sqlalchemy import text

    from events.live_document import LiveDocument
    from events.replay import ChainMismatch, verify
    from tests.events_support import IMAGE, eid, lam_event

    new = Store(f"sqlite:///{tmp_path / 'new.db'}")
    live, _ = LiveDocument.create(new, IMAGE, snapshot_every=0)
    for i in range(5):
        live.submit([lam_event(i, 0.1 * (i + 1))])
    live.submit([{"type": "undo", "payload": {}, "event_id": eid("u")}])
    want = [e.chain_hash for e in new.read(live.doc_id)]
    with new.engine.connect() as conn:
        tables = {
            t: [dict(r._mapping) for r in conn.execute(text(f"SELECT * FROM {t}"))]
            for t in ("images", "documents", "document_bases", "events")
        }
    new.close()

    url = new_url("old")
    engine = make_engine(url)
    migrations.upgrade(engine, "0004")
    with engine.begin() as conn:
        for table, rows in tables.items():
            cols = [c for c in rows[0] if c != "chain_hash"]
            conn.execute(
                text(
                    f"INSERT INTO {table} ({', '.join(cols)}) "
                    f"VALUES ({', '.join(':' + c for c in cols)})"
                ),
                [{c: r[c] for c in cols} for r in rows],
            )
    engine.dispose()

    old = Store(url)
    try:
        assert migrations.current_revision(old.engine) == migrations.HEAD
        assert [e.chain_hash for e in old.read(live.doc_id)] == want
        assert verify(old, live.doc_id).head_chain == want[-1]
        with old.engine.begin() as conn:
            conn.execute(text("UPDATE events SET author = 'x' WHERE seq = 3"))
        with pytest.raises(ChainMismatch) as err:
            verify(old, live.doc_id)
        assert err.value.seq == 3
    finally:
        old.close()
