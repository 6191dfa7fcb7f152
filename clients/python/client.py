"""A small async client of the brushgraph hub: create a document, join, send strokes, follow diffs.

It speaks only the wire protocol (``docs/protocol.md``): websockets for the channel, plain
HTTP/1.1 over asyncio streams for the REST part. It keeps a local mirror of the document State
(λ, per-edge visibility, forced marks, geometry overrides) updated from every ``event`` diff
and ``resync``, so scripts and tests can compare what a client sees with the server's log.

    doc = await create_document("http://127.0.0.1:8765", png_bytes, title="t")
    async with await HubClient.connect(url, doc["doc_id"], doc["edit_token"], name="ann") as c:
        msg = await c.submit("threshold.set", {"lambda": 0.3})
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import uuid
from typing import Any
from urllib.parse import urlsplit

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from clients.python.mirror import BaseGeometry, MirrorState

__all__ = [
    "BaseGeometry",
    "HubClient",
    "HubError",
    "MirrorState",
    "create_document",
    "download",
    "http_request",
]


class HubError(Exception):
    """An ``error`` message from the hub; ``code`` is its typed code."""

    def __init__(self, msg: dict):
        self.msg = msg
        self.code = msg.get("code")
        self.field = msg.get("field")
        super().__init__(f"{self.code}: {msg.get('message')}")


class HubClient:
    """One websocket connection to a document. Messages are read by a background task."""

    def __init__(self, ws: ClientConnection, doc_id: str):
        self.ws = ws
        self.doc_id = doc_id
        self.base: BaseGeometry | None = None
        self.state: MirrorState | None = None
        self.welcome: dict = {}
        self.events: list[dict] = []  # every event broadcast received, in order
        self.errors: list[dict] = []
        self.presence: dict[str, dict] = {}
        self.messages: asyncio.Queue[dict] = asyncio.Queue()
        self.resyncs = 0
        self._waiters: list[tuple[Any, asyncio.Future]] = []
        self._reader: asyncio.Task | None = None
        self.closed = asyncio.Event()

    @classmethod
    async def connect(
        cls,
        url: str,
        doc_id: str,
        token: str,
        *,
        name: str = "",
        colour: str | None = None,
        last_seq: int | None = None,
        base: BaseGeometry | None = None,
        mirror: MirrorState | None = None,
        origin: str | None = None,
        timeout: float = 30.0,
        **connect_kwargs: Any,
    ) -> HubClient:
        """Connect to ``url`` (``http://host:port``), send hello, wait for the welcome.

        ``last_seq`` resumes (the hub then sends what was missed); ``base`` is a cached
        BaseGeometry, sent as ``have_base`` so the hub does not send the geometry again;
        ``mirror``: the State mirror kept from before, which the missed events complete (a
        resume to another hub process of the same database works the same way).
        """
        parts = urlsplit(url)
        scheme = "wss" if parts.scheme == "https" else "ws"
        kwargs = {"max_size": 256 * 1024 * 1024, "open_timeout": timeout, **connect_kwargs}
        if origin is not None:
            kwargs["origin"] = origin
        ws = await connect(f"{scheme}://{parts.netloc}/ws/{doc_id}", **kwargs)
        self = cls(ws, doc_id)
        self.base = base
        self.state = mirror
        hello: dict[str, Any] = {"type": "hello", "token": token, "name": name}
        if colour:
            hello["colour"] = colour
        if last_seq is not None:
            hello["last_seq"] = last_seq
        if base is not None:
            hello["have_base"] = base.base_id
        await ws.send(json.dumps(hello))
        first = json.loads(await asyncio.wait_for(ws.recv(), timeout))
        if first.get("type") == "error":
            await ws.close()
            raise HubError(first)
        self._on_welcome(first, last_seq)
        self._reader = asyncio.create_task(self._read())
        return self

    def _on_welcome(self, w: dict, last_seq: int | None) -> None:
        self.welcome = w
        if "base" in w:
            self.base = BaseGeometry.decode(w["base"])
        if "state" in w:
            self.state = MirrorState.decode(w["state"], self.base.n_edges)
        elif self.state is not None and self.state.seq != last_seq:
            self.state = None  # a mirror of another seq cannot be completed by these events
        self.resume_seq = last_seq
        for p in w.get("peers", []):
            self.presence[p["peer"]] = p

    async def __aenter__(self) -> HubClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def close(self) -> None:
        await self.ws.close()
        if self._reader:
            with contextlib.suppress(asyncio.CancelledError, ConnectionClosed):
                await self._reader

    @property
    def seq(self) -> int:
        if self.state is not None:
            return self.state.seq
        return self.events[-1]["event"]["seq"] if self.events else self.welcome.get("seq", 0)

    async def _read(self) -> None:
        try:
            async for raw in self.ws:
                msg = json.loads(raw)
                kind = msg.get("type")
                if kind == "event" and not msg.get("duplicate"):
                    if self.state is not None:
                        self.state.apply(msg)
                    self.events.append(msg)
                elif kind == "resync":
                    self.resyncs += 1
                    self.state = MirrorState.decode(msg["state"], self.base.n_edges)
                elif kind == "error":
                    self.errors.append(msg)
                elif kind == "presence":
                    if msg.get("state") == "left":
                        self.presence.pop(msg["peer"], None)
                    else:
                        self.presence[msg["peer"]] = msg
                self.messages.put_nowait(msg)
                for pred, fut in list(self._waiters):
                    if not fut.done() and pred(msg):
                        fut.set_result(msg)
        except ConnectionClosed:
            pass
        finally:
            self.closed.set()
            for _, fut in self._waiters:
                if not fut.done():
                    fut.set_exception(ConnectionError("connection closed"))

    async def wait_for(self, pred, timeout: float = 30.0) -> dict:
        """The next message (from now on) for which ``pred(msg)`` is true."""
        fut = asyncio.get_running_loop().create_future()
        self._waiters.append((pred, fut))
        try:
            return await asyncio.wait_for(fut, timeout)
        finally:
            self._waiters.remove((pred, fut))

    async def until(self, cond, timeout: float = 30.0) -> None:
        """Return once ``cond()`` holds (checked now and after every message this client takes
        in, once its mirror is updated)."""
        if cond():
            return
        await self.wait_for(lambda _m: cond(), timeout)

    async def send(self, msg: dict | str) -> None:
        await self.ws.send(msg if isinstance(msg, str) else json.dumps(msg))

    async def send_event(
        self,
        event_type: str,
        payload: dict,
        *,
        event_id: str | None = None,
        expected_seq: int | None = None,
        ref: Any = None,
    ) -> str:
        """Send an intent without waiting; returns its event id."""
        event_id = event_id or str(uuid.uuid4())
        msg: dict[str, Any] = {
            "type": "intent",
            "event": {"type": event_type, "payload": payload, "event_id": event_id},
        }
        if expected_seq is not None:
            msg["expected_seq"] = expected_seq
        if ref is not None:
            msg["ref"] = ref
        await self.send(msg)
        return event_id

    async def submit(
        self, event_type: str, payload: dict, *, timeout: float = 30.0, **kw: Any
    ) -> dict:
        """Send an intent and wait for its broadcast (raises :class:`HubError` on its error)."""
        fut_pred_id: list[str] = []

        def mine(m: dict) -> bool:
            if not fut_pred_id:
                return False
            if m.get("type") == "event":
                return m["event"]["event_id"] == fut_pred_id[0]
            return m.get("type") == "error" and m.get("event_id") == fut_pred_id[0]

        event_id = kw.pop("event_id", None) or str(uuid.uuid4())
        fut_pred_id.append(event_id)
        waiter = asyncio.create_task(self.wait_for(mine, timeout))
        await asyncio.sleep(0)  # register the waiter before the reply can arrive
        await self.send_event(event_type, payload, event_id=event_id, **kw)
        msg = await waiter
        if msg["type"] == "error":
            raise HubError(msg)
        return msg

    async def request(self, msg: dict, timeout: float = 30.0) -> dict:
        """Send a message with a fresh ``ref`` and wait for the reply carrying it."""
        ref = uuid.uuid4().hex[:12]
        waiter = asyncio.create_task(self.wait_for(lambda m: m.get("ref") == ref, timeout))
        await asyncio.sleep(0)
        await self.send({**msg, "ref": ref})
        reply = await waiter
        if reply["type"] == "error":
            raise HubError(reply)
        return reply

    async def history(self, seq: int) -> dict:
        return await self.request({"type": "history", "seq": seq})

    async def regions(self) -> dict:
        return await self.request({"type": "regions"})

    async def cursor(self, x: float | None, y: float | None) -> None:
        await self.send({"type": "cursor", "x": x, "y": y})

    def pause_reading(self) -> None:
        """Stop reading from the socket (to play a stalled client in tests)."""
        self.ws.transport.pause_reading()

    def resume_reading(self) -> None:
        self.ws.transport.resume_reading()


# --- HTTP ----------------------------------------------------------------------------------------


async def http_request(
    url: str,
    method: str = "GET",
    body: bytes = b"",
    headers: dict[str, str] | None = None,
    timeout: float = 120.0,
) -> tuple[int, dict[str, str], bytes]:
    """One HTTP/1.1 request (the hub closes every HTTP connection after its response)."""
    parts = urlsplit(url)
    host, port = parts.hostname, parts.port or 80
    path = parts.path or "/"
    if parts.query:
        path += "?" + parts.query
    reader, writer = await asyncio.open_connection(host, port)
    try:
        head = [f"{method} {path} HTTP/1.1", f"Host: {parts.netloc}", "Connection: close"]
        for k, v in (headers or {}).items():
            head.append(f"{k}: {v}")
        if body or method == "POST":
            head.append(f"Content-Length: {len(body)}")
        writer.write(("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + body)
        await writer.drain()
        raw = await asyncio.wait_for(reader.read(), timeout)
    finally:
        writer.close()
        with contextlib.suppress(ConnectionError):
            await writer.wait_closed()
    header_blob, _, payload = raw.partition(b"\r\n\r\n")
    lines = header_blob.decode("latin-1").split("\r\n")
    status = int(lines[0].split(" ", 2)[1])
    hdrs = {}
    for line in lines[1:]:
        k, _, v = line.partition(":")
        hdrs[k.strip().lower()] = v.strip()
    return status, hdrs, payload


async def create_document(
    url: str,
    image: bytes,
    *,
    title: str = "",
    max_side: int | None = None,
    media_type: str = "image/png",
    preset: str | None = None,
) -> dict:
    """POST an image; returns the hub's answer (doc_id, edit_token, view_token, ...).
    ``preset``: the drawing the document's SVG export and editor default to."""
    from urllib.parse import urlencode

    q = {"title": title}
    if max_side is not None:
        q["max_side"] = str(max_side)
    if preset is not None:
        q["preset"] = preset
    status, _, body = await http_request(
        f"{url.rstrip('/')}/api/documents?{urlencode(q)}",
        "POST",
        image,
        {"Content-Type": media_type},
    )
    data = json.loads(body)
    if status != 201:
        raise HubError({"code": data.get("error"), "message": data.get("message")})
    return data


async def download(url: str, doc_id: str, what: str, token: str, **query: Any) -> bytes:
    """GET ``/api/documents/<doc_id>/<what>`` (svg, strokes.json, gcode, image)."""
    from urllib.parse import urlencode

    q = ("?" + urlencode(query)) if query else ""
    status, _, body = await http_request(
        f"{url.rstrip('/')}/api/documents/{doc_id}/{what}{q}",
        headers={"Authorization": f"Bearer {token}"},
    )
    if status != 200:
        data = json.loads(body)
        raise HubError({"code": data.get("error"), "message": data.get("message")})
    return body
