"""The hub's per-connection and per-document state: a client's bounded send queue and writer,
and a document's channel (its LiveDocument, subscribers, and what was last published).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque

from websockets.asyncio.server import ServerConnection, broadcast
from websockets.exceptions import ConnectionClosed

from engine.core import State
from events.live import encoding, messages
from events.live.commit import Committer
from events.live.session import Limits, Session
from events.live_document import LiveDocument

log = logging.getLogger("brushgraph.hub")

#: Seconds between checks of a lagging client's socket buffer before its resync is sent.
RESYNC_DRAIN_POLL = 0.02


class Client:
    """A joined or joining websocket: its session, bounded send queue and writer task."""

    def __init__(self, ws: ServerConnection, session: Session):
        self.ws, self.session = ws, session
        self.queue: deque[str] = deque()
        self.queued_bytes = 0
        self.wake = asyncio.Event()
        self.drained = asyncio.Event()
        self.drained.set()
        self.lagging = False
        self.sending = False  # the writer is inside ws.send (its frame may not be out yet)
        self.lag_since = 0.0
        self.resyncs = 0
        self.channel: Channel | None = None
        self.cursor: tuple[float, float] | None = None
        self.greeted = False  # a well-formed hello arrived (its token is being checked)

    def info(self) -> dict:
        """This client as the others see it."""
        return messages.peer_info(self.session, self.cursor)

    def write_buffer(self) -> int:
        t = self.ws.transport
        return t.get_write_buffer_size() if t is not None and not t.is_closing() else 0

    def writable(self, size: int) -> bool:
        """Whether a message of ``size`` bytes may be written to the socket at once: nothing
        queued or being sent before it (order), and room in the limits (else :meth:`enqueue`
        decides between queueing and marking the client lagging)."""
        if self.lagging or self.queue or self.sending:
            return False
        buffered = self.write_buffer()
        return buffered == 0 or buffered + size <= self.session.limits.send_queue_bytes

    def enqueue(self, text: str, *, droppable: bool = False) -> None:
        """Queue ``text`` without ever waiting. Over the limit: drop it (``droppable``, e.g. a
        cursor) or mark the client lagging (it will get a resync instead of what it missed)."""
        if self.lagging:
            return
        lim = self.session.limits
        over = (
            len(self.queue) >= lim.send_queue_messages
            or self.queued_bytes + self.write_buffer() + len(text) > lim.send_queue_bytes
        )
        # A lone message always goes (a big welcome must not count as lagging).
        if over and (self.queue or self.write_buffer() > 0):
            if droppable:
                return
            self.lagging, self.lag_since = True, time.monotonic()
            self.queue.clear()
            self.queued_bytes = 0
            self.wake.set()
            log.info("client %s lagging: queue dropped, resync pending", self.session.peer)
            return
        self.queue.append(text)
        self.queued_bytes += len(text)
        self.drained.clear()
        self.wake.set()

    async def writer(self) -> None:
        try:
            while True:
                await self.wake.wait()
                self.wake.clear()
                while self.queue:
                    text = self.queue.popleft()
                    self.queued_bytes -= len(text)
                    self.sending = True
                    try:
                        await self.ws.send(text)
                    except UnicodeEncodeError:
                        # The hub refuses invalid Unicode at the edge; should a text still hold
                        # some, it is this message that is lost, not the connection.
                        log.error("dropped an unencodable message to %s", self.session.peer)
                    finally:
                        self.sending = False
                if self.lagging:
                    await self._resync()
                if not self.queue:
                    self.drained.set()
        except ConnectionClosed:
            pass
        finally:
            self.drained.set()

    async def _resync(self) -> None:
        low = self.session.limits.send_queue_bytes // 4
        while self.write_buffer() > low:
            await asyncio.sleep(RESYNC_DRAIN_POLL)
        ch = self.channel
        if ch is None:
            self.lagging = False
            return
        # Taken and un-flagged in one step of the loop: every later broadcast has a later seq.
        text = messages.resync(ch.state_dict())
        self.lagging = False
        self.resyncs += 1
        await self.ws.send(text)


class Channel:
    """An open document: the LiveDocument, its subscribers, and what was last published."""

    def __init__(self, live: LiveDocument, limits: Limits, max_pending: int):
        self.live = live
        self.base = live.base
        self.doc_id = live.doc_id
        self.clients: dict[str, Client] = {}
        # The published State (what subscribers have been told), updated only in the loop.
        self.seq: int = live.head
        self.state: State = live.state
        self.buffer: deque[tuple[int, str]] = deque(maxlen=limits.replay_buffer)
        self._base_text: str | None = None
        self._state_cache: tuple[int, dict] | None = None
        self.last_used = time.monotonic()
        # Its commit pipeline, publishing here (composed, as websockets composes a Protocol).
        self.commits = Committer(live, self, max_pending)

    def touch(self) -> None:
        """Someone opened, joined or left the document: its idle time starts again."""
        self.last_used = time.monotonic()

    def idle(self) -> bool:
        """Nobody is connected and nothing runs or waits on the document: it may be closed."""
        return not self.clients and self.commits.idle()

    @property
    def base_text(self) -> str:
        if self._base_text is None:
            self._base_text = messages.dumps(encoding.encode_base(self.base))
        return self._base_text

    def state_dict(self) -> dict:
        if self._state_cache is None or self._state_cache[0] != self.seq:
            self._state_cache = (self.seq, encoding.encode_state(self.base, self.state, self.seq))
        return self._state_cache[1]

    def missed_since(self, last_seq: int) -> list[str] | None:
        """The broadcasts after ``last_seq``, or None when the buffer no longer has them all."""
        if last_seq > self.seq:
            return None
        if last_seq == self.seq:
            return []
        if not self.buffer or self.buffer[0][0] > last_seq + 1:
            return None
        return [text for seq, text in self.buffer if seq > last_seq]

    def publish(self, seq: int, state: State, text: str) -> None:
        """Send a broadcast to every subscriber. Clients with nothing queued get it written
        to their sockets in this step of the loop, all at once (websockets' ``broadcast``:
        the message encoded once, no writer task to wake per client, as fast as a bare
        broadcast); the others get it queued behind what they are still being sent."""
        self.seq, self.state = seq, state
        self.buffer.append((seq, text))
        now: list[ServerConnection] = []
        for c in list(self.clients.values()):
            if c.writable(len(text)):
                now.append(c.ws)
            else:
                c.enqueue(text)
        if now:
            broadcast(now, text)

    def resync_all(self, seq: int, state: State) -> None:
        """Publish the State after ``seq`` to everyone afresh, dropping the replay buffer (its
        broadcasts no longer lead there one by one)."""
        self.seq, self.state = seq, state
        self.buffer.clear()
        text = messages.resync(self.state_dict())
        for c in self.clients.values():
            c.enqueue(text)

    def others(self, peer: str):
        return [c for p, c in self.clients.items() if p != peer]

    def peers(self) -> list[dict]:
        return [c.info() for c in self.clients.values()]
