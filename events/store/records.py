"""The values the store returns (events, documents, snapshots, Bases) and how rows of its
tables become them."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Literal

from events.store.tables import documents


@dataclass(frozen=True, slots=True)
class StoredEvent:
    doc_id: str
    seq: int
    event_id: str
    type: str
    schema_version: int
    payload: dict[str, Any]
    author: str
    created_at: str
    state_hash: str
    #: :func:`events.store.chain.chain_hash` of this event after the previous one.
    chain_hash: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The event as clients see it (without its chain hash, which only the log needs)."""
        return {
            "doc_id": self.doc_id,
            "seq": self.seq,
            "event_id": self.event_id,
            "type": self.type,
            "schema_version": self.schema_version,
            "payload": self.payload,
            "author": self.author,
            "created_at": self.created_at,
            "state_hash": self.state_hash,
        }


@dataclass(frozen=True, slots=True)
class Document:
    doc_id: str
    title: str
    image_sha256: str
    params: dict[str, Any]
    head_seq: int
    created_at: str


@dataclass(frozen=True, slots=True)
class CreatedDocument:
    """What :meth:`Store.create_document` returns. The tokens are shown once: only hashes stay."""

    document: Document
    edit_token: str
    view_token: str
    event: StoredEvent


@dataclass(frozen=True, slots=True)
class Snapshot:
    doc_id: str
    seq: int
    format: str
    state_hash: str
    data: bytes


@dataclass(frozen=True, slots=True)
class StoredBase:
    """The Base a document was made on, as ``engine.core.base_to_bytes`` wrote it."""

    base_id: str
    engine_version: str
    data: bytes


Access = Literal["edit", "view"]


def event_of_row(row) -> StoredEvent:
    """A row of ``events`` (or a :class:`Row` of a new one) as a StoredEvent."""
    return StoredEvent(
        doc_id=row.doc_id,
        seq=row.seq,
        event_id=row.event_id,
        type=row.type,
        schema_version=row.schema_version,
        payload=json.loads(row.payload),
        author=row.author,
        created_at=row.created_at,
        state_hash=row.state_hash,
        chain_hash=row.chain_hash,
    )


_loads = json.loads


def events_of_rows(rows) -> list[StoredEvent]:
    """Rows of ``select(events)`` (columns in table order) as StoredEvents; positional unpacking
    is several times faster than attribute access on SQLAlchemy rows, and replay reads many."""
    return [
        StoredEvent(d, seq, eid, typ, ver, _loads(payload), author, created, h, chain)
        for d, seq, eid, typ, ver, payload, author, created, h, chain in rows
    ]


def event_of_new_row(row: dict, payload: dict) -> StoredEvent:
    """A row just inserted (:func:`events.store.statements.new_event_rows`, one key per field)
    as a StoredEvent, with its payload as parsed already rather than parsed again."""
    return StoredEvent(**{**row, "payload": payload})


def document_of_row(row) -> Document:
    return Document(
        doc_id=row.doc_id,
        title=row.title,
        image_sha256=row.image_sha256,
        params=json.loads(row.params),
        head_seq=row.head_seq,
        created_at=row.created_at,
    )


DOC_COLUMNS = (
    documents.c.doc_id,
    documents.c.title,
    documents.c.image_sha256,
    documents.c.params,
    documents.c.head_seq,
    documents.c.created_at,
)


class Row:
    """A dict seen through attributes, so freshly inserted rows read like fetched ones."""

    __slots__ = ("_d",)

    def __init__(self, d: dict):
        self._d = d

    def __getattr__(self, name: str):
        return self._d[name]
