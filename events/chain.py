"""The hash chain that makes the log tamper-evident.

Each stored event carries ``chain_hash = sha256(prev + "\\n" + envelope + "\\n" + payload)``
(hex), where ``prev`` is the chain hash of the document's previous event (the empty string
before seq 1), ``envelope`` the canonical JSON of the event's other stored fields (doc id, seq,
event id, type, schema version, author, created_at, state hash) and ``payload`` its canonical
JSON. Changing, dropping or reordering any stored event changes its chain hash and every one
after it, so a log edited in the database fails ``verify`` even where the drawing's state hash
comes out the same (a merge radius changed within what the stroke covers, an author or a time
rewritten). The head's chain hash pins the whole log: a copy of it kept elsewhere also catches
a rewrite that recomputed the chain.
"""

from __future__ import annotations

import hashlib

from events.schema import canonical_json

#: The ``prev`` of a document's first event.
GENESIS = ""


def chain_hash(
    prev: str,
    *,
    doc_id: str,
    seq: int,
    event_id: str,
    type: str,  # noqa: A002 (the envelope's own field name)
    schema_version: int,
    payload_json: str,
    author: str,
    created_at: str,
    state_hash: str,
) -> str:
    """The chain hash of one event (64 hex digits); ``payload_json`` is
    ``events.schema.canonical_json(payload)``, the text the store keeps."""
    envelope = canonical_json(
        {
            "author": author,
            "created_at": created_at,
            "doc_id": doc_id,
            "event_id": event_id,
            "schema_version": schema_version,
            "seq": seq,
            "state_hash": state_hash,
            "type": type,
        }
    )
    text = f"{prev}\n{envelope}\n{payload_json}"
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def chain_of_rows(prev: str, rows: list[dict]) -> str:
    """Fill ``chain_hash`` into event rows (the store's column dicts, ``payload`` as canonical
    JSON text, consecutive seqs) following ``prev``; returns the last one's."""
    for row in rows:
        prev = row["chain_hash"] = chain_hash(
            prev,
            doc_id=row["doc_id"],
            seq=row["seq"],
            event_id=row["event_id"],
            type=row["type"],
            schema_version=row["schema_version"],
            payload_json=row["payload"],
            author=row["author"],
            created_at=row["created_at"],
            state_hash=row["state_hash"],
        )
    return prev
