"""Replay: a document's State as a fold of its log, snapshots, the audit check, bundle import.

``fold`` applies stored events to a State through the engine and, by default, checks after every
event that the State hashes to the ``state_hash`` stored with it: a mismatch raises
:class:`HashMismatch` (the audit guarantee: the drawing is provably what its log says). Snapshots
are written every ``snapshot_every`` events (seq multiples), so :func:`replay` to any seq starts
from the nearest snapshot at or before it. What a server keeps per open document, with the one
commit path, is :class:`events.live_document.LiveDocument`.
"""

from __future__ import annotations

import hashlib
import logging
import threading
import uuid
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from engine.cache import DEFAULT_CACHE, EngineCache
from engine.core import (
    Base,
    PrepareParams,
    State,
    base_from_bytes,
    base_to_bytes,
    initial_state,
    prepare_cached,
    state_from_bytes,
    state_hash,
    state_to_bytes,
)
from engine.errors import BrushgraphError, InputError
from engine.versions import ENGINE_VERSION
from events.batch import EventRejected, step
from events.schema import canonical_json, upcast
from events.store import (
    CreatedDocument,
    Document,
    Store,
    StoredBase,
    StoredEvent,
)
from events.store.bundle import bundle_from_bytes
from events.store.chain import ENVELOPE_FIELDS, GENESIS, chain_hash

__all__ = [
    "SNAPSHOT_EVERY",
    "SNAPSHOT_FORMAT",
    "ChainMismatch",
    "check_chain",
    "EventRejected",
    "HashMismatch",
    "Replayed",
    "ReplayError",
    "StateCache",
    "VerifyReport",
    "derived_event_id",
    "fold",
    "fold_one",
    "import_bundle",
    "kept_base",
    "load_base",
    "replay",
    "step",
    "verify",
    "write_snapshots",
]

log = logging.getLogger("brushgraph.replay")

#: Default snapshot interval (events). Replay to a seq applies at most this many - 1 events.
SNAPSHOT_EVERY = 100
#: Snapshots are engine-encoded; one written by another engine version is ignored, not trusted.
SNAPSHOT_FORMAT = f"engine-state/{ENGINE_VERSION}"


class ReplayError(BrushgraphError):
    """The log cannot be replayed (an event the engine rejects, a seq out of range)."""


class HashMismatch(ReplayError):
    """Replaying the log does not reproduce a stored state hash: the audit check failed."""

    def __init__(self, doc_id: str, seq: int, stored: str, computed: str, what: str = "event"):
        self.doc_id, self.seq, self.stored, self.computed = doc_id, seq, stored, computed
        super().__init__(
            f"HASH MISMATCH in document {doc_id} at {what} seq {seq}: stored {stored}, "
            f"replay computed {computed}"
        )


class ChainMismatch(HashMismatch):
    """An event's stored chain hash is not what its fields and its predecessor's hash to
    (:mod:`events.store.chain`): the log was altered after it was written."""

    def __init__(self, doc_id: str, seq: int, stored: str, computed: str):
        self.doc_id, self.seq, self.stored, self.computed = doc_id, seq, stored, computed
        ReplayError.__init__(
            self,
            f"CHAIN MISMATCH in document {doc_id} at event seq {seq}: stored chain hash "
            f"{stored or '(none)'}, its fields hash to {computed} (the log was altered)",
        )


def check_chain(ev: StoredEvent, prev: str) -> str:
    """``ev``'s chain hash after ``prev`` (the previous event's), checked against the stored
    one (:class:`ChainMismatch`)."""
    fields = {k: getattr(ev, k) for k in ENVELOPE_FIELDS}
    computed = chain_hash(prev, fields, canonical_json(ev.payload))
    if computed != ev.chain_hash:
        raise ChainMismatch(ev.doc_id, ev.seq, ev.chain_hash, computed)
    return computed


def kept_base(base: Base) -> StoredBase:
    """What the store keeps of a document's Base."""
    return StoredBase(base.base_id, base.engine_version, base_to_bytes(base))


def _decode_kept(kept: StoredBase, engine_cache: EngineCache | None = None) -> Base:
    """The Base of a kept row, kept in ``engine_cache`` (the owner's; default the engine's)
    by the bytes' sha256 (not the id: a damaged row misses)."""
    cache = DEFAULT_CACHE if engine_cache is None else engine_cache
    key = ("kept-base", hashlib.sha256(kept.data).hexdigest())
    return cache.get_or_make(key, lambda: base_from_bytes(kept.data, cache=engine_cache))


def load_base(
    store: Store,
    doc: Document,
    cache_dir: str | Path | None = None,
    engine_cache: EngineCache | None = None,
) -> Base:
    """The document's Base: the one kept with it, so a log replays to the same hashes after
    the edge detector or the image libraries change. A document stored before Bases were kept
    has it prepared from its image (cached in memory and on disk) and, when that is the Base
    its log was made on (its ``document.created`` hash agrees), kept from then on."""
    kept = store.get_document_base(doc.doc_id)
    if kept is not None:
        try:
            return _decode_kept(kept, engine_cache)
        except InputError as exc:  # a damaged row: the image is still there to prepare from
            log.warning(
                "document %s: kept Base unreadable (%s); preparing it again", doc.doc_id, exc
            )
    data, _ = store.get_image(doc.image_sha256)
    base = prepare_cached(data, PrepareParams.from_dict(doc.params), cache_dir, engine_cache)
    first = store.read(doc.doc_id, 0, limit=1)
    if first and first[0].state_hash == state_hash(initial_state(base)):
        store.put_document_base(doc.doc_id, kept_base(base), replace=kept is not None)
    return base


def fold(
    base: Base,
    events: Iterable[StoredEvent],
    state: State | None = None,
    *,
    check: bool = True,
) -> State:
    """Apply stored ``events`` (in seq order) to ``state`` (``None``: before seq 1).

    With ``check`` every resulting hash is compared with the stored one (:class:`HashMismatch`).
    """
    for ev in events:
        state, _, _ = fold_one(base, ev, state, check=check, with_diff=False)
    return state


def fold_one(
    base: Base,
    ev: StoredEvent,
    state: State | None,
    *,
    check: bool = True,
    with_diff: bool = True,
) -> tuple[State, dict | None, dict | None]:
    """One stored event onto ``state``: the new State, the engine's diff and report (None for
    ``document.created``). Upcasts old payloads; checks the stored hash unless ``check=False``."""
    diff = report = None
    if ev.type == "document.created":
        state = initial_state(base)
    elif state is None:
        raise ReplayError(f"document {ev.doc_id}: seq {ev.seq} comes before document.created")
    else:
        payload = upcast(ev.type, ev.schema_version, ev.payload)
        try:
            state, diff, report = step(
                base, state, ev.type, payload, ev.event_id, with_diff=with_diff
            )
        except InputError as err:
            raise ReplayError(
                f"document {ev.doc_id}: the engine rejects stored event seq {ev.seq} "
                f"({ev.type}): {err}"
            ) from err
    if check:
        computed = state_hash(state)
        if computed != ev.state_hash:
            raise HashMismatch(ev.doc_id, ev.seq, ev.state_hash, computed)
    return state, diff, report


@dataclass(frozen=True)
class Replayed:
    """A replay's result: the State after ``seq``; ``snapshot_seq`` is the seq of the snapshot
    (or cached State) it started from, None for a replay from seq 1."""

    document: Document
    base: Base
    state: State
    seq: int
    state_hash: str
    snapshot_seq: int | None
    events_applied: int


class StateCache:
    """Recently used States by (doc_id, seq), in memory. States are immutable and share their
    unchanged parts, so holding a few dozen is cheap; a replay starts from the nearest cached
    State when it is closer than the nearest stored snapshot (scrubbing a timeline back and forth
    then decodes no snapshot at all)."""

    def __init__(self, max_entries: int = 64):
        self.max_entries = max_entries
        self._states: OrderedDict[tuple[str, int], State] = OrderedDict()
        # A hub commits in one worker thread while another replays for time travel.
        self._lock = threading.Lock()

    def put(self, doc_id: str, seq: int, state: State) -> None:
        with self._lock:
            self._states[(doc_id, seq)] = state
            self._states.move_to_end((doc_id, seq))
            while len(self._states) > self.max_entries:
                self._states.popitem(last=False)

    def nearest(self, doc_id: str, seq: int) -> tuple[int, State] | None:
        """The cached State with the largest seq ≤ ``seq``."""
        with self._lock:
            best = max((s for d, s in self._states if d == doc_id and s <= seq), default=None)
            if best is None:
                return None
            self._states.move_to_end((doc_id, best))
            return best, self._states[(doc_id, best)]

    def drop(self, doc_id: str) -> None:
        with self._lock:
            for key in [k for k in self._states if k[0] == doc_id]:
                del self._states[key]


def replay(
    store: Store,
    doc_id: str,
    to_seq: int | None = None,
    *,
    base: Base | None = None,
    cache_dir: str | Path | None = None,
    use_snapshots: bool = True,
    check: bool = True,
    cache: StateCache | None = None,
    engine_cache: EngineCache | None = None,
) -> Replayed:
    """The document's State after ``to_seq`` (default: its head), from the nearest snapshot (or
    the nearest State in ``cache``, which is filled with the result).

    A snapshot is itself checked (its decoded State must hash to the log's hash at its seq)."""
    doc = store.get_document(doc_id)
    target = doc.head_seq if to_seq is None else to_seq
    if not 1 <= target <= doc.head_seq:
        raise ReplayError(f"document {doc_id} has seqs 1..{doc.head_seq}, not {target}")
    base = base if base is not None else load_base(store, doc, cache_dir, engine_cache)
    state, start, snap_seq = None, 0, None
    if use_snapshots:
        hit = cache.nearest(doc_id, target) if cache is not None else None
        if hit is not None:
            start, state = hit
        snap = store.nearest_snapshot(doc_id, target, SNAPSHOT_FORMAT, after_seq=start)
        if snap is not None:
            try:
                state = state_from_bytes(base, snap.data)
            except InputError as exc:
                raise ReplayError(f"document {doc_id}: snapshot at seq {snap.seq}: {exc}") from exc
            if check and state_hash(state) != snap.state_hash:
                raise HashMismatch(doc_id, snap.seq, snap.state_hash, state_hash(state), "snapshot")
            start = snap.seq
            if cache is not None:
                cache.put(doc_id, start, state)
        snap_seq = start or None
    events = store.read(doc_id, start, to_seq=target)
    state = fold(base, events, state, check=check)
    if cache is not None:
        cache.put(doc_id, target, state)
    return Replayed(doc, base, state, target, state_hash(state), snap_seq, len(events))


@dataclass(frozen=True)
class VerifyReport:
    doc_id: str
    events: int
    snapshots: int
    head_seq: int
    head_hash: str
    #: The head event's chain hash: it pins the whole log (keep it to detect a rewrite).
    head_chain: str = ""


def verify(
    store: Store, doc_id: str, *, base: Base | None = None, cache_dir: str | Path | None = None
) -> VerifyReport:
    """Replay the whole log from seq 1 (no snapshots), checking every event's chain hash
    (:class:`ChainMismatch`) and state hash, and every snapshot against the log. Raises
    :class:`HashMismatch` at the first disagreement."""
    doc = store.get_document(doc_id)
    base = base if base is not None else load_base(store, doc, cache_dir)
    snap_seqs = set(store.snapshot_seqs(doc_id))
    state, checked, chain, seen = None, 0, GENESIS, 0
    for expected_seq, ev in enumerate(store.read(doc_id), start=1):
        seen = expected_seq
        if ev.seq != expected_seq:
            raise ReplayError(f"document {doc_id}: seq {ev.seq} follows {expected_seq - 1}")
        chain = check_chain(ev, chain)
        state = fold(base, [ev], state)
        if ev.seq in snap_seqs:
            snap = store.nearest_snapshot(doc_id, ev.seq, SNAPSHOT_FORMAT)
            if snap is not None and snap.seq == ev.seq:
                decoded = state_hash(state_from_bytes(base, snap.data))
                if decoded != ev.state_hash:
                    raise HashMismatch(doc_id, ev.seq, ev.state_hash, decoded, "snapshot")
                checked += 1
    if seen != doc.head_seq:
        raise ReplayError(f"document {doc_id}: head seq {doc.head_seq}, the log has {seen} events")
    return VerifyReport(doc_id, doc.head_seq, checked, doc.head_seq, state_hash(state), chain)


def write_snapshots(
    store: Store,
    doc_id: str,
    every: int = SNAPSHOT_EVERY,
    *,
    base: Base | None = None,
    cache_dir: str | Path | None = None,
) -> int:
    """Replay the log (checking hashes) and store any missing snapshot at multiples of ``every``
    (after an import, or after changing the interval). Returns how many were written."""
    doc = store.get_document(doc_id)
    base = base if base is not None else load_base(store, doc, cache_dir)
    have = set(store.snapshot_seqs(doc_id))
    state, written = None, 0
    for ev in store.read(doc_id):
        state = fold(base, [ev], state)
        if ev.seq % every == 0 and ev.seq not in have:
            written += store.put_snapshot(
                doc_id, ev.seq, SNAPSHOT_FORMAT, ev.state_hash, state_to_bytes(state)
            )
    return written


def import_bundle(
    store: Store,
    data: bytes,
    *,
    cache_dir: str | Path | None = None,
    snapshot_every: int = SNAPSHOT_EVERY,
) -> CreatedDocument:
    """Import an exported file (:func:`events.store.bundle.bundle_to_bytes`): the log is
    replayed first and must reproduce every stored hash (else :class:`HashMismatch`, nothing
    stored); then it is stored as it was, with fresh tokens, and snapshotted."""
    bundle = bundle_from_bytes(data)
    doc = bundle["document"]
    if bundle["base"] is not None:  # the Base the log was made on, as it was
        base = _decode_kept(StoredBase(**bundle["base"]))
    else:
        base = prepare_cached(
            bundle["image"]["data"], PrepareParams.from_dict(doc["params"]), cache_dir
        )
        bundle["base"] = {
            "base_id": base.base_id,
            "engine_version": ENGINE_VERSION,
            "data": base_to_bytes(base),
        }
    evs = [
        StoredEvent(**{k: e[k] for k in StoredEvent.__slots__ if k in e}) for e in bundle["events"]
    ]
    fold(base, evs)
    created = store.import_document(bundle)
    if snapshot_every:
        write_snapshots(store, doc["doc_id"], snapshot_every, base=base)
    return created


def derived_event_id(*parts: str) -> str:
    """A deterministic event id from ``parts`` (for tools that submit events without one)."""
    digest = hashlib.sha256("\x1f".join(parts).encode("utf-8")).digest()
    return str(uuid.UUID(bytes=digest[:16], version=5))
