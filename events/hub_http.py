"""The hub's HTTP side, answered from websockets' ``process_request`` on the hub's one port: the
browser client's static files and the exported event schema, ``POST /api/documents`` (the image
as the body) to create a document, and the downloads (SVG, stroke JSON, G-code).

websockets' HTTP parser refuses request bodies (a handshake has none), so
:class:`BodyConnection` swaps in a request parser that also reads a bounded ``Content-Length``
body; the rest of the library is used as it is.
"""

from __future__ import annotations

import asyncio
import http
import json
import mimetypes
import re
from typing import Any
from urllib.parse import parse_qs

from websockets.asyncio.server import ServerConnection
from websockets.datastructures import Headers
from websockets.exceptions import InvalidMessage
from websockets.http11 import Request, Response, parse_headers, parse_line
from websockets.protocol import Protocol

from engine.document import State, render_svg
from engine.errors import BrushgraphError
from events.hub_channel import Channel
from events.replay import LiveDocument, ReplayError
from events.schema import SCHEMA_JSON_PATH

MAX_UPLOAD_BYTES = 40 * 1024 * 1024
DOC_PATH = re.compile(r"^/api/documents/([0-9a-f-]{36})(/[a-z.]+)?$")
WS_PATH = re.compile(r"^/ws/([0-9a-f-]{36})$")


def parse_request_with_body(protocol: Protocol, max_body: int):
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


class BodyConnection(ServerConnection):
    max_body = MAX_UPLOAD_BYTES

    def __init__(self, protocol, *args, **kwargs):
        # No data has reached the protocol yet, so restarting its parser is safe.
        protocol.parser = parse_request_with_body(protocol, self.max_body)
        next(protocol.parser)
        super().__init__(protocol, *args, **kwargs)


def response(status: int, body: bytes | str, content_type: str, **headers: str) -> Response:
    data = body.encode("utf-8") if isinstance(body, str) else body
    h = Headers()
    h["Content-Type"] = content_type
    h["Content-Length"] = str(len(data))
    h["Connection"] = "close"
    h["X-Content-Type-Options"] = "nosniff"
    for k, v in headers.items():
        h[k.replace("_", "-")] = v
    return Response(status, http.HTTPStatus(status).phrase, h, data)


def jsonresponse(status: int, obj: Any, **headers: str) -> Response:
    return response(status, json.dumps(obj), "application/json", **headers)


def http_error(status: int, code: str, message: str) -> Response:
    return jsonresponse(status, {"error": code, "message": message})


class HttpRoutes:
    """The HTTP requests of :class:`events.hub_server.HubServer` (a mixin: it uses the
    server's store, channels, origins and limits)."""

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
                if not WS_PATH.match(path):
                    return http_error(404, "not_found", "websocket path is /ws/<doc_id>")
                return None  # the handshake (websockets checks Origin and Upgrade)
            if getattr(request, "body_too_large", False):
                return http_error(
                    413, "too_large", f"uploads are limited to {self.max_upload_bytes} bytes"
                )
            if request.method == "POST" and path == "/api/documents":
                return await self._create(request, parse_qs(query))
            if request.method != "GET":
                return http_error(405, "method_not_allowed", f"{request.method} {path}")
            m = DOC_PATH.match(path)
            if m:
                return await self._document_get(
                    request, m.group(1), m.group(2) or "", parse_qs(query)
                )
            return self._static(path)
        except ReplayError as exc:  # the store is fine, this log is not (e.g. another engine)
            return http_error(409, "unreplayable", str(exc))
        except BrushgraphError as exc:
            return http_error(400, "bad_request", str(exc))

    def _static(self, path: str) -> Response:
        if path == "/schema.json":
            return response(200, SCHEMA_JSON_PATH.read_bytes(), "application/schema+json")
        rel = "index.html" if path in ("/", "") else path.lstrip("/")
        target = (self.static_dir / rel).resolve()
        if self.static_dir not in target.parents or not target.is_file():
            return http_error(404, "not_found", f"no file {path}")
        ctype = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}.get(
            target.suffix, mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        )
        if ctype.startswith("text/"):
            ctype += "; charset=utf-8"
        return response(200, target.read_bytes(), ctype, Cache_Control="no-cache")

    async def _create(self, request: Request, query: dict) -> Response:
        if request.headers.get("Origin") is not None and not self._origin_ok(request):
            return http_error(403, "forbidden", "Origin not allowed")
        body: bytes = getattr(request, "body", b"")
        if not body:
            return http_error(400, "bad_request", "POST the image bytes as the request body")
        title = query.get("title", [""])[0][:500]
        author = query.get("author", [""])[0][:40]  # the creator's name, as hello's
        try:
            max_side = int(query.get("max_side", [str(self.default_max_side)])[0])
        except ValueError:
            return http_error(400, "bad_request", "max_side must be an integer")
        media = request.headers.get("Content-Type", "application/octet-stream")[:100]

        def work():
            return LiveDocument.create(
                self.store,
                body,
                params={"max_side": max_side},
                title=title,
                author=author,
                media_type=media,
                cache_dir=self.cache_dir,
                snapshot_every=self.snapshot_every,
            )

        live, created = await asyncio.to_thread(work)
        if live.doc_id not in self.channels:
            self.channels[live.doc_id] = Channel(live, self.limits)
        doc = created.document
        h, w = live.base.shape
        return jsonresponse(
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
            return http_error(401, "unauthorized", "send Authorization: Bearer <token>")
        ch = await self._open_channel(doc_id)
        seq_arg = query.get("seq", [None])[0]
        state, seq = ch.state, ch.seq
        if seq_arg is not None:
            try:
                seq = int(seq_arg)
            except ValueError:
                return http_error(400, "bad_request", "seq must be an integer")
            if not 1 <= seq <= ch.seq:
                return http_error(400, "bad_seq", f"seq must be in 1..{ch.seq}")
            state = (await asyncio.to_thread(ch.live.state_at, seq)).state
        stem = f"brushgraph-{doc_id[:8]}-{seq}"
        if what == "":
            h, w = ch.base.shape
            meta = {"doc_id": doc_id, "title": ch.live.document.title, "seq": ch.seq}
            meta.update(access=access, base_id=ch.base.base_id, width=w, height=h)
            return jsonresponse(200, meta)
        if what == "/image":
            data, media = await asyncio.to_thread(
                self.store.get_image, ch.live.document.image_sha256
            )
            return response(200, data, media, Cache_Control="private, max-age=31536000, immutable")
        if what == "/svg":
            svg = await asyncio.to_thread(render_svg, ch.base, state)
            return response(
                200, svg, "image/svg+xml", Content_Disposition=f'attachment; filename="{stem}.svg"'
            )
        if what in ("/strokes.json", "/gcode"):
            return await self._painting(ch, state, what, stem, query)
        return http_error(404, "not_found", f"no resource {what}")

    async def _painting(self, ch: Channel, state: State, what: str, stem: str, query: dict):
        from events import hub_exports as exports  # noqa: PLC0415 (painting and devices are heavy to import)

        profile = query.get("profile", [None])[0]
        try:
            if what == "/strokes.json":
                data = await asyncio.to_thread(exports.strokes_json, ch.base, state)
                return response(
                    200,
                    data,
                    "application/json",
                    Content_Disposition=f'attachment; filename="{stem}-strokes.json"',
                )
            data = await asyncio.to_thread(exports.gcode, ch.base, state, profile)
            return response(
                200,
                data,
                "text/plain; charset=utf-8",
                Content_Disposition=f'attachment; filename="{stem}.gcode"',
            )
        except exports.Unavailable as exc:
            return http_error(501, "unavailable", str(exc))
