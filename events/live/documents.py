"""The hub's open documents: one :class:`~events.live.channel.Channel` per document, opened
on first use (its log replayed in a worker thread), closed when nobody has used it for a while,
and told when another hub process appended to it (:mod:`events.live.fanout`: a notification,
or the poll of the heads that backs it up).
"""

from __future__ import annotations

import asyncio
import gc
import logging
import time
from collections.abc import Mapping
from typing import Any

from engine.cache import EngineCache
from events.live import memory
from events.live.channel import Channel
from events.live.fanout import behind
from events.live.settings import DEFAULTS, HubSettings
from events.live_document import LiveDocument
from events.replay import SNAPSHOT_EVERY
from events.store import CreatedDocument, Store

log = logging.getLogger("brushgraph.hub")

#: Bytes of the hub's engine cache (Bases, Freehand maps, indexes, faces of its documents).
ENGINE_CACHE_BYTES = 768 * 2**20
#: Seconds between checks for idle channels to close.
EVICT_CHECK_INTERVAL = 5.0
#: Seconds the bounded wait for catching up to a resuming client's seq may take.
CATCH_UP_TIMEOUT = 5.0
#: Seconds between checks while catching up.
CATCH_UP_POLL = 0.01
#: Documents whose preset is remembered (:meth:`Documents.preset`; each a few bytes).
PRESET_MEMORY = 65536
#: Non-empty once the process's heap was frozen (:func:`settle_heap`).
_HEAP_SETTLED: list[bool] = []


def settle_heap() -> None:
    """Once, when the first document is open (the engine and its kernels loaded): move every
    object alive to the collector's permanent generation. A full collection walks every
    tracked object; with the engine's modules that took 0.1-0.7 s with the loop stopped, every
    few long strokes (each parsed stroke is thousands of lists). Frozen objects are never
    collected as cycles, so this is done once per process, not per document (nor per server,
    when a process runs several)."""
    if not _HEAP_SETTLED:
        _HEAP_SETTLED.append(True)
        gc.collect()
        gc.freeze()


class Documents:
    """The open documents of one hub on ``store``; ``channels`` by doc id.

    Of the hub's :class:`~events.live.settings.HubSettings` it uses ``limits``, the
    documents' ``cache_dir`` and ``snapshot_every``, ``max_pending``, when a document nobody
    uses is closed (``channel_idle_timeout``, ``max_idle_channels``) and ``poll_interval``.
    """

    def __init__(self, store: Store, settings: HubSettings = DEFAULTS):
        self.store, self.limits = store, settings.limits
        self.cache_dir = settings.cache_dir
        every = settings.snapshot_every
        self.snapshot_every = SNAPSHOT_EVERY if every is None else every
        self.max_pending = settings.max_pending
        self.channel_idle_timeout = settings.channel_idle_timeout
        self.max_idle_channels = settings.max_idle_channels
        self.poll_interval = settings.poll_interval
        # one bounded cache for every open document's Base and what the brushes derive from it
        self.engine_cache = EngineCache(ENGINE_CACHE_BYTES)
        self.channels: dict[str, Channel] = {}
        self._opening: dict[str, asyncio.Task] = {}
        self._presets: dict[str, str | None] = {}

    # -- opening and creating

    async def open(self, doc_id: str) -> Channel:
        """The document's channel, opened (replayed in a worker thread) if it is not open;
        raises what :class:`~events.live_document.LiveDocument` raises (DocumentNotFound,
        ReplayError)."""
        ch = self.channels.get(doc_id)
        if ch is not None:
            ch.touch()
            return ch
        task = self._opening.get(doc_id)
        if task is None:
            task = asyncio.create_task(
                asyncio.to_thread(
                    LiveDocument,
                    self.store,
                    doc_id,
                    cache_dir=self.cache_dir,
                    snapshot_every=self.snapshot_every,
                    engine_cache=self.engine_cache,
                )
            )
            self._opening[doc_id] = task
        try:
            live = await task
        finally:
            self._opening.pop(doc_id, None)
        ch = self.channels.get(doc_id)
        if ch is None:
            ch = self._add(live)
            # Appends announced while the replay ran found no channel to tell.
            ch.commits.follow()
        ch.touch()
        return ch

    def create(
        self, image: bytes, params: Mapping[str, Any], **document: Any
    ) -> tuple[LiveDocument, CreatedDocument]:
        """Prepare ``image`` and store it as a new document (in the calling thread: a worker);
        ``document``: title, author, media_type, preset. :meth:`adopt` then opens it."""
        return LiveDocument.create(
            self.store,
            image,
            params=params,
            cache_dir=self.cache_dir,
            snapshot_every=self.snapshot_every,
            engine_cache=self.engine_cache,
            **document,
        )

    def preset(self, doc_id: str) -> str | None:
        """The preset ``doc_id`` was created with (None: the plain drawing), from its
        ``document.created`` payload; it never changes, so it is read once per document."""
        if doc_id not in self._presets:
            if len(self._presets) >= PRESET_MEMORY:
                self._presets.clear()
            first = self.store.read(doc_id, 0, to_seq=1)
            self._presets[doc_id] = first[0].payload.get("preset") if first else None
        return self._presets[doc_id]

    def adopt(self, live: LiveDocument) -> Channel:
        """Open a document just created here (:meth:`create`)."""
        ch = self.channels.get(live.doc_id) or self._add(live)
        ch.touch()
        return ch

    def _add(self, live: LiveDocument) -> Channel:
        ch = self.channels[live.doc_id] = Channel(live, self.limits, self.max_pending)
        settle_heap()
        return ch

    # -- closing

    async def evict_idle_forever(self) -> None:
        """Forever: close the channels of documents nobody has open (see :meth:`evict_idle`)."""
        while True:
            await asyncio.sleep(EVICT_CHECK_INTERVAL)
            self.evict_idle()

    def evict_idle(self, now: float | None = None) -> list[str]:
        """Drop the channels nobody is connected to and nothing is running on, once idle for
        ``channel_idle_timeout`` seconds, and beyond ``max_idle_channels`` the least recently
        used; returns their doc ids. A document is reopened (from its snapshots) when
        someone asks for it again."""
        now = time.monotonic() if now is None else now
        idle = [ch for ch in self.channels.values() if ch.idle()]
        idle.sort(key=lambda ch: ch.last_used)
        excess = len(idle) - self.max_idle_channels
        gone = []
        for i, ch in enumerate(idle):
            if i < excess or now - ch.last_used > self.channel_idle_timeout:
                del self.channels[ch.doc_id]
                gone.append(ch.doc_id)
        if gone:
            log.info("closed %d idle documents", len(gone))
            asyncio.get_running_loop().run_in_executor(None, memory.release)
        return gone

    # -- other processes' appends (events.live.fanout)

    def note_head(self, doc_id: str, seq: int) -> None:
        """The store's head of ``doc_id`` is at least ``seq``: catch up if that is news."""
        ch = self.channels.get(doc_id)
        if ch is not None and behind(seq, max(ch.seq, ch.live.head)):
            ch.commits.follow()

    def check_all(self) -> None:
        """After a (re)connected LISTEN: anything may have gone unannounced meanwhile."""
        for ch in self.channels.values():
            ch.commits.follow()

    async def caught_up(self, ch: Channel, seq: int, timeout: float = CATCH_UP_TIMEOUT) -> None:
        """Wait (bounded) until ``ch`` has published ``seq``, if the store has it."""
        ch.commits.follow()
        deadline = time.monotonic() + timeout
        while ch.seq < seq and time.monotonic() < deadline:
            if not ch.commits.behind and not ch.commits.running():
                head = await asyncio.to_thread(self.store.head, ch.doc_id)
                if head < seq:
                    return  # a seq the store does not have: the full state will do
                ch.commits.follow()
            await asyncio.sleep(CATCH_UP_POLL)

    async def poll_forever(self) -> None:
        """The fallback to notifications (and all there is between processes on SQLite)."""
        while True:
            await asyncio.sleep(self.poll_interval)
            if not self.channels:
                continue
            try:
                heads = await asyncio.to_thread(self.store.heads, list(self.channels))
            except Exception:  # the database may be restarting; poll again
                log.warning("polling document heads failed", exc_info=True)
                continue
            for doc_id, head in heads.items():
                self.note_head(doc_id, head)
