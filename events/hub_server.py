"""The live hub's I/O layer: one asyncio process, one port, websockets for everything.

- ``/ws/<doc_id>``: the websocket channel of a document; every message goes through
  :func:`events.hub.handle` and the effects it returns are carried out here (the store, the
  engine through :class:`events.replay.LiveDocument`, broadcasting).
- everything else is plain HTTP answered from websockets' ``process_request``: the browser
  client's static files (``clients/web``) and the exported event schema, ``POST /api/documents``
  (the image as the body) to create a document, and the downloads (SVG, stroke JSON, G-code).

websockets' HTTP parser refuses request bodies (a handshake has none), so :class:`_Connection`
swaps in a request parser that also reads a bounded ``Content-Length`` body; the rest of the
library is used as it is.

Back-pressure: ``broadcast`` never awaits a client. Each client has a bounded queue drained by
its own writer task; when the queue plus the socket's transport write buffer passes the limit
(websockets' keepalive does not notice a reader that stopped, and ``broadcast()`` has no
back-pressure), the client is marked lagging, its queue dropped, and once its buffer drains it
gets a ``resync`` snapshot; a client stalled longer than ``stall_timeout`` is disconnected.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import itertools
import json
import logging
import mimetypes
import re
import socket
import time
from collections import deque
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed, InvalidMessage
from websockets.http11 import Request, Response, parse_headers, parse_line
from websockets.protocol import Protocol

from engine.document import State, render_svg
from engine.errors import BrushgraphError, InputError
from events import hub
from events.fanout import POLL_INTERVAL, behind, listen, listen_conninfo
from events.hub_commit import Prepared, commit, due_snapshots, prepare, settle, write_snapshots
from events.replay import Followed, LiveDocument
from events.schema import SCHEMA_JSON_PATH, EventValidationError
from events.store import DocumentNotFound, EventIdConflict, PartlyStored, SeqConflict, Store

log = logging.getLogger("brushgraph.hub")

WEB_DIR = Path(__file__).resolve().parent.parent / "clients" / "web"
#: Browsers on this machine, any port: the default Origin allow-list (no Origin: non-browser).
LOCAL_ORIGINS: tuple = (re.compile(r"^https?://(localhost|127\.0\.0\.1|\[::1\])(:\d+)?$"), None)
MAX_UPLOAD_BYTES = 40 * 1024 * 1024
#: Most intents committed in one transaction.
MAX_BATCH = 64
#: Most intents waiting for the engine per document (beyond: the error ``busy``).
MAX_PENDING = 4096
_DOC_PATH = re.compile(r"^/api/documents/([0-9a-f-]{36})(/[a-z.]+)?$")
_WS_PATH = re.compile(r"^/ws/([0-9a-f-]{36})$")


# --- HTTP with a body (websockets' parser refuses one) ------------------------------------------


def _parse_request_with_body(protocol: Protocol, max_body: int):
    """Replacement for ServerProtocol.parse: the request line, headers, then a bounded body
    (kept as ``request.body``), then websockets' own frame parser."""
    reader = protocol.reader
    try:
        line = yield from parse_line(reader.read_line)
        method, path, version = line.split(b" ", 2)
        if version not in (b"HTTP/1.1", b"HTTP/1.0"):
            raise ValueError(f"unsupported protocol {version!r}")
        headers = yield from parse_headers(reader.read_line)
        if "Transfer-Encoding" in headers:
            raise ValueError("transfer codings are not supported; send Content-Length")
        lengths = set(headers.get_all("Content-Length"))
        if len(lengths) > 1:
            raise ValueError("conflicting Content-Length headers")
        n = int(lengths.pop()) if lengths else 0
        if n < 0:
            raise ValueError("negative Content-Length")
        too_big = n > max_body
        body = b"" if too_big or n == 0 else bytes((yield from reader.read_exact(n)))
    except Exception as exc:  # noqa: BLE001 (mirrors websockets: any parse failure ends here)
        protocol.handshake_exc = InvalidMessage("did not receive a valid HTTP request")
        protocol.handshake_exc.__cause__ = exc
        protocol.send_eof()
        protocol.parser = protocol.discard()
        next(protocol.parser)
        yield
        return
    request = Request(path.decode("ascii"), headers, method.decode("ascii"), version.decode())
    request.body = body  # type: ignore[attr-defined]
    request.body_too_large = too_big  # type: ignore[attr-defined]
    protocol.events.append(request)
    yield from Protocol.parse(protocol)


class _Connection(ServerConnection):
    max_body = MAX_UPLOAD_BYTES

    def __init__(self, protocol, *args, **kwargs):
        # No data has reached the protocol yet, so restarting its parser is safe.
        protocol.parser = _parse_request_with_body(protocol, self.max_body)
        next(protocol.parser)
        super().__init__(protocol, *args, **kwargs)


def _error_for(exc: Exception, ref: Any) -> dict:
    """The typed protocol error for a failed commit."""
    if isinstance(exc, SeqConflict):
        return hub.error("stale", str(exc), ref=ref, head=exc.head)
    if isinstance(exc, EventIdConflict):
        return hub.error("event_id_conflict", str(exc), ref=ref)
    if isinstance(exc, EventValidationError):
        return hub.error("invalid_event", str(exc), ref=ref, field=exc.field)
    if isinstance(exc, InputError):
        return hub.error("rejected", str(exc), ref=ref)
    return hub.error("internal", str(exc), ref=ref)


def _response(status: int, body: bytes | str, content_type: str, **headers: str) -> Response:
    data = body.encode("utf-8") if isinstance(body, str) else body
    h = Headers()
    h["Content-Type"] = content_type
    h["Content-Length"] = str(len(data))
    h["Connection"] = "close"
    h["X-Content-Type-Options"] = "nosniff"
    for k, v in headers.items():
        h[k.replace("_", "-")] = v
    return Response(status, http.HTTPStatus(status).phrase, h, data)


def _json_response(status: int, obj: Any, **headers: str) -> Response:
    return _response(status, json.dumps(obj), "application/json", **headers)


def _http_error(status: int, code: str, message: str) -> Response:
    return _json_response(status, {"error": code, "message": message})


# --- per-connection and per-document state ----------------------------------------------------


class _Client:
    """A joined or joining websocket: its session, bounded send queue and writer task."""

    def __init__(self, ws: ServerConnection, session: hub.Session, server: HubServer):
        self.ws, self.session, self.server = ws, session, server
        self.queue: deque[str] = deque()
        self.queued_bytes = 0
        self.wake = asyncio.Event()
        self.drained = asyncio.Event()
        self.drained.set()
        self.lagging = False
        self.lag_since = 0.0
        self.resyncs = 0
        self.channel: _Channel | None = None
        self.cursor: tuple[float, float] | None = None

    def write_buffer(self) -> int:
        t = self.ws.transport
        return t.get_write_buffer_size() if t is not None and not t.is_closing() else 0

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
                    await self.ws.send(text)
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
            await asyncio.sleep(0.02)
        ch = self.channel
        if ch is None:
            self.lagging = False
            return
        # Taken and un-flagged in one step of the loop: every later broadcast has a later seq.
        text = hub.dumps({"type": "resync", "state": ch.state_dict()})
        self.lagging = False
        self.resyncs += 1
        await self.ws.send(text)


class _Channel:
    """An open document: the LiveDocument, its subscribers, and what was last published."""

    def __init__(self, live: LiveDocument, limits: hub.Limits):
        self.live = live
        self.base = live.base
        self.doc_id = live.doc_id
        self.pending: deque[tuple[_Client, hub.Submit, float]] = deque()
        # Another process appended (a notification or the poll said so): the committer folds
        # those events in and broadcasts them.
        self.behind = False
        self.arrived = asyncio.Event()  # set by each new intent (wakes a pipelined committer)
        self.committer: asyncio.Task | None = None
        self.snapshots_due: list = []
        self.snapshotter: asyncio.Task | None = None
        self.clients: dict[str, _Client] = {}
        # The published State (what subscribers have been told), updated only in the loop.
        self.seq: int = live.head
        self.state: State = live.state
        self.buffer: deque[tuple[int, str]] = deque(maxlen=limits.replay_buffer)
        self._base_text: str | None = None
        self._state_cache: tuple[int, dict] | None = None

    @property
    def base_text(self) -> str:
        if self._base_text is None:
            self._base_text = hub.dumps(hub.encode_base(self.base))
        return self._base_text

    def state_dict(self) -> dict:
        if self._state_cache is None or self._state_cache[0] != self.seq:
            self._state_cache = (self.seq, hub.encode_state(self.base, self.state, self.seq))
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
        self.seq, self.state = seq, state
        self.buffer.append((seq, text))
        for c in list(self.clients.values()):
            c.enqueue(text)

    def others(self, peer: str):
        return [c for p, c in self.clients.items() if p != peer]

    def peers(self) -> list[dict]:
        return [_peer(c) for c in self.clients.values()]


def _followed_broadcast(ch: _Channel, f: Followed) -> tuple[int, State, str]:
    """The broadcast of an event another process appended (as its own hub sent it, less the
    timing, which was that hub's)."""
    diff = None
    if f.diff is not None:
        diff = hub.encode_diff(ch.base, f.before, f.after, f.diff, f.event.state_hash)
    return f.event.seq, f.after, hub.dumps(hub.event_message(f.event.to_dict(), diff, f.report))


def _peer(c: _Client) -> dict:
    s = c.session
    return {
        "peer": s.peer,
        "name": s.name,
        "colour": s.colour,
        "access": s.access,
        "cursor": list(c.cursor) if c.cursor else None,
    }


# --- the server ----------------------------------------------------------------------------------


class HubServer:
    """The hub on one Store. ``await start(host, port)``, then ``await close()``.

    ``origins``: allowed ``Origin`` values (strings, compiled regexes, ``None`` for clients that
    send none); default: any port on localhost.
    """

    def __init__(
        self,
        store: Store,
        *,
        static_dir: str | Path = WEB_DIR,
        origins: tuple | list | None = None,
        limits: hub.Limits | None = None,
        cache_dir: str | Path | None = None,
        snapshot_every: int = 100,
        default_max_side: int = 512,
        max_upload_bytes: int = MAX_UPLOAD_BYTES,
        max_pending: int = MAX_PENDING,
        poll_interval: float = POLL_INTERVAL,
    ):
        self.store = store
        self.static_dir = Path(static_dir).resolve()
        self.origins = tuple(origins) if origins is not None else LOCAL_ORIGINS
        self.limits = limits or hub.Limits()
        self.cache_dir = cache_dir
        self.snapshot_every = snapshot_every
        self.default_max_side = default_max_side
        self.max_upload_bytes = max_upload_bytes
        self.max_pending = max_pending
        self.channels: dict[str, _Channel] = {}
        self._opening: dict[str, asyncio.Task] = {}
        self._peer_ids = itertools.count(1)
        self.poll_interval = poll_interval
        self.server: Server | None = None
        self._tasks: list[asyncio.Task] = []

    # -- lifecycle

    async def start(self, host: str = "127.0.0.1", port: int = 8765) -> HubServer:
        conn_cls = type("_Conn", (_Connection,), {"max_body": self.max_upload_bytes})
        self.server = await serve(
            self._handler,
            host,
            port,
            process_request=self._process_request,
            origins=list(self.origins),
            max_size=self.limits.hard_max_bytes,
            # permessage-deflate compresses every broadcast once per client: for a 40 KB λ diff
            # to 50 clients that was ~300 ms of CPU per event here. Off: CPU over bandwidth.
            compression=None,
            open_timeout=120,
            create_connection=conn_cls,
            server_header="brushgraph",
        )
        self._tasks = [asyncio.create_task(self._watch()), asyncio.create_task(self._poll())]
        conninfo = listen_conninfo(self.store.url)
        if conninfo is not None:
            self._tasks.append(
                asyncio.create_task(listen(conninfo, self._note_head, self._check_all))
            )
        return self

    @property
    def port(self) -> int:
        assert self.server is not None
        return self.server.sockets[0].getsockname()[1]

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        if self.server is not None:
            self.server.close()
            await self.server.wait_closed()

    async def serve_forever(self) -> None:
        assert self.server is not None
        await self.server.serve_forever()

    async def _watch(self) -> None:
        """Drop clients stalled longer than stall_timeout (their writer is stuck in a send)."""
        while True:
            await asyncio.sleep(0.25)
            now = time.monotonic()
            for ch in list(self.channels.values()):
                for c in list(ch.clients.values()):
                    if c.lagging and now - c.lag_since > c.session.limits.stall_timeout:
                        log.info("dropping stalled client %s", c.session.peer)
                        ch.clients.pop(c.session.peer, None)
                        if c.ws.transport is not None:
                            c.ws.transport.abort()

    # -- other processes' appends (events.fanout)

    def _note_head(self, doc_id: str, seq: int) -> None:
        """The store's head of ``doc_id`` is at least ``seq``: catch up if that is news."""
        ch = self.channels.get(doc_id)
        if ch is not None and behind(seq, max(ch.seq, ch.live.head)):
            self._follow(ch)

    def _follow(self, ch: _Channel) -> None:
        ch.behind = True
        if ch.committer is None or ch.committer.done():
            ch.committer = asyncio.create_task(self._commit_loop(ch))

    def _check_all(self) -> None:
        """After a (re)connected LISTEN: anything may have gone unannounced meanwhile."""
        for ch in self.channels.values():
            self._follow(ch)

    async def _poll(self) -> None:
        """The fallback to notifications (and all there is between processes on SQLite)."""
        while True:
            await asyncio.sleep(self.poll_interval)
            if not self.channels:
                continue
            try:
                heads = await asyncio.to_thread(self.store.heads, list(self.channels))
            except Exception:  # noqa: BLE001 (the database may be restarting; poll again)
                log.warning("polling document heads failed", exc_info=True)
                continue
            for doc_id, head in heads.items():
                self._note_head(doc_id, head)

    async def _open_channel(self, doc_id: str) -> _Channel:
        ch = self.channels.get(doc_id)
        if ch is not None:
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
                )
            )
            self._opening[doc_id] = task
        try:
            live = await task
        finally:
            self._opening.pop(doc_id, None)
        ch = self.channels.get(doc_id)
        if ch is None:
            ch = self.channels[doc_id] = _Channel(live, self.limits)
            # Appends announced while the replay ran found no channel to tell.
            self._follow(ch)
        return ch

    # -- websocket

    async def _handler(self, ws: ServerConnection) -> None:
        m = _WS_PATH.match(ws.request.path)
        doc_id = m.group(1)  # process_request refused any other path
        session = hub.Session(doc_id, f"p{next(self._peer_ids)}", self.limits)
        sock = ws.transport.get_extra_info("socket") if ws.transport else None
        if self.limits.socket_send_buffer and sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.limits.socket_send_buffer)
        client = _Client(ws, session, self)
        writer = asyncio.create_task(client.writer())
        loop = asyncio.get_running_loop()
        try:
            async for message in ws:
                effects, replies = hub.handle(message, session, now=loop.time())
                for reply in replies:
                    client.enqueue(hub.dumps(reply))
                for effect in effects:
                    if not await self._run(client, effect):
                        return
        except ConnectionClosed:
            pass
        finally:
            ch = client.channel
            if ch is not None and ch.clients.pop(session.peer, None) is not None:
                left = hub.dumps({"type": "presence", "state": "left", "peer": session.peer})
                for other in ch.clients.values():
                    other.enqueue(left, droppable=True)
            writer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await writer

    async def _refuse(self, client: _Client, code: str, message: str, close_code: int) -> bool:
        client.enqueue(hub.dumps(hub.error(code, message)))
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(client.drained.wait(), 5)
        await client.ws.close(close_code, code)
        return False

    async def _run(self, client: _Client, effect: hub.Effect) -> bool:
        """Carry out one effect; False ends the connection."""
        try:
            if isinstance(effect, hub.Join):
                return await self._join(client, effect)
            if isinstance(effect, hub.Submit):
                await self._submit(client, effect)
            elif isinstance(effect, hub.Presence):
                self._presence(client, effect)
            elif isinstance(effect, hub.History):
                await self._history(client, effect)
            elif isinstance(effect, hub.Regions):
                await self._regions(client, effect)
        except ConnectionClosed:
            raise
        except Exception as exc:  # never drop a connection for a server-side failure
            log.exception("effect %s failed", type(effect).__name__)
            ref = getattr(effect, "ref", None)
            client.enqueue(hub.dumps(hub.error("internal", f"server error: {exc}", ref=ref)))
        return True

    async def _join(self, client: _Client, j: hub.Join) -> bool:
        s = client.session
        access = await asyncio.to_thread(self.store.check_token, s.doc_id, j.token)
        if access is None:
            return await self._refuse(
                client, "unauthorized", "no valid token for this document", 4401
            )
        try:
            ch = await self._open_channel(s.doc_id)
        except DocumentNotFound:
            return await self._refuse(client, "not_found", f"no document {s.doc_id}", 4404)
        s.join(access, j.name, j.colour)
        # From here to the subscription there is no await: nothing can be published in between.
        missed = ch.missed_since(j.last_seq) if j.last_seq is not None else None
        welcome: dict[str, Any] = {
            "type": "welcome",
            "protocol": hub.PROTOCOL_VERSION,
            "doc_id": s.doc_id,
            "title": ch.live.document.title,
            "access": access,
            "you": {"peer": s.peer, "name": s.name, "colour": s.colour},
            "peers": ch.peers(),
            "seq": ch.seq,
            "base_id": ch.base.base_id,
            "resumed": missed is not None,
            "limits": {
                "max_message_bytes": s.limits.max_message_bytes,
                "rate": s.limits.rate,
                "burst": s.limits.burst,
            },
        }
        if missed is None:
            welcome["state"] = ch.state_dict()
        text = hub.dumps(welcome)
        if j.have_base != ch.base.base_id:
            text = text[:-1] + ',"base":' + ch.base_text + "}"
        client.enqueue(text)
        for m in missed or ():
            client.enqueue(m)
        client.channel = ch
        joined = hub.dumps({"type": "presence", "state": "joined", **_peer(client)})
        for other in ch.others(s.peer):
            other.enqueue(joined, droppable=True)
        ch.clients[s.peer] = client
        return True

    async def _submit(self, client: _Client, sub: hub.Submit) -> None:
        """Queue the intent; the channel's committer applies and appends queued intents together
        (group commit), in arrival order."""
        ch = client.channel
        assert ch is not None
        if len(ch.pending) >= self.max_pending:  # bounded: the engine is far behind
            err = hub.error("busy", f"{len(ch.pending)} intents are waiting", ref=sub.ref)
            err["event_id"] = sub.event.event_id
            client.enqueue(hub.dumps(err))
            return
        ch.pending.append((client, sub, time.perf_counter()))
        ch.arrived.set()
        if ch.committer is None or ch.committer.done():
            ch.committer = asyncio.create_task(self._commit_loop(ch))

    @staticmethod
    def _take(ch: _Channel) -> list[tuple[_Client, hub.Submit, float]]:
        """The next batch of pending intents; one pinned to an expected seq goes on its own."""
        batch: list[tuple[_Client, hub.Submit, float]] = []
        while ch.pending and len(batch) < MAX_BATCH:
            if ch.pending[0][1].expected_seq is not None and batch:
                break
            batch.append(ch.pending.popleft())
            if batch[-1][1].expected_seq is not None:
                break
        return batch

    async def _commit_loop(self, ch: _Channel) -> None:
        """Group commit, pipelined two deep: while one batch is being appended (the durable
        commit's fsync releases the GIL), the intents that arrived meanwhile are applied on the
        State that batch leads to; that next batch is appended once the first is stored, or
        applied again on the true head if the first did not go as prepared. Catching up on
        other writers and pinned intents take the unpipelined path."""
        running: asyncio.Task | None = None  # settling `current`
        current: tuple[list, Prepared, float] | None = None
        while True:
            if running is None:
                if not (ch.pending or ch.behind):
                    return
                batch = self._take(ch)
                follow_first, ch.behind = ch.behind, False
                pinned = bool(batch) and batch[0][1].expected_seq is not None
                if follow_first or pinned:
                    await self._commit_and_publish(ch, batch, follow_first)
                    continue
                t0 = time.perf_counter()
                prep = await self._prepare(ch, batch, ch.live.state, ch.live.head)
                if prep is None:
                    continue
                current = (batch, prep, t0)
                running = asyncio.create_task(asyncio.to_thread(self._settle_sync, ch, *current))
                continue
            nxt = None
            while not running.done():
                if nxt is None and ch.pending and not ch.behind:
                    if ch.pending[0][1].expected_seq is not None:
                        await asyncio.wait({running})
                        break
                    batch2 = self._take(ch)
                    t0 = time.perf_counter()
                    p = current[1]
                    prep2 = await self._prepare(ch, batch2, p.state, p.next_head)
                    if prep2 is not None:
                        nxt = (batch2, prep2, t0)
                    continue
                ch.arrived.clear()
                arrival = asyncio.ensure_future(ch.arrived.wait())
                await asyncio.wait({running, arrival}, return_when=asyncio.FIRST_COMPLETED)
                arrival.cancel()
            ok = self._publish_settled(ch, current[0], running)
            running = current = None
            if nxt is not None:
                if ok and ch.live.state is nxt[1].start and ch.live.head == nxt[1].head:
                    current = nxt
                    running = asyncio.create_task(
                        asyncio.to_thread(self._settle_sync, ch, *current)
                    )
                else:  # the State it was applied on is not the head: apply it again
                    ch.pending.extendleft(reversed(nxt[0]))

    async def _prepare(self, ch: _Channel, batch, start: State, head: int) -> Prepared | None:
        try:
            return await asyncio.to_thread(
                prepare, ch.base, start, head, [sub.event for _, sub, _ in batch]
            )
        except Exception as exc:  # noqa: BLE001 (answer every intent, never drop)
            self._failed(ch, batch, exc)
            return None

    def _failed(self, ch: _Channel, batch, exc: Exception) -> None:
        log.error("commit failed", exc_info=exc)
        for client, sub, _t in batch:
            err = hub.error("internal", f"server error: {exc}", ref=sub.ref)
            err["event_id"] = sub.event.event_id
            client.enqueue(hub.dumps(err))
        if ch.live.head != ch.seq:
            self._resync_all(ch)

    async def _commit_and_publish(self, ch: _Channel, batch, follow_first: bool) -> None:
        task = asyncio.ensure_future(asyncio.to_thread(self._commit_sync, ch, batch, follow_first))
        await asyncio.wait({task})
        self._publish_settled(ch, batch, task)

    def _publish_settled(self, ch: _Channel, batch, task: asyncio.Future) -> bool:
        """Broadcast what a commit thread built; False when it failed or anything did not go
        as prepared (so a batch prepared on top of it must be applied again)."""
        if task.exception() is not None:
            self._failed(ch, batch, task.exception())
            return False
        followed, results, clean = task.result()
        resync = False
        for seq, state, text in followed:
            if seq != ch.seq + 1:
                resync = True
            ch.publish(seq, state, text)
        for (client, _sub, _t), (kind, payload) in zip(batch, results, strict=True):
            if kind in ("error", "duplicate"):
                client.enqueue(payload)
            elif kind == "resync":
                resync = True
            elif kind == "event":
                seq, state, text = payload
                if seq != ch.seq + 1:  # another writer's events came first
                    resync = True
                ch.publish(seq, state, text)
        if resync or ch.live.head != ch.seq:
            self._resync_all(ch)
        if ch.snapshots_due and (ch.snapshotter is None or ch.snapshotter.done()):
            ch.snapshotter = asyncio.create_task(self._snapshot_loop(ch))
        return clean and not resync and not followed

    async def _snapshot_loop(self, ch: _Channel) -> None:
        """Write due snapshots in the background, after their events were broadcast."""
        while ch.snapshots_due:
            due = list(ch.snapshots_due)
            ch.snapshots_due.clear()
            try:
                await asyncio.to_thread(write_snapshots, ch.live, due)
            except Exception:  # noqa: BLE001 (a snapshot is a cache; the log stays the truth)
                log.exception("snapshot failed")

    def _commit_sync(self, ch: _Channel, batch, follow_first: bool = False):
        """In a worker thread: fold in other writers' events (when told there are some), commit
        the batch (:func:`commit`, retrying on conflicts), build each broadcast or error text."""
        t_start = time.perf_counter()
        followed: list[Followed] = ch.live.follow() if follow_first else []
        outcomes = []
        if batch:
            expected = batch[0][1].expected_seq if len(batch) == 1 else None
            outcomes = commit(ch.live, [sub.event for _, sub, _ in batch], expected, followed)
        return self._built(ch, batch, followed, outcomes, t_start, clean=False)

    def _settle_sync(self, ch: _Channel, batch, prep: Prepared, t_start: float):
        """In a worker thread: append a prepared batch; if the head moved or some intents were
        retries, commit it the careful way instead. Then build the broadcasts."""
        followed: list[Followed] = []
        try:
            outcomes, clean = settle(ch.live, prep, followed), True
        except (SeqConflict, PartlyStored, EventIdConflict):
            # Nothing was stored and ``live`` is as it was: the careful path, from its head.
            outcomes, clean = commit(ch.live, prep.events, None, followed), False
        return self._built(ch, batch, followed, outcomes, t_start, clean=clean)

    def _built(self, ch: _Channel, batch, followed, outcomes, t_start: float, *, clean: bool):
        """The other writers' broadcasts ``[(seq, State, text)]``, one ``(kind, payload)`` per
        intent, and whether everything went as prepared (no retry, no other writer)."""
        ch.snapshots_due.extend(due_snapshots(ch.live, outcomes))
        clean = clean and not any(o.duplicate for o in outcomes)
        t_done = time.perf_counter()
        broadcasts = [_followed_broadcast(ch, f) for f in followed]
        results: list[tuple[str, Any]] = []
        for (_, sub, t_recv), o in zip(batch, outcomes, strict=True):
            if o.error is not None:
                err = _error_for(o.error, sub.ref)
                err["event_id"] = sub.event.event_id
                results.append(("error", hub.dumps(err)))
            elif o.duplicate:
                msg = hub.event_message(o.stored.to_dict(), None, None)
                msg["duplicate"] = True
                if sub.ref is not None:
                    msg["ref"] = sub.ref
                results.append(("duplicate", hub.dumps(msg)))
            elif o.diff is None:
                results.append(("resync", None))
            else:
                diff = hub.encode_diff(ch.base, o.before, o.after, o.diff, o.stored.state_hash)
                msg = hub.event_message(o.stored.to_dict(), diff, o.report)
                msg["timing"] = {
                    "compute_ms": round(o.compute_ms, 3),
                    # received → its batch started (waiting behind the batch before)
                    "queued_ms": round((t_start - t_recv) * 1000, 3),
                    # its batch: every intent's compute, waiting for the batch before it to
                    # be stored (when prepared while that one was appended), its own append
                    "batch_ms": round((t_done - t_start) * 1000, 3),
                    # received → broadcast built (queue, compute, durable append, encoding)
                    "server_ms": round((time.perf_counter() - t_recv) * 1000, 3),
                    "batch": len(batch),
                }
                results.append(("event", (o.stored.seq, o.after, hub.dumps(msg))))
        return broadcasts, results, clean

    def _resync_all(self, ch: _Channel) -> None:
        ch.seq, ch.state = ch.live.head, ch.live.state
        ch.buffer.clear()
        text = hub.dumps({"type": "resync", "state": ch.state_dict()})
        for c in ch.clients.values():
            c.enqueue(text)

    def _presence(self, client: _Client, p: hub.Presence) -> None:
        client.cursor = p.cursor
        ch = client.channel
        text = hub.dumps({"type": "presence", "state": "cursor", **_peer(client)})
        for other in ch.others(client.session.peer):
            other.enqueue(text, droppable=True)

    async def _history(self, client: _Client, h: hub.History) -> None:
        ch = client.channel
        head = ch.seq
        if h.seq > head:
            client.enqueue(
                hub.dumps(hub.error("bad_seq", f"seq must be in 1..{head}", ref=h.ref, head=head))
            )
            return

        def work() -> str:
            r = ch.live.state_at(h.seq)
            ev = self.store.read(ch.doc_id, h.seq - 1, to_seq=h.seq)[0]
            msg = {
                "type": "history_state",
                "seq": h.seq,
                "head": head,
                "state": hub.encode_state(ch.base, r.state, h.seq),
                "event": ev.to_dict(),
            }
            if h.ref is not None:
                msg["ref"] = h.ref
            return hub.dumps(msg)

        client.enqueue(await asyncio.to_thread(work))

    async def _regions(self, client: _Client, r: hub.Regions) -> None:
        ch = client.channel
        seq, state = ch.seq, ch.state
        regions = await asyncio.to_thread(hub.region_summary, ch.base, state)
        msg = {"type": "regions", "seq": seq, "regions": regions}
        if r.ref is not None:
            msg["ref"] = r.ref
        client.enqueue(hub.dumps(msg))

    # -- HTTP

    def _origin_ok(self, request: Request) -> bool:
        origin = request.headers.get("Origin")
        for allowed in self.origins:
            if allowed is None and origin is None:
                return True
            if isinstance(allowed, str) and origin == allowed:
                return True
            if isinstance(allowed, re.Pattern) and origin is not None and allowed.match(origin):
                return True
        return False

    async def _process_request(self, connection: ServerConnection, request: Request):
        path, _, query = request.path.partition("?")
        try:
            if path.startswith("/ws/"):
                if not _WS_PATH.match(path):
                    return _http_error(404, "not_found", "websocket path is /ws/<doc_id>")
                return None  # the handshake (websockets checks Origin and Upgrade)
            if getattr(request, "body_too_large", False):
                return _http_error(
                    413, "too_large", f"uploads are limited to {self.max_upload_bytes} bytes"
                )
            if request.method == "POST" and path == "/api/documents":
                return await self._create(request, parse_qs(query))
            if request.method != "GET":
                return _http_error(405, "method_not_allowed", f"{request.method} {path}")
            m = _DOC_PATH.match(path)
            if m:
                return await self._document_get(
                    request, m.group(1), m.group(2) or "", parse_qs(query)
                )
            return self._static(path)
        except BrushgraphError as exc:
            return _http_error(400, "bad_request", str(exc))

    def _static(self, path: str) -> Response:
        if path == "/schema.json":
            return _response(200, SCHEMA_JSON_PATH.read_bytes(), "application/schema+json")
        rel = "index.html" if path in ("/", "") else path.lstrip("/")
        target = (self.static_dir / rel).resolve()
        if self.static_dir not in target.parents or not target.is_file():
            return _http_error(404, "not_found", f"no file {path}")
        ctype = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}.get(
            target.suffix, mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        )
        if ctype.startswith("text/"):
            ctype += "; charset=utf-8"
        return _response(200, target.read_bytes(), ctype, Cache_Control="no-cache")

    async def _create(self, request: Request, query: dict) -> Response:
        if request.headers.get("Origin") is not None and not self._origin_ok(request):
            return _http_error(403, "forbidden", "Origin not allowed")
        body: bytes = getattr(request, "body", b"")
        if not body:
            return _http_error(400, "bad_request", "POST the image bytes as the request body")
        title = query.get("title", [""])[0][:500]
        try:
            max_side = int(query.get("max_side", [str(self.default_max_side)])[0])
        except ValueError:
            return _http_error(400, "bad_request", "max_side must be an integer")
        media = request.headers.get("Content-Type", "application/octet-stream")[:100]

        def work():
            return LiveDocument.create(
                self.store,
                body,
                params={"max_side": max_side},
                title=title,
                media_type=media,
                cache_dir=self.cache_dir,
                snapshot_every=self.snapshot_every,
            )

        live, created = await asyncio.to_thread(work)
        if live.doc_id not in self.channels:
            self.channels[live.doc_id] = _Channel(live, self.limits)
        doc = created.document
        h, w = live.base.shape
        return _json_response(
            201,
            {
                "doc_id": doc.doc_id,
                "title": doc.title,
                "edit_token": created.edit_token,
                "view_token": created.view_token,
                "seq": doc.head_seq,
                "base_id": live.base.base_id,
                "width": w,
                "height": h,
                "ws": f"/ws/{doc.doc_id}",
            },
        )

    async def _document_get(self, request: Request, doc_id: str, what: str, query: dict):
        auth = request.headers.get("Authorization", "")
        token = auth[7:] if auth.startswith("Bearer ") else ""
        access = await asyncio.to_thread(self.store.check_token, doc_id, token) if token else None
        if access is None:
            return _http_error(401, "unauthorized", "send Authorization: Bearer <token>")
        ch = await self._open_channel(doc_id)
        seq_arg = query.get("seq", [None])[0]
        state, seq = ch.state, ch.seq
        if seq_arg is not None:
            try:
                seq = int(seq_arg)
            except ValueError:
                return _http_error(400, "bad_request", "seq must be an integer")
            if not 1 <= seq <= ch.seq:
                return _http_error(400, "bad_seq", f"seq must be in 1..{ch.seq}")
            state = (await asyncio.to_thread(ch.live.state_at, seq)).state
        stem = f"brushgraph-{doc_id[:8]}-{seq}"
        if what == "":
            h, w = ch.base.shape
            meta = {"doc_id": doc_id, "title": ch.live.document.title, "seq": ch.seq}
            meta.update(access=access, base_id=ch.base.base_id, width=w, height=h)
            return _json_response(200, meta)
        if what == "/image":
            data, media = await asyncio.to_thread(
                self.store.get_image, ch.live.document.image_sha256
            )
            return _response(200, data, media, Cache_Control="private, max-age=31536000, immutable")
        if what == "/svg":
            svg = await asyncio.to_thread(render_svg, ch.base, state)
            return _response(
                200, svg, "image/svg+xml", Content_Disposition=f'attachment; filename="{stem}.svg"'
            )
        if what in ("/strokes.json", "/gcode"):
            return await self._painting(ch, state, what, stem, query)
        return _http_error(404, "not_found", f"no resource {what}")

    async def _painting(self, ch: _Channel, state: State, what: str, stem: str, query: dict):
        from events import hub_exports as exports  # noqa: PLC0415 (painting and devices are heavy to import)

        profile = query.get("profile", [None])[0]
        try:
            if what == "/strokes.json":
                data = await asyncio.to_thread(exports.strokes_json, ch.base, state)
                return _response(
                    200,
                    data,
                    "application/json",
                    Content_Disposition=f'attachment; filename="{stem}-strokes.json"',
                )
            data = await asyncio.to_thread(exports.gcode, ch.base, state, profile)
            return _response(
                200,
                data,
                "text/plain; charset=utf-8",
                Content_Disposition=f'attachment; filename="{stem}.gcode"',
            )
        except exports.Unavailable as exc:
            return _http_error(501, "unavailable", str(exc))


__all__ = ["LOCAL_ORIGINS", "WEB_DIR", "HubServer"]
