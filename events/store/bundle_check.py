"""The checks an imported document passes before anything of it is replayed or stored: its
metadata exactly as :meth:`events.store.Store.create_document` validates it, every event as
:mod:`events.schema` does, and its Base's arrays by kind, shape and range (the engine's compiled
kernels index with them and trust them). Every failure is a :class:`StoreError` naming the
field; nothing here writes."""

from __future__ import annotations

import hashlib
import io
import json
import re
import uuid
import zipfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from events.schema import EventValidationError, canonical_json, validate_event, validate_payload
from events.store.chain import GENESIS, chain_hash
from events.store.errors import StoreError

#: What ``Store`` writes as a time (``_now``): ISO 8601, UTC or an offset, ≤ 32 characters.
TIMESTAMP = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d{1,6})?(Z|[+-]\d{2}:\d{2})$")
MAX_MEDIA_TYPE = 100
MAX_STATE_HASH = 128
MAX_BASE_SIDE = 8192  # PrepareParams.max_side's upper bound
#: The most a Base's arrays may inflate to, together (a 8192-px Base is about 1 GB).
BASE_ARRAYS_LIMIT = 2 << 30
_EVENT_FIELDS = ("seq", "event_id", "type", "schema_version", "payload", "author")
_EVENT_KEYS = {*_EVENT_FIELDS, "doc_id", "created_at", "state_hash", "chain_hash"}


def check_doc_id(doc_id: Any) -> str:
    """A document id as creation makes them: a lower-case hyphenated UUID string."""
    try:
        if isinstance(doc_id, str) and str(uuid.UUID(doc_id)) == doc_id:
            return doc_id
    except ValueError:
        pass
    shown = repr(doc_id)[:60]
    raise StoreError(f"document.doc_id must be a lower-case UUID like creation makes, got {shown}")


def check_timestamp(value: Any, where: str) -> str:
    if isinstance(value, str) and len(value) <= 32 and TIMESTAMP.match(value):
        return value
    raise StoreError(f"{where}: created_at must be an ISO 8601 time, got {repr(value)[:60]}")


def check_document(doc: Any) -> dict[str, Any]:
    """The document metadata of a bundle, validated as creation validates it."""
    if not isinstance(doc, dict):
        raise StoreError(f"manifest: document must be an object, not {type(doc).__name__}")
    for key in ("doc_id", "title", "image_sha256", "params", "created_at"):
        if key not in doc:
            raise StoreError(f"manifest: document has no {key}")
    doc_id = check_doc_id(doc["doc_id"])
    try:
        payload = validate_payload(
            "document.created",
            {"image_sha256": doc["image_sha256"], "params": doc["params"], "title": doc["title"]},
        )
    except EventValidationError as err:
        raise StoreError(f"manifest: document: {err}") from None
    return {
        "doc_id": doc_id,
        "title": payload["title"],
        "image_sha256": payload["image_sha256"],
        "params": payload["params"],
        "created_at": check_timestamp(doc["created_at"], "manifest: document"),
    }


def check_event(n: int, ev: Any, doc_id: str) -> dict[str, Any]:
    """Line ``n`` of events.jsonl as a stored event's fields (``seq`` must be ``n``)."""
    where = f"events.jsonl line {n}"
    if not isinstance(ev, dict):
        raise StoreError(f"{where}: must be a JSON object, not {type(ev).__name__}")
    missing = [k for k in (*_EVENT_FIELDS, "created_at", "state_hash") if k not in ev]
    if missing:
        raise StoreError(f"{where}: no {', '.join(missing)}")
    unknown = sorted(set(ev) - _EVENT_KEYS)
    if unknown:
        raise StoreError(f"{where}: unknown field {unknown[0]!r}")
    if ev.get("doc_id", doc_id) != doc_id:
        raise StoreError(f"{where}: doc_id {ev['doc_id']!r} is not the document's")
    if type(ev["seq"]) is not int or ev["seq"] != n:
        raise StoreError(f"{where}: seq {ev['seq']!r}, expected {n} (gapless from 1)")
    try:
        v = validate_event({k: ev[k] for k in _EVENT_FIELDS if k != "seq"})
    except EventValidationError as err:
        raise StoreError(f"{where}: {err}") from None
    if (n == 1) != (v.type == "document.created"):
        raise StoreError(f"{where}: document.created must be exactly the first event")
    h = ev["state_hash"]
    if not isinstance(h, str) or not 0 < len(h) <= MAX_STATE_HASH:
        raise StoreError(f"{where}: state_hash must be a string of 1..{MAX_STATE_HASH} chars")
    out = {
        "doc_id": doc_id,
        "seq": n,
        "event_id": v.event_id,
        "type": v.type,
        "schema_version": v.schema_version,
        "payload": v.payload,
        "author": v.author,
        "created_at": check_timestamp(ev["created_at"], where),
        "state_hash": h,
    }
    if "chain_hash" in ev:
        out["chain_hash"] = ev["chain_hash"]
    return out


def check_events(evs: Any, doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every event of the bundle; the first is the document's own ``document.created``."""
    if not isinstance(evs, list) or not evs:
        raise StoreError("the file has no events")
    out = [check_event(n, ev, doc["doc_id"]) for n, ev in enumerate(evs, start=1)]
    seen: dict[str, int] = {}
    for ev in out:
        if ev["event_id"] in seen:
            raise StoreError(
                f"events.jsonl line {ev['seq']}: event_id {ev['event_id']} is also "
                f"line {seen[ev['event_id']]}'s"
            )
        seen[ev["event_id"]] = ev["seq"]
    created = out[0]["payload"]
    for key in ("image_sha256", "params", "title"):
        if created[key] != doc[key]:
            raise StoreError(f"events.jsonl line 1: document.created {key} is not the document's")
    _check_chain(out)
    return out


def _check_chain(evs: list[dict[str, Any]]) -> None:
    """A file's chain hashes, where it carries them (files written before the chain do not),
    must be the ones its events hash to: else the log was altered after export."""
    prev = GENESIS
    for ev in evs:
        prev = chain_hash(prev, ev, canonical_json(ev["payload"]))
        given = ev.get("chain_hash")
        if given is not None and given != prev:
            raise StoreError(
                f"events.jsonl line {ev['seq']}: chain hash {str(given)[:64]!r}, the events "
                f"hash to {prev} (the log was altered)"
            )


# --- the Base --------------------------------------------------------------------------------

#: Array name -> (dtype, number of dimensions) as engine.core.base_to_bytes writes them.
BASE_ARRAYS = {
    "meta": (np.uint8, 1),
    "image": (np.uint8, 3),
    "strength": (np.float32, 2),
    "labels": (np.int32, 2),
    "pair_a": (np.int32, 1),
    "pair_b": (np.int32, 1),
    "pair_strength": (np.float32, 1),
    "parents": (np.int64, 1),
    "altitudes": (np.float64, 1),
}


_HEADER_READERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


def _array_headers(blob: bytes) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shape and dtype of every array of an ``.npz`` blob, read from the headers alone."""
    out = {}
    with zipfile.ZipFile(io.BytesIO(blob)) as z:
        infos = z.infolist()
        if sum(i.file_size for i in infos) > BASE_ARRAYS_LIMIT:
            raise StoreError(f"base: its arrays are larger than {BASE_ARRAYS_LIMIT} bytes")
        for info in infos:
            name = info.filename.removesuffix(".npy")
            with z.open(info) as f:
                version = np.lib.format.read_magic(f)
                read = _HEADER_READERS.get(version)
                if read is None:
                    raise StoreError(f"base: array {name!r} has npy format {version}")
                shape, _, dtype = read(f)
            if dtype.hasobject:
                raise StoreError(f"base: array {name!r} holds Python objects")
            need = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
            if need > info.file_size:
                raise StoreError(f"base: array {name!r} is shorter than its header says")
            out[name] = (tuple(shape), dtype)
    return out


def _check_shapes(headers: Mapping[str, tuple[tuple[int, ...], np.dtype]]) -> None:
    for name, (dtype, ndim) in BASE_ARRAYS.items():
        if name not in headers:
            raise StoreError(f"base: no {name!r} array")
        shape, got = headers[name]
        if got != np.dtype(dtype) or len(shape) != ndim:
            raise StoreError(
                f"base: {name!r} must be {ndim}-D {np.dtype(dtype)}, is {len(shape)}-D {got}"
            )
    h, w, c = headers["image"][0]
    if c != 3 or not (1 <= h <= MAX_BASE_SIDE and 1 <= w <= MAX_BASE_SIDE):
        raise StoreError(f"base: image must be (H, W, 3) with sides ≤ {MAX_BASE_SIDE}")
    for name in ("strength", "labels"):
        if headers[name][0] != (h, w):
            raise StoreError(f"base: {name!r} is {headers[name][0]}, the image is {(h, w)}")
    if not headers["pair_a"][0] == headers["pair_b"][0] == headers["pair_strength"][0]:
        raise StoreError("base: pair_a, pair_b and pair_strength differ in length")
    if headers["parents"][0] != headers["altitudes"][0]:
        raise StoreError("base: parents and altitudes differ in length")


def _check_values(z: Mapping[str, np.ndarray]) -> None:
    labels = z["labels"]
    n_leaves = int(labels.max()) + 1
    if labels.min() < 0:
        raise StoreError("base: negative leaf labels")
    pair_a, pair_b = z["pair_a"], z["pair_b"]
    if pair_a.size and (
        pair_a.min() < 0 or pair_b.max() >= n_leaves or not np.all(pair_a < pair_b)
    ):
        raise StoreError(f"base: leaf pairs must satisfy 0 <= a < b < {n_leaves}")
    parents = z["parents"]
    m = parents.size
    if m < n_leaves or parents.min() < 0 or parents.max() >= m:
        raise StoreError(f"base: parents must index its {m} nodes and cover {n_leaves} leaves")
    if not np.all(parents >= np.arange(m)):
        raise StoreError("base: parents must come after their children")
    for name in ("strength", "pair_strength", "altitudes"):
        if not np.all(np.isfinite(z[name])):
            raise StoreError(f"base: {name!r} holds NaN or infinity")
    try:
        meta = json.loads(bytes(z["meta"]).decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise StoreError(f"base: meta is not JSON: {err}") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("params"), dict):
        raise StoreError("base: meta must be an object with params")


def check_base(base: Any) -> dict[str, Any] | None:
    """A bundle's Base (``None``: the file has none), its arrays checked so that decoding it
    cannot index out of bounds or allocate without limit."""
    if base is None:
        return None
    if not isinstance(base, dict) or not isinstance(base.get("data"), bytes):
        raise StoreError("base: must carry its bytes")
    for key, most in (("base_id", 64), ("engine_version", 32)):
        if not isinstance(base.get(key), str) or not 0 < len(base[key]) <= most:
            raise StoreError(f"manifest: base.{key} must be a string of 1..{most} chars")
    try:
        _check_shapes(_array_headers(base["data"]))
        with np.load(io.BytesIO(base["data"]), allow_pickle=False) as z:
            _check_values({name: z[name] for name in BASE_ARRAYS})
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as err:
        raise StoreError(f"base: not a readable array file: {err}") from None
    return {
        "base_id": base["base_id"],
        "engine_version": base["engine_version"],
        "data": base["data"],
    }


def check_bundle(bundle: Mapping[str, Any]) -> dict[str, Any]:
    """A parsed bundle (:func:`events.store.bundle.bundle_from_bytes`'s shape) with every part
    checked and normalized; raises :class:`StoreError` at the first fault."""
    doc = check_document(bundle.get("document"))
    image = bundle.get("image")
    if not isinstance(image, dict) or not isinstance(image.get("data"), bytes):
        raise StoreError("image: must carry its bytes")
    sha = hashlib.sha256(image["data"]).hexdigest()
    if sha != doc["image_sha256"]:
        raise StoreError(f"image bytes hash to {sha}, the document says {doc['image_sha256']}")
    media_type = image.get("media_type")
    if not isinstance(media_type, str) or len(media_type) > MAX_MEDIA_TYPE:
        raise StoreError(f"image: media_type must be a string of ≤ {MAX_MEDIA_TYPE} chars")
    return {
        "base": check_base(bundle.get("base")),
        "document": doc,
        "image": {"media_type": media_type, "data": image["data"]},
        "events": check_events(bundle.get("events"), doc),
    }
