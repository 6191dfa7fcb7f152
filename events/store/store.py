"""The event store: documents, content-addressed images, the event log and snapshots.

A :class:`Store` is a facade over its parts, each over one :class:`~events.store.database.Database`:
the documents, images, tokens and the portable export and import are here, the event log is
:class:`~events.store.log.EventLog` (``store.log``), the Bases and State snapshots
:class:`~events.store.snapshots.Snapshots` (``store.snapshots``).

It works on the tables of :mod:`events.store.tables`, whose writes are SQLAlchemy Core
statements (the ORM's unit of work costs several times the fsync we pay per durable append).
The same code runs on SQLite and PostgreSQL; the only dialect-specific parts are
:func:`events.store.engine.make_engine`'s SQLite set-up and :meth:`Store.locked`. Errors:
:mod:`events.store.errors`; the portable file: :mod:`events.store.bundle`.

Guarantees of :meth:`Store.append`:

- atomic: a batch is stored whole or not at all;
- ordered: seqs are assigned here, ``(doc_id, seq)`` is unique and gapless from 1;
- optimistic: with ``expected_seq`` the batch is stored only if the document's head is exactly that
  (else :class:`SeqConflict` carrying the head), by a compare-and-set on ``documents.head_seq``;
- idempotent: an ``event_id`` already stored with the same type, version and payload returns the
  stored event; with anything else it is an :class:`EventIdConflict`;
- validated: every event passes :mod:`events.schema` before anything is written.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import json
import secrets
import uuid
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from sqlalchemy import (
    insert,
    select,
    update,
)
from sqlalchemy.engine import Connection

from events.schema import (
    canonical_json,
    validate_event,
    validate_payload,
)
from events.store.bundle_check import check_bundle
from events.store.chain import GENESIS, chain_of_rows
from events.store.database import Database, utc_now
from events.store.errors import (
    DocumentNotFound,
    StoreError,
)
from events.store.log import EventLog
from events.store.records import (
    DOC_COLUMNS,
    Access,
    CreatedDocument,
    Document,
    Row,
    StoredBase,
    StoredEvent,
    document_of_row,
    event_of_row,
)
from events.store.snapshots import Snapshots, put_base
from events.store.tables import (
    document_bases,
    documents,
    events,
    images,
)


def _token_hash(token: str) -> str:
    # Tokens are 256-bit random strings, so a plain sha256 is enough (no password stretching).
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def _forward(part: str, method: Callable) -> Callable:
    """A :class:`Store` method that calls ``method`` (by name) on the store's ``part``, with
    its signature and docstring."""
    name = method.__name__

    @functools.wraps(method)
    def forward(self, *args, **kwargs):
        return getattr(getattr(self, part), name)(*args, **kwargs)

    return forward


class Store:
    """The event store on one database URL. Thread-safe (a connection per operation).

    ``migrate=True`` (default) brings the schema to the newest migration on open.
    """

    def __init__(self, url: str, **options):
        """``options``: ``sqlite_synchronous``, ``busy_timeout_ms``, ``migrate`` and ``echo``,
        as :class:`~events.store.database.Database` takes them."""
        self.url = url
        self.db = Database(url, **options)
        self.engine = self.db.engine
        #: The event log (append, read), and the Bases and snapshots kept beside it.
        self.log = EventLog(self.db)
        self.snapshots = Snapshots(self.db)

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- images

    def put_image(self, data: bytes, media_type: str = "application/octet-stream") -> str:
        """Store ``data`` once; returns its sha256 (hex)."""
        sha = hashlib.sha256(data).hexdigest()

        def tx(conn: Connection) -> str:
            self._put_image(conn, sha, data, media_type)
            return sha

        return self.db.retrying(tx)

    def _put_image(self, conn: Connection, sha: str, data: bytes, media_type: str) -> None:
        found = conn.execute(select(images.c.sha256).where(images.c.sha256 == sha)).first()
        if found is None:
            conn.execute(
                insert(images).values(
                    sha256=sha,
                    media_type=media_type,
                    size=len(data),
                    data=data,
                    created_at=utc_now(),
                )
            )

    def get_image(self, sha256: str) -> tuple[bytes, str]:
        """The image bytes and media type; :class:`StoreError` if absent."""
        with self.db.read() as conn:
            row = conn.execute(
                select(images.c.data, images.c.media_type).where(images.c.sha256 == sha256)
            ).first()
        if row is None:
            raise StoreError(f"no image {sha256}")
        return bytes(row.data), row.media_type

    # -- documents

    def create_document(
        self,
        *,
        image: bytes,
        params: Mapping[str, Any],
        title: str = "",
        state_hash: str,
        media_type: str = "application/octet-stream",
        author: str = "",
        event_id: str | None = None,
        doc_id: str | None = None,
        base: StoredBase | None = None,
        preset: str | None = None,
    ) -> CreatedDocument:
        """Store the image, the document, its Base (when given) and its ``document.created``
        event (seq 1) in one transaction. ``state_hash`` is the hash of the initial State (the
        caller computed it from the prepared Base). ``preset``: the drawing its views default
        to, kept in the event's payload (a view choice: no State depends on it). Returns the
        document and its two tokens, which are stored hashed only.
        """
        sha = hashlib.sha256(image).hexdigest()
        doc_id = str(uuid.UUID(doc_id)) if doc_id else str(uuid.uuid4())
        created_payload = {"image_sha256": sha, "params": dict(params), "title": title}
        if preset is not None:
            created_payload["preset"] = preset
        payload = validate_payload("document.created", created_payload)
        created = validate_event(
            {"type": "document.created", "payload": payload, "author": author},
            default_event_id=event_id
            or str(uuid.uuid5(uuid.NAMESPACE_URL, f"brushgraph:{doc_id}")),
        )
        edit_token, view_token = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        now = utc_now()

        def tx(conn: Connection) -> StoredEvent:
            self._put_image(conn, sha, image, media_type)
            conn.execute(
                insert(documents).values(
                    doc_id=doc_id,
                    title=payload["title"],
                    image_sha256=sha,
                    params=canonical_json(payload["params"]),
                    head_seq=0,
                    edit_token_hash=_token_hash(edit_token),
                    view_token_hash=_token_hash(view_token),
                    created_at=now,
                )
            )
            stored = self.log.append_in(conn, doc_id, [created], 0, [state_hash], now)[0]
            if base is not None:
                put_base(conn, doc_id, base)
            return stored

        stored = self.db.retrying(tx)
        document = Document(doc_id, payload["title"], sha, payload["params"], 1, now)
        return CreatedDocument(document, edit_token, view_token, stored)

    def get_document(self, doc_id: str) -> Document:
        with self.db.read() as conn:
            row = conn.execute(select(*DOC_COLUMNS).where(documents.c.doc_id == doc_id)).first()
        if row is None:
            raise DocumentNotFound(doc_id)
        return document_of_row(row)

    def list_documents(self) -> list[Document]:
        """All documents, oldest first."""
        with self.db.read() as conn:
            rows = conn.execute(
                select(*DOC_COLUMNS).order_by(documents.c.created_at, documents.c.doc_id)
            ).all()
        return [document_of_row(r) for r in rows]

    def head(self, doc_id: str) -> int:
        """The seq of the document's last event."""
        with self.db.read() as conn:
            head = conn.execute(
                select(documents.c.head_seq).where(documents.c.doc_id == doc_id)
            ).scalar()
        if head is None:
            raise DocumentNotFound(doc_id)
        return head

    def heads(self, doc_ids: Sequence[str]) -> dict[str, int]:
        """The head seq of each of ``doc_ids`` that exists, in one query (a hub's poll)."""
        if not doc_ids:
            return {}
        with self.db.read() as conn:
            rows = conn.execute(
                select(documents.c.doc_id, documents.c.head_seq).where(
                    documents.c.doc_id.in_(list(doc_ids))
                )
            ).all()
        return {d: h for d, h in rows}

    def check_token(self, doc_id: str, token: str) -> Access | None:
        """``"edit"``, ``"view"`` or ``None`` (unknown token or document); constant-time compare."""
        with self.db.read() as conn:
            row = conn.execute(
                select(documents.c.edit_token_hash, documents.c.view_token_hash).where(
                    documents.c.doc_id == doc_id
                )
            ).first()
        if row is None or not isinstance(token, str):
            return None
        digest = _token_hash(token)
        if hmac.compare_digest(digest, row.edit_token_hash):
            return "edit"
        if hmac.compare_digest(digest, row.view_token_hash):
            return "view"
        return None

    def reset_tokens(self, doc_id: str) -> tuple[str, str]:
        """New edit and view tokens (the old ones stop working); for imports and lost tokens."""
        edit_token, view_token = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        with self.db.write() as conn:
            res = conn.execute(
                update(documents)
                .where(documents.c.doc_id == doc_id)
                .values(
                    edit_token_hash=_token_hash(edit_token), view_token_hash=_token_hash(view_token)
                )
            )
            if res.rowcount == 0:
                raise DocumentNotFound(doc_id)
        return edit_token, view_token

    # -- events (:class:`~events.store.log.EventLog`)

    append = _forward("log", EventLog.append)
    locked = _forward("log", EventLog.locked)
    read = _forward("log", EventLog.read)
    get_event = _forward("log", EventLog.get_event)
    event_count = _forward("log", EventLog.count)

    # -- the Bases and snapshots (:class:`~events.store.snapshots.Snapshots`)

    put_document_base = _forward("snapshots", Snapshots.put_document_base)
    get_document_base = _forward("snapshots", Snapshots.get_document_base)
    put_snapshot = _forward("snapshots", Snapshots.put_snapshot)
    nearest_snapshot = _forward("snapshots", Snapshots.nearest_snapshot)
    snapshot_seqs = _forward("snapshots", Snapshots.snapshot_seqs)
    delete_snapshots = _forward("snapshots", Snapshots.delete_snapshots)

    # -- export / import (the log as one portable bundle)

    def export_document(self, doc_id: str) -> dict[str, Any]:
        """The document, its image, its kept Base (or None) and its whole log as plain data (no
        tokens, no snapshots)."""
        with self.db.read() as conn:
            doc = conn.execute(select(*DOC_COLUMNS).where(documents.c.doc_id == doc_id)).first()
            if doc is None:
                raise DocumentNotFound(doc_id)
            img = conn.execute(select(images).where(images.c.sha256 == doc.image_sha256)).one()
            rows = conn.execute(
                select(events).where(events.c.doc_id == doc_id).order_by(events.c.seq)
            ).all()
            kept = conn.execute(
                select(document_bases).where(document_bases.c.doc_id == doc_id)
            ).first()
        base = None
        if kept is not None:
            base = {
                "base_id": kept.base_id,
                "engine_version": kept.engine_version,
                "data": bytes(kept.data),
            }
        return {
            "base": base,
            "document": {
                "doc_id": doc.doc_id,
                "title": doc.title,
                "image_sha256": doc.image_sha256,
                "params": json.loads(doc.params),
                "created_at": doc.created_at,
            },
            "image": {"media_type": img.media_type, "data": bytes(img.data)},
            "events": [
                {**(e := event_of_row(r)).to_dict(), "chain_hash": e.chain_hash} for r in rows
            ],
        }

    def import_document(self, bundle: Mapping[str, Any]) -> CreatedDocument:
        """Insert an exported document as it was (same doc id, seqs, event ids, hashes, times),
        checked as :func:`events.store.bundle_check.check_bundle` does (its metadata exactly as
        creation validates it, every event); the caller verifies the hashes by replay before
        calling this. Fresh tokens are issued. Nothing is stored if anything is wrong."""
        bundle = check_bundle(bundle)
        doc, data = bundle["document"], bundle["image"]["data"]
        sha = doc["image_sha256"]
        rows = [{**ev, "payload": canonical_json(ev["payload"])} for ev in bundle["events"]]
        chain_of_rows(GENESIS, rows)  # check_bundle refused a file whose chain disagrees
        edit_token, view_token = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        with self.db.write() as conn:
            if conn.execute(
                select(documents.c.doc_id).where(documents.c.doc_id == doc["doc_id"])
            ).first():
                raise StoreError(f"document {doc['doc_id']} already exists in this database")
            taken = conn.execute(
                select(events.c.event_id).where(
                    events.c.event_id.in_([r["event_id"] for r in rows])
                )
            ).first()
            if taken:
                raise StoreError(f"event_id {taken.event_id} already exists in this database")
            self._put_image(conn, sha, data, bundle["image"]["media_type"])
            conn.execute(
                insert(documents).values(
                    doc_id=doc["doc_id"],
                    title=doc["title"],
                    image_sha256=sha,
                    params=canonical_json(doc["params"]),
                    head_seq=len(rows),
                    edit_token_hash=_token_hash(edit_token),
                    view_token_hash=_token_hash(view_token),
                    created_at=doc["created_at"],
                )
            )
            conn.execute(insert(events), rows)
            if bundle["base"] is not None:
                put_base(conn, doc["doc_id"], StoredBase(**bundle["base"]))
        document = self.get_document(doc["doc_id"])
        return CreatedDocument(document, edit_token, view_token, event_of_row(Row(rows[0])))
