"""The hub's HTTP side, answered from websockets' ``process_request`` on the hub's one port: the
browser client's static files and the exported event schema, ``POST /api/documents`` (the image
as the body) to create a document, optionally with the preset its drawing defaults to, the
Detail slider's scale (:mod:`events.live.detail`), and the downloads (:mod:`events.live.exports`:
SVG at any preset, a compact one at the slider's level; stroke JSON, G-code).

Requests arrive through :mod:`events.live.intake` (h11, a spooled and bounded body). An upload is
checked before it is decoded: its pixel count from the image header (Pillow reads only the
header until asked for pixels) against ``max_upload_pixels``, its working size against
``max_side_limit``; documents are prepared ``CREATE_CONCURRENCY`` at a time, so concurrent
uploads wait on disk rather than all decoding at once.
"""

from __future__ import annotations

import asyncio
import mimetypes
import re
from pathlib import Path
from urllib.parse import parse_qs

from PIL import Image, UnidentifiedImageError
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

from engine.core import State
from engine.errors import BrushgraphError
from engine.image import declared_size, upright_image_bytes
from engine.presets import PRESETS
from events.live import exports, memory
from events.live.channel import Channel
from events.live.core import NAME_CHARS
from events.live.detail import detail_scale
from events.live.documents import Documents
from events.live.intake import CREATE_CONCURRENCY, error_response, json_response, response
from events.live.settings import HubSettings
from events.replay import ReplayError
from events.schema import SCHEMA_JSON_PATH

DOC_PATH = re.compile(r"^/api/documents/([0-9a-f-]{36})(/[a-z.]+)?$")
WS_PATH = re.compile(r"^/ws/([0-9a-f-]{36})$")
#: Detail slider scales kept (by base id; each about 6 KB of JSON-ready numbers).
SCALES_KEPT = 256
#: How much of a refused upload is read to name its declared size (every header Pillow reads
#: lies within it, a JPEG's after its EXIF and ICC segments included).
HEADER_BYTES = 1 << 20


def bad_preset(name: str | None) -> Response | None:
    """The 400 answer to a preset name that is not one of :data:`engine.presets.PRESETS`
    (None: ``name`` is one, or absent)."""
    if name is None or name in PRESETS:
        return None
    message = f"unknown preset {name[:40]!r}; choose one of {', '.join(PRESETS)}"
    return error_response(400, "bad_preset", message)


def history_rows(store, doc_id: str, head: int) -> list[list]:
    """The log up to ``head`` as the browser's History slider needs it: ``[seq, type, author,
    changed]`` per event, ``changed`` whether its State hash differs from the event's before
    (docs/events.md, "What the log stores, and what the History slider shows")."""
    rows, before = [], None
    for e in store.read(doc_id, to_seq=head):
        rows.append([e.seq, e.type, e.author, e.state_hash != before])
        before = e.state_hash
    return rows


class HttpRoutes:
    """The hub's HTTP requests, on its ``documents``: :meth:`process_request` is websockets'
    ``process_request`` hook. Of the hub's :class:`~events.live.settings.HubSettings` it uses
    ``static_dir`` (the browser client's files), ``origins`` (the ``Origin`` values allowed to
    create documents) and the upload bounds."""

    def __init__(self, documents: Documents, settings: HubSettings):
        self.documents, self.store = documents, documents.store
        self.static_dir = Path(settings.static_dir).resolve()
        self.origins = settings.origins
        self.default_max_side = settings.default_max_side
        self.max_upload_bytes = settings.max_upload_bytes
        self.max_upload_pixels = settings.max_upload_pixels
        self.max_side_limit = settings.max_side_limit
        self._creating = asyncio.Semaphore(CREATE_CONCURRENCY)
        self._scales: dict[str, dict] = {}  # base_id -> its Detail slider scale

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

    async def process_request(self, connection: ServerConnection, request: Request):
        path, _, query = request.path.partition("?")
        try:
            if path.startswith("/ws/"):
                if not WS_PATH.match(path):
                    return error_response(404, "not_found", "websocket path is /ws/<doc_id>")
                return None  # the handshake (websockets checks Origin and Upgrade)
            if getattr(request, "body_too_large", False):
                return error_response(
                    413, "too_large", f"request bodies are limited to {self.max_upload_bytes} bytes"
                )
            if request.method == "POST" and path == "/api/documents":
                return await self._create(request, parse_qs(query))
            if request.method != "GET":
                return error_response(405, "method_not_allowed", f"{request.method} {path}")
            m = DOC_PATH.match(path)
            if m:
                return await self._document_get(
                    request, m.group(1), m.group(2) or "", parse_qs(query)
                )
            return self._static(path)
        except ReplayError as exc:  # the store is fine, this log is not (e.g. another engine)
            return error_response(409, "unreplayable", str(exc))
        except BrushgraphError as exc:
            return error_response(400, "bad_request", str(exc))

    def _static(self, path: str) -> Response:
        if path == "/schema.json":
            return response(200, SCHEMA_JSON_PATH.read_bytes(), "application/schema+json")
        rel = "index.html" if path in ("/", "") else path.lstrip("/")
        try:
            target = (self.static_dir / rel).resolve()
            found = self.static_dir in target.parents and target.is_file()
        except (OSError, ValueError):  # a name too long for the file system, a NUL byte
            found = False
        if not found:
            return error_response(404, "not_found", f"no file {path[:100]}")
        ctype = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}.get(
            target.suffix, mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        )
        if ctype.startswith("text/"):
            ctype += "; charset=utf-8"
        return response(200, target.read_bytes(), ctype, Cache_Control="no-cache")

    async def _create(self, request: Request, query: dict) -> Response:
        if request.headers.get("Origin") is not None and not self._origin_ok(request):
            return error_response(403, "forbidden", "Origin not allowed")
        spool = getattr(request, "body", None)
        if spool is None:
            return error_response(400, "bad_request", "POST the image bytes as the request body")
        title = query.get("title", [""])[0][:500]
        author = query.get("author", [""])[0]  # the creator's name, held to hello's limit
        if len(author) > NAME_CHARS:
            return error_response(
                400, "bad_request", f"author must be at most {NAME_CHARS} characters"
            )
        raw_side = query.get("max_side", [str(self.default_max_side)])[0]
        if not raw_side.isascii() or not raw_side.isdigit() or len(raw_side) > 6:
            return error_response(400, "bad_request", "max_side must be an integer")
        max_side = int(raw_side)
        if not 16 <= max_side <= self.max_side_limit:
            return error_response(
                400, "bad_request", f"max_side must be in 16..{self.max_side_limit}, got {max_side}"
            )
        # the drawing the document's views default to: a view choice, so neither its Base nor
        # any State (nor their hashes) depend on it
        preset = query.get("preset", [None])[0]
        if (refused := bad_preset(preset)) is not None:
            return refused
        media = request.headers.get("Content-Type", "application/octet-stream")[:100]
        if media.lower().startswith("multipart/"):
            spool.close()
            return error_response(
                415,
                "unsupported_media_type",
                "send the image file itself as the request body (curl --data-binary "
                "@photo.png), not a multipart form",
            )
        refused = await asyncio.to_thread(self._too_many_pixels, spool)
        if refused is not None:
            spool.close()
            return error_response(413, "too_many_pixels", refused)

        def work():
            with spool:
                body = spool.read()
            params = {"max_side": max_side}
            return self.documents.create(
                body, params, title=title, author=author, media_type=media, preset=preset
            )

        async with self._creating:
            try:
                live, created = await asyncio.to_thread(work)
            finally:
                await asyncio.to_thread(memory.release)  # the decoded image's pages
        self.documents.adopt(live)
        doc = created.document
        h, w = live.base.shape
        return json_response(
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
                "preset": preset,
                "ws": f"/ws/{doc.doc_id}",
            },
        )

    async def _detail_scale(self, base) -> dict:
        """The Detail slider's scale of ``base`` (computed once per Base: 0.2 s of CPU for
        60,000 leaves, and every client asks for it when it opens the document)."""
        scale = self._scales.get(base.base_id)
        if scale is None:
            scale = await asyncio.to_thread(detail_scale, base)
            if len(self._scales) >= SCALES_KEPT:
                self._scales.pop(next(iter(self._scales)))
            self._scales[base.base_id] = scale
        return scale

    def _too_many_pixels(self, spool) -> str | None:
        """Why the spooled upload is refused before decoding (None: it may be decoded). Only
        the header is read; what is not an image is left for the engine to name."""
        try:
            with Image.open(spool) as im:
                w, h = im.size
        except Image.DecompressionBombError:
            spool.seek(0)
            w, h = declared_size(spool.read(HEADER_BYTES)) or (0, 0)
            if not w * h:
                limit = self.max_upload_pixels
                return f"the image has more pixels than this server accepts ({limit:,})"
        except (UnidentifiedImageError, OSError, ValueError, SyntaxError):
            w = h = 0
        finally:
            spool.seek(0)
        if w * h > self.max_upload_pixels:
            return (
                f"the image is {w}x{h} = {w * h:,} pixels; this server accepts at most "
                f"{self.max_upload_pixels:,}"
            )
        return None

    async def _document_get(self, request: Request, doc_id: str, what: str, query: dict):
        auth = request.headers.get("Authorization", "")
        token = auth[7:] if auth.startswith("Bearer ") else ""
        access = await asyncio.to_thread(self.store.check_token, doc_id, token) if token else None
        if access is None:
            return error_response(401, "unauthorized", "send Authorization: Bearer <token>")
        ch = await self.documents.open(doc_id)
        seq_arg = query.get("seq", [None])[0]
        state, seq = ch.state, ch.seq
        if seq_arg is not None:
            try:
                seq = int(seq_arg)
            except ValueError:
                return error_response(400, "bad_request", "seq must be an integer")
            if not 1 <= seq <= ch.seq:
                return error_response(400, "bad_seq", f"seq must be in 1..{ch.seq}")
            state = (await asyncio.to_thread(ch.live.state_at, seq)).state
        stem = f"brushgraph-{doc_id[:8]}-{seq}"
        if what == "":
            h, w = ch.base.shape
            meta = {"doc_id": doc_id, "title": ch.live.document.title, "seq": ch.seq}
            meta.update(access=access, base_id=ch.base.base_id, width=w, height=h)
            meta["preset"] = await asyncio.to_thread(self.documents.preset, doc_id)
            return json_response(200, meta)
        if what == "/detail":
            return json_response(200, await self._detail_scale(ch.base))
        if what == "/history":
            rows = await asyncio.to_thread(history_rows, self.store, doc_id, ch.seq)
            return json_response(200, {"head": ch.seq, "events": rows})
        if what == "/image":
            data, media = await asyncio.to_thread(
                self.store.get_image, ch.live.document.image_sha256
            )
            # the photo as the engine drew on it, turned by its EXIF orientation: a client then
            # lines it up with the drawing whatever its browser does with EXIF
            data, turned = await asyncio.to_thread(upright_image_bytes, data)
            return response(
                200, data, turned or media, Cache_Control="private, max-age=31536000, immutable"
            )
        if what == "/svg":
            # ?preset=NAME: that preset's drawing (events.live.exports.svg: a compact one at
            # the Detail slider's level, the others the document's own cut), its edits kept;
            # without one, the preset it was created with
            name = query.get("preset", [None])[0]
            if (refused := bad_preset(name)) is not None:
                return refused
            if name is None:
                name = await asyncio.to_thread(self.documents.preset, doc_id)
            svg = await asyncio.to_thread(exports.svg, ch.base, state, name)
            return response(
                200, svg, "image/svg+xml", Content_Disposition=f'attachment; filename="{stem}.svg"'
            )
        if what in ("/strokes.json", "/gcode"):
            return await self._painting(ch, state, what, stem, query)
        if what in ("/preview.png", "/plot.json"):
            return await self._as_plotted(ch, state, what, query)
        return error_response(404, "not_found", f"no resource {what}")

    async def _as_plotted(self, ch: Channel, state: State, what: str, query: dict):
        """What a profile's machine would put on paper (devices.hardcopy, one plan cached for
        both): the PNG with the plan's figures in X-Plot-* headers, or the figures as JSON."""
        from devices.hardcopy import document_hard_copy  # loads the planner: not at hub start
        from devices.profiles import load_profile, profile_names

        name = query.get("profile", [exports.DEFAULT_PROFILE])[0]
        drawing = query.get("drawing", ["tool"])[0]
        if name not in profile_names():  # names only: a path would read the server's files
            return error_response(400, "bad_profile", f"unknown profile {name!r}")
        if drawing not in ("tool", "painting"):
            return error_response(400, "bad_request", "drawing must be tool or painting")

        def work():
            copy = document_hard_copy(ch.base, state, load_profile(name), drawing)
            return copy.summary(), (copy.preview_png() if what == "/preview.png" else None)

        try:
            figures, png = await asyncio.to_thread(work)
        except BrushgraphError as exc:
            return error_response(400, "bad_request", str(exc))
        if png is None:
            return json_response(200, figures)
        headers = {f"X-Plot-{k.replace('_', '-').title()}": str(v) for k, v in figures.items()}
        return response(200, png, "image/png", Cache_Control="no-store", **headers)

    async def _painting(self, ch: Channel, state: State, what: str, stem: str, query: dict):
        profile = query.get("profile", [None])[0]
        if what == "/strokes.json":
            data = await asyncio.to_thread(exports.strokes_json, ch.base, state)
            return response(
                200,
                data,
                "application/json",
                Content_Disposition=f'attachment; filename="{stem}-strokes.json"',
            )
        drawing = query.get("drawing", ["tool"])[0]
        data = await asyncio.to_thread(exports.gcode, ch.base, state, profile, drawing)
        return response(
            200,
            data,
            "text/plain; charset=utf-8",
            Content_Disposition=f'attachment; filename="{stem}.gcode"',
        )
