"""Replay: the document's State as a fold of its log, snapshots, the audit check, live documents.

``fold`` applies stored events to a State through the engine and, by default, checks after every
event that the State hashes to the ``state_hash`` stored with it: a mismatch raises
:class:`HashMismatch` (the audit guarantee: the drawing is provably what its log says). Snapshots
are written every ``snapshot_every`` events (seq multiples), so :func:`replay` to any seq starts
from the nearest snapshot at or before it. :class:`LiveDocument` is what a server keeps per open
document: validate → apply → append (optimistic on its head) → snapshot.
"""

from __future__ import annotations

import hashlib
import logging
import uuid
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.cache import DEFAULT_CACHE, EngineCache
from engine.document import (
    ENGINE_VERSION,
    STATE_EVENT_TYPES,
    Base,
    PrepareParams,
    State,
    apply_event,
    base_from_bytes,
    base_to_bytes,
    initial_state,
    prepare_cached,
    state_from_bytes,
    state_hash,
    state_to_bytes,
)
from engine.errors import BrushgraphError, InputError
from events.bundle import bundle_from_bytes
from events.chain import ENVELOPE_FIELDS, GENESIS, chain_hash
from events.schema import ValidEvent, canonical_json, upcast, validate_event
from events.store import (
    CreatedDocument,
    Document,
    PartlyStored,
    SeqConflict,
    Store,
    StoredBase,
    StoredEvent,
)

log = logging.getLogger("brushgraph.replay")

#: Default snapshot interval (events). Replay to a seq applies at most this many - 1 events.
SNAPSHOT_EVERY = 100
#: A LiveDocument also keeps the State of every MEMORY_EVERY-th seq in memory (States share
#: their unchanged parts, so this is cheap), so scrubbing its timeline applies fewer events and
#: decodes no snapshot.
MEMORY_EVERY = 10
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
    (:mod:`events.chain`): the log was altered after it was written."""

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


class EventRejected(InputError):
    """The engine refused an event of a batch (``index``); nothing of the batch was stored."""

    def __init__(self, index: int, event_type: str, reason: str):
        self.index = index
        super().__init__(f"events[{index}] ({event_type}): {reason}")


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


def step(
    base: Base,
    state: State,
    event_type: str,
    payload: Mapping[str, Any],
    event_id: str,
    *,
    with_diff: bool = True,
) -> tuple[State, dict | None, dict]:
    """One fold step. Events outside ``STATE_EVENT_TYPES`` (document.created, plot.*) leave the
    State as it is and never reach the engine. A replay passes ``with_diff=False``: it needs
    the States only, and the diff for clients costs two region computations."""
    if event_type not in STATE_EVENT_TYPES:
        return state, None, {"type": event_type, "applied": False, "reason": "not a state event"}
    return apply_event(base, state, event_type, dict(payload), event_id, with_diff=with_diff)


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

    def put(self, doc_id: str, seq: int, state: State) -> None:
        self._states[(doc_id, seq)] = state
        self._states.move_to_end((doc_id, seq))
        while len(self._states) > self.max_entries:
            self._states.popitem(last=False)

    def nearest(self, doc_id: str, seq: int) -> tuple[int, State] | None:
        """The cached State with the largest seq ≤ ``seq``."""
        best = max((s for d, s in self._states if d == doc_id and s <= seq), default=None)
        if best is None:
            return None
        self._states.move_to_end((doc_id, best))
        return best, self._states[(doc_id, best)]

    def drop(self, doc_id: str) -> None:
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
    """Import an exported file (:func:`events.bundle.bundle_to_bytes`): the log is replayed first
    and must reproduce every stored hash (else :class:`HashMismatch`, nothing stored); then it
    is stored as it was, with fresh tokens, and snapshotted."""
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


@dataclass(frozen=True)
class Applied:
    """One submitted event after it was stored: ``duplicate`` when it had been stored before
    (a retry), in which case ``diff`` and ``report`` are None."""

    event: StoredEvent
    diff: dict | None
    report: dict | None
    duplicate: bool = False


@dataclass(frozen=True)
class Followed:
    """An event another writer appended, as :meth:`LiveDocument.follow` folded it in."""

    event: StoredEvent
    before: State
    after: State
    diff: dict | None
    report: dict | None


class LiveDocument:
    """An open document: its Base, its State at ``head``, and submit (validate → apply → append).

    One per document per process. Writers in other processes are fine: a conflict makes the
    document catch up from the store (checking hashes) and, unless the caller pinned
    ``expected_seq``, apply the batch again on the new head. ``snapshot_every``: stored
    snapshots; ``memory_every``: States kept in memory for :meth:`state_at` (0: none).
    """

    def __init__(
        self,
        store: Store,
        doc_id: str,
        *,
        cache_dir: str | Path | None = None,
        snapshot_every: int = SNAPSHOT_EVERY,
        base: Base | None = None,
        memory_every: int = MEMORY_EVERY,
        engine_cache: EngineCache | None = None,
    ):
        self.store = store
        self.snapshot_every = snapshot_every
        self.memory_every = memory_every
        self.cache_dir = cache_dir
        self.cache = StateCache(max_entries=256)
        r = replay(
            store,
            doc_id,
            base=base,
            cache_dir=cache_dir,
            cache=self.cache,
            engine_cache=engine_cache,
        )
        self.document, self.base, self.state, self.head = r.document, r.base, r.state, r.seq
        self.doc_id = doc_id

    @classmethod
    def create(
        cls,
        store: Store,
        image: bytes,
        *,
        params: Mapping[str, Any] | None = None,
        title: str = "",
        author: str = "",
        media_type: str = "application/octet-stream",
        cache_dir: str | Path | None = None,
        snapshot_every: int = SNAPSHOT_EVERY,
        memory_every: int = MEMORY_EVERY,
        engine_cache: EngineCache | None = None,
    ) -> tuple[LiveDocument, CreatedDocument]:
        """Prepare the image (raises InputError for a bad one, before storing anything), store
        the document and return it open, with the tokens. ``engine_cache``: the owner's
        :class:`engine.cache.EngineCache` (the hub's, shared by its documents)."""
        prep = PrepareParams.from_dict(dict(params or {}))
        base = prepare_cached(image, prep, cache_dir, engine_cache)
        created = store.create_document(
            image=image,
            params=prep.to_dict(),
            title=title,
            state_hash=state_hash(initial_state(base)),
            media_type=media_type,
            author=author,
            base=kept_base(base),
        )
        live = cls(
            store,
            created.document.doc_id,
            cache_dir=cache_dir,
            snapshot_every=snapshot_every,
            base=base,
            memory_every=memory_every,
        )
        return live, created

    def catch_up(self) -> list[StoredEvent]:
        """Fold in what other writers appended since ``head``; returns those events."""
        return [f.event for f in self.follow(with_diff=False)]

    def follow(self, *, with_diff: bool = True) -> list[Followed]:
        """Fold in what other writers appended since ``head`` (hashes checked), keeping for each
        event what a hub needs to broadcast it: the States before and after, the diff."""
        out = []
        for ev in self.store.read(self.doc_id, self.head):
            before = self.state
            self.state, diff, report = fold_one(self.base, ev, before, with_diff=with_diff)
            self.head = ev.seq
            self._remember(ev.seq, self.state)
            out.append(Followed(ev, before, self.state, diff, report))
        return out

    def submit(
        self,
        events: Sequence[ValidEvent | Mapping[str, Any]],
        expected_seq: int | None = None,
        *,
        attempts: int = 5,
    ) -> list[Applied]:
        """Validate, apply and append a batch atomically; snapshot where due.

        ``expected_seq``: the head the client built on; if given and stale, :class:`SeqConflict`
        (after catching up). Raises EventValidationError / :class:`EventRejected` with nothing
        stored.
        """
        valid = [e if isinstance(e, ValidEvent) else validate_event(e) for e in events]
        order = [v.event_id for v in valid]
        retried: dict[str, StoredEvent] = {}  # already stored: answered as duplicates
        for attempt in range(attempts):
            if expected_seq is not None and expected_seq != self.head:
                self.catch_up()
            base_head = self.head
            states, diffs, reports = [], [], []
            state = self.state
            for i, v in enumerate(valid):
                try:
                    state, diff, report = step(self.base, state, v.type, v.payload, v.event_id)
                except InputError as err:
                    raise EventRejected(i, v.type, str(err)) from err
                states.append(state)
                diffs.append(diff)
                reports.append(report)
            try:
                stored = self.store.append(
                    self.doc_id,
                    valid,
                    base_head if expected_seq is None else expected_seq,
                    state_hashes=[state_hash(s) for s in states],
                    partial=False,
                )
            except SeqConflict:
                self.catch_up()
                if expected_seq is not None or attempt == attempts - 1:
                    raise
                continue
            except PartlyStored as exc:
                # The States above assumed the stored ones apply again: without them.
                retried.update(exc.stored)
                valid = [v for v in valid if v.event_id not in exc.stored]
                continue
            applied = self._settle(stored, base_head, states, diffs, reports)
            if not retried:
                return applied
            by_id = {a.event.event_id: a for a in applied}
            by_id.update({i: Applied(e, None, None, duplicate=True) for i, e in retried.items()})
            return [by_id[i] for i in order]
        raise AssertionError("unreachable")

    def _settle(self, stored, base_head, states, diffs, reports) -> list[Applied]:
        expected = list(range(base_head + 1, base_head + 1 + len(stored)))
        if [e.seq for e in stored] == expected:
            self.advance(stored, states)
            return [Applied(e, d, r) for e, d, r in zip(stored, diffs, reports, strict=True)]
        # Some were retries of stored events: our computed States assumed otherwise, so take the
        # truth from the store.
        self.catch_up()
        return [Applied(e, None, None, duplicate=e.seq <= base_head) for e in stored]

    def advance(self, stored: Sequence[StoredEvent], states: Sequence[State]) -> None:
        """Take in events appended at the head by the caller itself (a hub's group commit):
        ``states[i]`` is the State after ``stored[i]``. Moves the head, writes the snapshots due
        and remembers States for time travel, as :meth:`submit` does."""
        if not stored:
            return
        if stored[0].seq != self.head + 1:
            raise ReplayError(f"advance from seq {stored[0].seq}, the head is {self.head}")
        self.state, self.head = states[-1], stored[-1].seq
        self._snapshot(stored, states)

    def _remember(self, seq: int, state: State) -> None:
        if self.memory_every and seq % self.memory_every == 0:
            self.cache.put(self.doc_id, seq, state)

    def _snapshot(self, stored: Sequence[StoredEvent], states: Sequence[State]) -> None:
        for ev, st in zip(stored, states, strict=True):
            self._remember(ev.seq, st)
            if self.snapshot_every and ev.seq % self.snapshot_every == 0:
                self.store.put_snapshot(
                    self.doc_id, ev.seq, SNAPSHOT_FORMAT, ev.state_hash, state_to_bytes(st)
                )
                self.cache.put(self.doc_id, ev.seq, st)

    def state_at(self, seq: int) -> Replayed:
        """Time travel: the State after ``seq``, from the nearest snapshot or recently used
        State (hashes checked)."""
        return replay(self.store, self.doc_id, seq, base=self.base, cache=self.cache)
