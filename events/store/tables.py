"""The event store's tables: SQLAlchemy 2 models, the schema of record (kept equal to
``events/store/migrations`` by a test).

images (content-addressed), documents (with their head seq and token hashes), events (the
log: unique ``(doc_id, seq)`` and ``event_id``), snapshots (a State after a seq, a cache) and
document_bases (the Base each document was made on, so replay never recomputes it).
"""

from __future__ import annotations

from sqlalchemy import (
    CheckConstraint,
    ForeignKey,
    ForeignKeyConstraint,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

# Constraint names fixed so migrations can refer to them on every dialect.
NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Model(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class ImageRow(Model):
    """An uploaded image, stored once per content (sha256 of the bytes)."""

    __tablename__ = "images"
    sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    media_type: Mapped[str] = mapped_column(String(100))
    size: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[str] = mapped_column(String(32))


class DocumentRow(Model):
    """A document: its image, prepare params, head seq (the optimistic-concurrency token)."""

    __tablename__ = "documents"
    doc_id: Mapped[str] = mapped_column(String(36), primary_key=True)
    title: Mapped[str] = mapped_column(Text)
    image_sha256: Mapped[str] = mapped_column(ForeignKey("images.sha256"))
    params: Mapped[str] = mapped_column(Text)
    head_seq: Mapped[int] = mapped_column(Integer)
    edit_token_hash: Mapped[str] = mapped_column(String(64))
    view_token_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[str] = mapped_column(String(32))
    __table_args__ = (CheckConstraint("head_seq >= 0", name="head_seq_nonneg"),)


class EventRow(Model):
    """One event. ``created_at`` is informational only; ``apply`` never reads it. ``chain_hash``
    links it to the one before (:mod:`events.store.chain`): the log is tamper-evident."""

    __tablename__ = "events"
    doc_id: Mapped[str] = mapped_column(ForeignKey("documents.doc_id"), primary_key=True)
    seq: Mapped[int] = mapped_column(Integer, primary_key=True)
    event_id: Mapped[str] = mapped_column(String(36), unique=True)
    type: Mapped[str] = mapped_column(String(64))
    schema_version: Mapped[int] = mapped_column(Integer)
    payload: Mapped[str] = mapped_column(Text)
    author: Mapped[str] = mapped_column(String(200))
    created_at: Mapped[str] = mapped_column(String(32))
    state_hash: Mapped[str] = mapped_column(String(128))
    #: events.store.chain.chain_hash of this event after the document's previous one.
    chain_hash: Mapped[str] = mapped_column(String(64), server_default="")
    __table_args__ = (CheckConstraint("seq >= 1", name="seq_positive"),)


class DocumentBaseRow(Model):
    """The Base a document was made on (``engine.core.base_to_bytes``), kept with it so its
    log replays to the same hashes after the edge detector or the image libraries change."""

    __tablename__ = "document_bases"
    doc_id: Mapped[str] = mapped_column(ForeignKey("documents.doc_id"), primary_key=True)
    base_id: Mapped[str] = mapped_column(String(64))
    engine_version: Mapped[str] = mapped_column(String(32))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[str] = mapped_column(String(32))


class SnapshotRow(Model):
    """The State after event ``seq``, serialized by the engine (``format`` names the encoder)."""

    __tablename__ = "snapshots"
    doc_id: Mapped[str] = mapped_column(String(36), primary_key=True)
    seq: Mapped[int] = mapped_column(Integer, primary_key=True)
    format: Mapped[str] = mapped_column(String(64))
    state_hash: Mapped[str] = mapped_column(String(128))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[str] = mapped_column(String(32))
    __table_args__ = (
        ForeignKeyConstraint(
            ["doc_id", "seq"],
            ["events.doc_id", "events.seq"],
            name="fk_snapshots_event",
        ),
    )


images = ImageRow.__table__
documents = DocumentRow.__table__
events = EventRow.__table__
snapshots = SnapshotRow.__table__
document_bases = DocumentBaseRow.__table__
