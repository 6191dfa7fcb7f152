"""An open document: :class:`LiveDocument`, its Base, its State at the head, and the one commit
path (validate → apply → append, optimistic on its head → snapshot) that the CLI and the hub use.

Its State is always what the log says (:mod:`events.replay` folds the log and checks hashes);
other writers, in other processes, are caught up on when a conflict shows they appended.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.cache import EngineCache
from engine.core import (
    Base,
    PrepareParams,
    State,
    initial_state,
    prepare_cached,
    state_hash,
    state_to_bytes,
)
from events.batch import Outcome, Prepared, apply_batch
from events.replay import (
    SNAPSHOT_EVERY,
    SNAPSHOT_FORMAT,
    Replayed,
    StateCache,
    fold_one,
    kept_base,
    replay,
)
from events.schema import ValidEvent, validate_event
from events.store import (
    CreatedDocument,
    EventIdConflict,
    PartlyStored,
    SeqConflict,
    Store,
    StoredEvent,
)

#: A LiveDocument also keeps the State of every MEMORY_EVERY-th seq in memory (States share
#: their unchanged parts, so this is cheap), so scrubbing its timeline applies fewer events and
#: decodes no snapshot.
MEMORY_EVERY = 10
#: Optimistic appends tried (each after catching up) before taking the document's lock.
OPTIMISTIC_ATTEMPTS = 3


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
        preset: str | None = None,
    ) -> tuple[LiveDocument, CreatedDocument]:
        """Prepare the image (raises InputError for a bad one, before storing anything), store
        the document and return it open, with the tokens. ``engine_cache``: the owner's
        :class:`engine.cache.EngineCache` (the hub's, shared by its documents); ``preset``: the
        drawing its views default to (:meth:`Store.create_document`)."""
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
            preset=preset,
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

    def apply_batch(
        self,
        events: Sequence[ValidEvent],
        *,
        start: tuple[State, int] | None = None,
        time_limit: float | None = None,
        strict: bool = False,
    ) -> Prepared:
        """Apply ``events`` in order on this document's Base, storing nothing and leaving the
        document as it is (:func:`events.batch.apply_batch`); :meth:`settle` appends the result.
        ``start`` = (State, its seq), default this document's head: a hub applies the next
        batch on the State the previous one leads to while that one is being appended."""
        state, head = (self.state, self.head) if start is None else start
        return apply_batch(self.base, state, head, events, time_limit=time_limit, strict=strict)

    def settle(
        self, p: Prepared, followed: list[Followed] | None = None, append=None
    ) -> list[Outcome]:
        """Append a prepared batch atomically and move the document to the State after it.

        ``p`` must build on this document's head (else :class:`SeqConflict`, with nothing stored
        and the document untouched, as when another writer came first; :class:`EventIdConflict`
        likewise). ``followed`` collects other writers' events caught up on; ``append``: the
        store's append to use (:meth:`Store.locked`'s), default :meth:`Store.append`.
        """
        if p.head != self.head or p.start is not self.state:
            raise SeqConflict(self.doc_id, p.head, self.head)
        out, good = p.outcomes, p.good
        if not good:
            return out
        stored = (append or self._append)(
            [p.events[i] for i in good],
            self.head,
            state_hashes=[out[i].state_hash or state_hash(out[i].after) for i in good],
            partial=False,
        )
        if [e.seq for e in stored] != list(range(self.head + 1, self.head + 1 + len(stored))):
            # All were retries of stored events (a mix raises PartlyStored): nothing new. Ones
            # stored after our head by another writer come back among the followed events.
            caught = self.follow()
            if followed is not None:
                followed.extend(caught)
            for i, e in zip(good, stored, strict=True):
                out[i] = Outcome(stored=e, duplicate=True)
            return out
        for i, e in zip(good, stored, strict=True):
            out[i].stored = e
            self._remember(e.seq, out[i].after)
        self.state, self.head = p.state, stored[-1].seq
        return out

    def _append(self, events, expected: int, **kw) -> list[StoredEvent]:
        return self.store.append(self.doc_id, events, expected, **kw)

    def commit(
        self,
        events: Sequence[ValidEvent],
        expected_seq: int | None = None,
        followed: list[Followed] | None = None,
        *,
        time_limit: float | None = None,
        strict: bool = False,
    ) -> list[Outcome]:
        """Apply ``events`` in order and append the applicable ones atomically: the one commit
        path, for the hub's group commit as for :meth:`submit`.

        Per event: one the engine rejects is answered with its error and the others go on as
        if it had never been sent (``strict``: :class:`EventRejected`, nothing stored); a
        retried event id already stored comes back as a duplicate; a conflict with another
        writer makes the document catch up and the batch is applied again on the new head.
        ``expected_seq``: the head the author built on, else :class:`SeqConflict` as the error
        (one Outcome). ``followed``: where other writers' events that had to be caught up on go,
        with their diffs, so a hub broadcasts them before the batch's own. ``time_limit``:
        engine seconds per event (None: no limit).
        """
        if followed is None:
            followed = []
        opts = {"time_limit": time_limit, "strict": strict}
        for attempt in range(OPTIMISTIC_ATTEMPTS + 1):
            try:
                if attempt < OPTIMISTIC_ATTEMPTS:
                    return self._commit_once(events, expected_seq, followed, opts)
                # Lost the race to other writers every time: hold the document's lock for one
                # read-apply-append, which cannot lose.
                return self._commit_locked(events, expected_seq, followed, opts)
            except SeqConflict as exc:
                followed.extend(self.follow())  # another process appended: the new head
                if expected_seq is not None:
                    return [Outcome(error=exc)]
            except PartlyStored as exc:
                # Retries of stored events among new ones: answer those as duplicates and apply
                # the others without them (their States assumed the retries applied again).
                out = [Outcome(stored=exc.stored.get(e.event_id), duplicate=True) for e in events]
                rest = [i for i, e in enumerate(events) if e.event_id not in exc.stored]
                again = self.commit([events[i] for i in rest], None, followed, **opts)
                for i, o in zip(rest, again, strict=True):
                    out[i] = o
                return out
            except EventIdConflict as exc:
                if len(events) == 1:
                    return [Outcome(error=exc)]
                if strict:
                    raise
                # Find the culprit: one at a time (each its own transaction).
                out = []
                for e in events:
                    try:
                        out.extend(self._commit_once([e], None, followed, opts))
                    except (EventIdConflict, SeqConflict) as exc:
                        out.append(Outcome(error=exc))
                return out
        raise AssertionError("unreachable: the locked attempt cannot conflict")

    def _commit_locked(self, events, expected_seq, followed, opts) -> list[Outcome]:
        saved, n_followed = (self.state, self.head), len(followed)
        try:
            with self.store.locked(self.doc_id) as append:
                return self._commit_once(events, expected_seq, followed, opts, append)
        except Exception:
            # Nothing of the transaction is stored: neither may the live State say so.
            self.state, self.head = saved
            del followed[n_followed:]
            raise

    def _commit_once(self, events, expected_seq, followed, opts, append=None) -> list[Outcome]:
        if append is not None or (expected_seq is not None and expected_seq != self.head):
            followed.extend(self.follow())
            if expected_seq is not None and expected_seq != self.head:
                raise SeqConflict(self.doc_id, expected_seq, self.head)
        return self.settle(self.apply_batch(events, **opts), followed, append)

    def submit(
        self, events: Sequence[ValidEvent | Mapping[str, Any]], expected_seq: int | None = None
    ) -> list[Applied]:
        """Validate, apply and append a batch atomically (:meth:`commit`, strict); write the
        snapshots due.

        ``expected_seq``: the head the client built on; if given and stale, :class:`SeqConflict`
        (after catching up). Raises EventValidationError / :class:`EventRejected` with nothing
        stored.
        """
        valid = [e if isinstance(e, ValidEvent) else validate_event(e) for e in events]
        outcomes = self.commit(valid, expected_seq, strict=True)
        for o in outcomes:
            if o.error is not None:
                raise o.error
        for seq, h, state in self.due_snapshots(outcomes):
            self.write_snapshot(seq, h, state)
        return [Applied(o.stored, o.diff, o.report, o.duplicate) for o in outcomes]

    def due_snapshots(self, outcomes: Sequence[Outcome]) -> list[tuple[int, str, State]]:
        """The (seq, state_hash, State) of the committed events at which a snapshot is due
        (every ``snapshot_every``-th seq). A hub writes them after the broadcast, off the
        edit's path: encoding a State with its undo history takes tens of ms late in a
        session."""
        every = self.snapshot_every
        return [
            (o.stored.seq, o.stored.state_hash, o.after)
            for o in outcomes
            if every and o.stored is not None and not o.duplicate and o.stored.seq % every == 0
        ]

    def write_snapshot(self, seq: int, h: str, state: State, data: bytes | None = None) -> None:
        """Store the snapshot of ``state`` (after ``seq``, hashing to ``h``) and keep it for
        time travel. ``data``: its encoding, when the caller made it already."""
        data = state_to_bytes(state) if data is None else data
        self.store.put_snapshot(self.doc_id, seq, SNAPSHOT_FORMAT, h, data)
        self.cache.put(self.doc_id, seq, state)

    def _remember(self, seq: int, state: State) -> None:
        if self.memory_every and seq % self.memory_every == 0:
            self.cache.put(self.doc_id, seq, state)

    def state_at(self, seq: int) -> Replayed:
        """Time travel: the State after ``seq``, from the nearest snapshot or recently used
        State (hashes checked)."""
        return replay(self.store, self.doc_id, seq, base=self.base, cache=self.cache)
