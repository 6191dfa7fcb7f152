"""The hub's committer per document: intents queued in arrival order, applied one at a time
while what was applied before is appended (group commit), and broadcast in seq order to the
document's :class:`Audience` (its channel). The commit semantics are
:meth:`events.live_document.LiveDocument.commit`'s, the one commit path.

At 20 strokes/s the durable append (one fsync each) would otherwise queue every stroke behind
the previous one's fsync: intents that arrive while one batch is appended are applied on the
State it leads to and appended together next.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from typing import Any, Protocol

from engine.core import Base, State, state_to_bytes
from events.batch import Prepared
from events.live import core, encoding, messages
from events.live_document import Followed, LiveDocument
from events.store import EventIdConflict, PartlyStored, SeqConflict

log = logging.getLogger("brushgraph.hub")

#: Engine time one edit may take (s). The brushes bound their own work well below this (the
#: engine's rules, bench/bench_brush_worst.py); this is the safety net, and it only refuses.
ENGINE_DEADLINE = 2.0
#: Most intents committed in one transaction.
MAX_BATCH = 64
#: Longest a snapshot waits for its document to be idle (under constant load it goes anyway).
SNAPSHOT_IDLE_WAIT = 2.0
#: Seconds between checks for the document being idle, while a snapshot waits.
SNAPSHOT_IDLE_POLL = 0.005


class Audience(Protocol):
    """Who a document's commits are published to (:class:`events.live.channel.Channel`)."""

    #: The seq of the last broadcast published.
    seq: int

    def publish(self, seq: int, state: State, text: str) -> None:
        """Send the broadcast of the event at ``seq`` (leading to ``state``) to everyone."""

    def resync_all(self, seq: int, state: State) -> None:
        """Tell everyone the State after ``seq`` afresh (broadcasts went missing or out of
        order)."""


class Author(Protocol):
    """Who sent an intent: its errors and duplicates are answered to it alone."""

    def enqueue(self, text: str) -> None:
        """Queue ``text`` for this client only."""


Pending = tuple[Author, core.Submit, float]  # the author, its intent, when it arrived


class Committer:
    """One open document's commit pipeline: its queue of intents, the task that applies and
    appends them, the snapshots due, all published to ``audience``.

    ``max_pending``: most intents waiting (beyond: ``busy``)."""

    def __init__(self, live: LiveDocument, audience: Audience, max_pending: int):
        self.live, self.audience, self.max_pending = live, audience, max_pending
        self.pending: deque[Pending] = deque()
        # Another process appended (a notification or the poll said so): the loop folds those
        # events in and broadcasts them.
        self.behind = False
        self.arrived = asyncio.Event()  # set by each new intent (wakes a pipelined loop)
        self.task: asyncio.Task | None = None
        self.snapshots_due: list[tuple[int, str, State]] = []
        self.snapshotter: asyncio.Task | None = None

    def running(self) -> bool:
        """Whether the commit loop is at work (intents, or other writers' events, to take in)."""
        return self.task is not None and not self.task.done()

    def idle(self) -> bool:
        """Nothing runs or waits: no intent, no snapshot."""
        busy = self.running() or (self.snapshotter is not None and not self.snapshotter.done())
        return not self.pending and not self.snapshots_due and not busy

    def follow(self) -> None:
        """Another process appended: fold its events in and broadcast them (in the loop)."""
        self.behind = True
        self._wake()

    def submit(self, author: Author, sub: core.Submit) -> None:
        """Queue the intent; the loop applies and appends queued intents together (group
        commit), in arrival order."""
        eid = sub.event.event_id
        if len(self.pending) >= self.max_pending:  # bounded: the engine is far behind
            why = f"{len(self.pending)} intents are waiting"
            author.enqueue(messages.dumps(messages.error("busy", why, ref=sub.ref, event_id=eid)))
            return
        self.pending.append((author, sub, time.perf_counter()))
        self.arrived.set()
        self._wake()

    def _wake(self) -> None:
        if not self.running():
            self.task = asyncio.create_task(self._loop())

    def _take(self) -> list[Pending]:
        """The next batch of pending intents; one pinned to an expected seq goes on its own."""
        batch: list[Pending] = []
        while self.pending and len(batch) < MAX_BATCH:
            if self.pending[0][1].expected_seq is not None and batch:
                break
            batch.append(self.pending.popleft())
            if batch[-1][1].expected_seq is not None:
                break
        return batch

    async def _loop(self) -> None:
        """Two stages, overlapped: the engine applies queued intents one at a time, each on
        the State the previous one led to, while the store appends, in one transaction,
        everything applied since its last append began (group commit; the fsync releases the
        GIL). An intent's broadcast so waits for its own compute and at most one append
        before its own, never for the compute of intents queued after it. When an append did
        not go as prepared (another writer, a retry), what was applied on top of it is queued
        again and applied on the true head. Catching up on other writers and pinned intents
        take the unpipelined path once both stages are idle."""
        ready: list[tuple[list, Prepared, float]] = []  # applied, waiting for the store
        computing: asyncio.Task | None = None
        computing_item: tuple[Any, float] | None = None
        running: asyncio.Task | None = None  # appending ``running_batch``
        running_batch: list = []
        chain: tuple[State, int] = (self.live.state, self.live.head)  # after everything applied
        while True:
            if running is None and ready:
                batch, prep, starts = _joined(ready[:MAX_BATCH])
                ready = ready[MAX_BATCH:]
                running_batch = batch
                running = asyncio.create_task(
                    asyncio.to_thread(self._settle_sync, batch, prep, starts)
                )
            if computing is None and self.pending and not self.behind:
                if self.pending[0][1].expected_seq is None:
                    item = self.pending.popleft()
                    computing_item = (item, time.perf_counter())
                    computing = asyncio.create_task(
                        asyncio.to_thread(_compute, self.live, chain[0], chain[1], item[1].event)
                    )
            if running is None and computing is None:
                if not (self.pending or self.behind):
                    return
                batch = self._take()
                follow_first, self.behind = self.behind, False
                await self._commit_and_publish(batch, follow_first)
                chain = (self.live.state, self.live.head)
                continue
            waits = {t for t in (running, computing) if t is not None}
            arrival = None
            if computing is None:  # an intent arriving now can be applied at once
                self.arrived.clear()
                arrival = asyncio.ensure_future(self.arrived.wait())
                waits.add(arrival)
            await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            if arrival is not None:
                arrival.cancel()
            if computing is not None and computing.done():
                item, t0 = computing_item
                task, computing, computing_item = computing, None, None
                if task.exception() is not None:
                    self._failed([item], task.exception())
                elif task.result().start is chain[0]:
                    prep = task.result()
                    ready.append(([item], prep, t0))
                    chain = (prep.state, prep.next_head)
                else:  # applied on a chain since dropped: apply it again
                    self.pending.appendleft(item)
            if running is not None and running.done():
                ok = self._publish_settled(running_batch, running)
                running, running_batch = None, []
                if not ok or (ready and ready[0][1].start is not self.live.state):
                    requeue = [it for items, _, _ in ready for it in items]
                    ready = []
                    self.pending.extendleft(reversed(requeue))
                    chain = (self.live.state, self.live.head)

    def _failed(self, batch, exc: Exception) -> None:
        log.error("commit failed", exc_info=exc)
        for client, sub, _t in batch:
            why, eid = f"server error: {exc}", sub.event.event_id
            client.enqueue(
                messages.dumps(messages.error("internal", why, ref=sub.ref, event_id=eid))
            )
        if self.live.head != self.audience.seq:
            self.audience.resync_all(self.live.head, self.live.state)

    async def _commit_and_publish(self, batch, follow_first: bool) -> None:
        task = asyncio.ensure_future(asyncio.to_thread(self._commit_sync, batch, follow_first))
        await asyncio.wait({task})
        self._publish_settled(batch, task)

    def _publish_settled(self, batch, task: asyncio.Future) -> bool:
        """Broadcast what a commit thread built; False when it failed or anything did not go
        as prepared (so a batch prepared on top of it must be applied again)."""
        if task.exception() is not None:
            self._failed(batch, task.exception())
            return False
        followed, results, clean = task.result()
        resync = False
        for seq, state, text in followed:
            if seq != self.audience.seq + 1:
                resync = True
            self.audience.publish(seq, state, text)
        for (client, _sub, _t), (kind, payload) in zip(batch, results, strict=True):
            if kind in ("error", "duplicate"):
                client.enqueue(payload)
            elif kind == "event":
                seq, state, text = payload
                if seq != self.audience.seq + 1:  # another writer's events came first
                    resync = True
                self.audience.publish(seq, state, text)
        if resync or self.live.head != self.audience.seq:
            self.audience.resync_all(self.live.head, self.live.state)
        if self.snapshots_due and (self.snapshotter is None or self.snapshotter.done()):
            self.snapshotter = asyncio.create_task(self._snapshot_loop())
        return clean and not resync and not followed

    async def _snapshot_loop(self) -> None:
        """Write due snapshots in the background, after their events were broadcast, each
        step in a moment the document is idle: encoding competes with the engine for the
        interpreter, and the write's transaction holds SQLite's one write lock, which the
        next append would wait for."""
        while self.snapshots_due:
            due = list(self.snapshots_due)
            self.snapshots_due.clear()
            for seq, h, state in due:
                try:
                    await self._idle()
                    data = await asyncio.to_thread(state_to_bytes, state)
                    await self._idle()
                    await asyncio.to_thread(self.live.write_snapshot, seq, h, state, data)
                except Exception:  # a snapshot is a cache; the log is the truth
                    log.exception("snapshot failed")

    def _commit_sync(self, batch, follow_first: bool = False):
        """In a worker thread: fold in other writers' events (when told there are some), commit
        the batch (:func:`commit`, retrying on conflicts), build each broadcast or error text."""
        t_start = time.perf_counter()
        followed: list[Followed] = self.live.follow() if follow_first else []
        outcomes = []
        if batch:
            expected = batch[0][1].expected_seq if len(batch) == 1 else None
            events = [sub.event for _, sub, _ in batch]
            outcomes = self.live.commit(events, expected, followed, time_limit=ENGINE_DEADLINE)
        return self._built(batch, followed, outcomes, t_start, clean=False)

    def _settle_sync(self, batch, prep: Prepared, t_start: list[float]):
        """In a worker thread: append a prepared batch; if the head moved or some intents were
        retries, commit it the careful way instead. Then build the broadcasts."""
        followed: list[Followed] = []
        try:
            outcomes, clean = self.live.settle(prep, followed), True
        except (SeqConflict, PartlyStored, EventIdConflict):
            # Nothing was stored and ``live`` is as it was: the careful path, from its head.
            outcomes = self.live.commit(prep.events, None, followed, time_limit=ENGINE_DEADLINE)
            clean = False
        return self._built(batch, followed, outcomes, t_start, clean=clean)

    def _built(self, batch, followed, outcomes, t_start: float | list[float], *, clean: bool):
        """The other writers' broadcasts ``[(seq, State, text)]``, one ``(kind, payload)`` per
        intent, and whether everything went as prepared (no retry, no other writer).
        ``t_start``: when the batch began (or, per intent, when its compute began)."""
        self.snapshots_due.extend(self.live.due_snapshots(outcomes))
        clean = clean and not any(o.duplicate for o in outcomes)
        t_done = time.perf_counter()
        broadcasts = [followed_broadcast(self.live.base, f) for f in followed]
        results: list[tuple[str, Any]] = []
        starts = t_start if isinstance(t_start, list) else [t_start] * len(batch)
        for (_, sub, t_recv), o, t_start in zip(batch, outcomes, starts, strict=True):
            if o.error is not None:
                err = messages.error_for(o.error, sub.ref, sub.event.event_id)
                results.append(("error", messages.dumps(err)))
            elif o.duplicate:
                results.append(("duplicate", messages.duplicate(o.stored.to_dict(), sub.ref)))
            else:
                # An event that leaves the drawing as it is (plot.*) is broadcast like any
                # other, with no diff.
                diff = o.encoded
                if o.diff is not None and (diff is None or o.state_hash != o.stored.state_hash):
                    diff = encoding.encode_diff(
                        self.live.base, o.before, o.after, o.diff, o.stored.state_hash
                    )
                spent = messages.timing(
                    compute_ms=o.compute_ms,
                    received=t_recv,
                    started=t_start,
                    stored=t_done,
                    built=time.perf_counter(),
                    batch=len(batch),
                )
                msg = messages.event_message(o.stored.to_dict(), diff, o.report, spent)
                results.append(("event", (o.stored.seq, o.after, messages.dumps(msg))))
        return broadcasts, results, clean

    async def _idle(self, most: float = SNAPSHOT_IDLE_WAIT) -> None:
        """Return once no intent waits or is being committed (or after ``most`` s)."""
        deadline = time.monotonic() + most
        while (self.pending or self.running()) and time.monotonic() < deadline:
            await asyncio.sleep(SNAPSHOT_IDLE_POLL)


def _compute(live: LiveDocument, start: State, head: int, event) -> Prepared:
    """The compute stage for one intent: apply it (with its state hash) and build its
    broadcast diff, all while the previous batch is being appended."""
    p = live.apply_batch([event], start=(start, head), time_limit=ENGINE_DEADLINE)
    for o in p.outcomes:
        if o.error is None and o.diff is not None:
            o.encoded = encoding.encode_diff(live.base, o.before, o.after, o.diff, o.state_hash)
    return p


def _joined(ready: list[tuple[list, Prepared, float]]) -> tuple[list, Prepared, list[float]]:
    """Intents applied one after another (each Prepared starting where the last one ended) as
    one batch to append: the items, one Prepared, and each intent's compute start."""
    items = [it for its, _, _ in ready for it in its]
    first, last = ready[0][1], ready[-1][1]
    events, outcomes, good, starts = [], [], [], []
    for its, p, t0 in ready:
        good.extend(len(events) + i for i in p.good)
        events.extend(p.events)
        outcomes.extend(p.outcomes)
        starts.extend([t0] * len(its))
    return items, Prepared(events, first.head, first.start, outcomes, good, last.state), starts


def followed_broadcast(base: Base, f: Followed) -> tuple[int, State, str]:
    """The broadcast of an event another process appended (as its own hub sent it, less the
    timing, which was that hub's)."""
    diff = None
    if f.diff is not None:
        diff = encoding.encode_diff(base, f.before, f.after, f.diff, f.event.state_hash)
    return (
        f.event.seq,
        f.after,
        messages.dumps(messages.event_message(f.event.to_dict(), diff, f.report)),
    )
