"""The event log from the command line: new, apply, docs, history, replay, verify, export, import.

Every command takes ``--db URL`` (default ``$BRUSHGRAPH_DB`` or ``sqlite:///var/brushgraph.db``)
and ``--cache-dir`` for prepared Bases (default ``$BRUSHGRAPH_CACHE`` or ``var/cache``).
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path

from brushgraph.cli import UserError
from engine.errors import BrushgraphError

DEFAULT_DB = "sqlite:///var/brushgraph.db"
DEFAULT_CACHE = "var/cache"
APPLY_CHUNK = 256  # events per transaction when applying a file


def _user_errors(func):
    """Turn any error a user can act on into the CLI's one-line message (exit 2)."""

    @functools.wraps(func)
    def wrapper(args):
        try:
            return func(args)
        except UserError:
            raise
        except BrushgraphError as err:
            raise UserError(str(err)) from err
        except OSError as err:
            raise UserError(f"{err.filename or ''}: {err.strerror or err}") from err

    return wrapper


def _open(args):
    from events.store import Store  # noqa: PLC0415 (keep `brushgraph --help` fast)

    return Store(args.db)


def _common(p) -> None:
    p.add_argument(
        "--db",
        default=os.environ.get("BRUSHGRAPH_DB", DEFAULT_DB),
        metavar="URL",
        help="database URL (sqlite:///FILE or postgresql+psycopg://…)",
    )
    p.add_argument(
        "--cache-dir",
        default=os.environ.get("BRUSHGRAPH_CACHE", DEFAULT_CACHE),
        metavar="DIR",
        help="cache of prepared images",
    )


def _media_type(data: bytes) -> str:
    for magic, kind in (
        (b"\x89PNG\r\n\x1a\n", "image/png"),
        (b"\xff\xd8\xff", "image/jpeg"),
        (b"GIF8", "image/gif"),
        (b"II*\x00", "image/tiff"),
        (b"MM\x00*", "image/tiff"),
        (b"BM", "image/bmp"),
    ):
        if data.startswith(magic):
            return kind
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return "application/octet-stream"


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2, sort_keys=True))


def register(subparsers) -> None:
    p = subparsers.add_parser("new", help="create a document from an image; prints id and tokens")
    p.add_argument("image", type=Path)
    p.add_argument("--title", default="")
    p.add_argument("--author", default="")
    p.add_argument("--max-side", type=int, default=None, metavar="N", help="working size")
    p.add_argument("--edges", choices=("builtin", "se"), default=None)
    p.add_argument("--se-model", default=None, metavar="FILE")
    _common(p)
    p.set_defaults(func=cmd_new)

    p = subparsers.add_parser("apply", help="append events from a JSONL file (one event a line)")
    p.add_argument("doc")
    p.add_argument("file", type=Path, help="JSONL: {type, payload, event_id?, author?} a line")
    p.add_argument("--author", default="", help="author for lines that name none")
    p.add_argument("--snapshot-every", type=int, default=None, metavar="N")
    _common(p)
    p.set_defaults(func=cmd_apply)

    p = subparsers.add_parser("docs", help="list documents")
    p.add_argument("--json", action="store_true")
    _common(p)
    p.set_defaults(func=cmd_docs)

    p = subparsers.add_parser("history", help="a document's events: seq, time, author, type")
    p.add_argument("doc")
    p.add_argument("--after", type=int, default=0, metavar="SEQ")
    p.add_argument("--limit", type=int, default=None, metavar="N")
    p.add_argument("--json", action="store_true", help="one stored event as JSON a line")
    _common(p)
    p.set_defaults(func=cmd_history)

    p = subparsers.add_parser("replay", help="the drawing at any seq, as SVG")
    p.add_argument("doc")
    p.add_argument("--to", type=int, default=None, metavar="SEQ", help="default: the head")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.svg")
    p.add_argument("--outline", action="store_true", help="edges only, no fills")
    _common(p)
    p.set_defaults(func=cmd_replay)

    p = subparsers.add_parser("verify", help="replay everything and check every stored hash")
    p.add_argument("doc", nargs="?", help="default: every document")
    _common(p)
    p.set_defaults(func=cmd_verify)

    p = subparsers.add_parser("export", help="image + log as one portable file")
    p.add_argument("doc")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FILE")
    _common(p)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("import", help="import an exported file (hashes re-checked)")
    p.add_argument("file", type=Path)
    _common(p)
    p.set_defaults(func=cmd_import)


@_user_errors
def cmd_new(args) -> int:
    from events.replay import LiveDocument  # noqa: PLC0415

    data = args.image.read_bytes()
    params = {
        k: v
        for k, v in (
            ("max_side", args.max_side),
            ("edges", args.edges),
            ("se_model", args.se_model),
        )
        if v is not None
    }
    print(f"preparing {args.image} …", file=sys.stderr, flush=True)
    with _open(args) as store:
        live, created = LiveDocument.create(
            store,
            data,
            params=params,
            title=args.title,
            author=args.author,
            media_type=_media_type(data),
            cache_dir=args.cache_dir,
        )
    _print_json(
        {
            "doc_id": created.document.doc_id,
            "title": created.document.title,
            "edit_token": created.edit_token,
            "view_token": created.view_token,
            "seq": 1,
            "state_hash": created.event.state_hash,
        }
    )
    return 0


def _read_lines(path: Path, doc_id: str, author: str):
    """Yield (line number, ValidEvent); a bad line raises UserError naming its number."""
    from events.replay import derived_event_id  # noqa: PLC0415
    from events.schema import EventValidationError, canonical_json, validate_event  # noqa: PLC0415

    with path.open(encoding="utf-8") as fh:
        for n, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except ValueError as err:
                raise _BadLine(n, f"not JSON: {err}") from None
            if isinstance(obj, dict) and author and "author" not in obj:
                obj["author"] = author
            # Lines without an event_id get one derived from the document, the line number and
            # the line's content: applying the same file again stores nothing twice.
            default = derived_event_id(doc_id, str(n), canonical_json(obj))
            try:
                yield n, validate_event(obj, default_event_id=default)
            except EventValidationError as err:
                raise _BadLine(n, str(err)) from None


class _BadLine(Exception):
    def __init__(self, line: int, message: str):
        self.line, self.message = line, message


@_user_errors
def cmd_apply(args) -> int:
    from engine.document import state_hash  # noqa: PLC0415
    from events.replay import SNAPSHOT_EVERY, EventRejected, LiveDocument  # noqa: PLC0415

    with _open(args) as store:
        live = LiveDocument(
            store,
            args.doc,
            cache_dir=args.cache_dir,
            snapshot_every=args.snapshot_every or SNAPSHOT_EVERY,
        )
        counts = {"stored": 0, "duplicates": 0}

        def flush(chunk):
            for applied in live.submit([v for _, v in chunk]) if chunk else []:
                counts["duplicates" if applied.duplicate else "stored"] += 1

        def submit(chunk):
            try:
                flush(chunk)
            except EventRejected as err:
                flush(chunk[: err.index])  # keep the good lines before the rejected one
                raise _BadLine(chunk[err.index][0], str(err)) from None

        chunk: list = []
        try:
            bad_line = None
            try:
                for n, v in _read_lines(args.file, args.doc, args.author):
                    chunk.append((n, v))
                    if len(chunk) == APPLY_CHUNK:
                        submit(chunk)
                        chunk = []
                        print(f"  {counts['stored']} events stored …", file=sys.stderr, flush=True)
            except _BadLine as bad:
                bad_line = bad  # store the good lines before it first
            submit(chunk)
            if bad_line is not None:
                raise bad_line
        except _BadLine as bad:
            raise UserError(
                f"{args.file} line {bad.line}: {bad.message} (stopped there; "
                f"{counts['stored']} new events before it stored, head seq {live.head})"
            ) from None
        _print_json(
            {
                "doc_id": args.doc,
                "stored": counts["stored"],
                "duplicates": counts["duplicates"],
                "head_seq": live.head,
                "state_hash": state_hash(live.state),
            }
        )
    return 0


@_user_errors
def cmd_docs(args) -> int:
    with _open(args) as store:
        docs = store.list_documents()
    if args.json:
        for d in docs:
            print(
                json.dumps(
                    {
                        "doc_id": d.doc_id,
                        "title": d.title,
                        "head_seq": d.head_seq,
                        "created_at": d.created_at,
                    },
                    sort_keys=True,
                )
            )
        return 0
    print(f"{'doc_id':36}  {'events':>6}  {'created':19}  title")
    for d in docs:
        print(f"{d.doc_id:36}  {d.head_seq:>6}  {d.created_at[:19]:19}  {d.title}")
    return 0


def summarize(event_type: str, p: dict) -> str:
    """One line saying what an event did (for ``history``)."""
    if event_type == "document.created":
        return f"{p.get('title')!r} image {p['image_sha256'][:12]} params {json.dumps(p['params'])}"
    if event_type == "threshold.set":
        return f"λ = {p['lambda']:g}"
    if "points" in p:
        extra = f", {p['mode']}" if "mode" in p else (", shift" if p.get("shift") else "")
        return f"{len(p['points'])} points, r = {p['radius']:g}{extra}"
    if event_type == "paint.enhanced":
        return f"mask {len(p['mask_points'])} points, r = {p['radius']:g}, {p['levels']} levels"
    if event_type == "paint.configured":
        return "config " + (", ".join(f"{k}={v}" for k, v in sorted(p["config"].items())) or "{}")
    if event_type == "plot.started":
        return f"job {p['job_id']} profile {p['profile']}, {p['total_lines']} lines"
    if event_type == "plot.progress":
        return f"job {p['job_id']} line {p['line']} stroke {p['stroke']}"
    if event_type == "plot.finished":
        return f"job {p['job_id']} {p['status']}" + (f": {p['reason']}" if p["reason"] else "")
    return ""


@_user_errors
def cmd_history(args) -> int:
    with _open(args) as store:
        evs = store.read(args.doc, args.after, limit=args.limit)
    for e in evs:
        if args.json:
            print(json.dumps(e.to_dict(), sort_keys=True, ensure_ascii=False))
        else:
            when = e.created_at[:19].replace("T", " ")
            print(
                f"{e.seq:>6}  {when}  {e.author or '-':12}  {e.type:16}  "
                f"{summarize(e.type, e.payload)}"
            )
    return 0


@_user_errors
def cmd_replay(args) -> int:
    from engine.document import render_svg  # noqa: PLC0415
    from events.replay import replay  # noqa: PLC0415

    with _open(args) as store:
        r = replay(store, args.doc, args.to, cache_dir=args.cache_dir)
    args.output.write_text(render_svg(r.base, r.state, outline=args.outline), encoding="utf-8")
    _print_json(
        {
            "doc_id": args.doc,
            "seq": r.seq,
            "state_hash": r.state_hash,
            "from_snapshot": r.snapshot_seq,
            "events_applied": r.events_applied,
            "output": str(args.output),
        }
    )
    return 0


@_user_errors
def cmd_verify(args) -> int:
    from events.replay import HashMismatch, verify  # noqa: PLC0415

    with _open(args) as store:
        ids = [args.doc] if args.doc else [d.doc_id for d in store.list_documents()]
        failed = 0
        for doc_id in ids:
            try:
                rep = verify(store, doc_id, cache_dir=args.cache_dir)
            except HashMismatch as err:
                print(f"FAILED {err}", file=sys.stderr)
                failed += 1
                continue
            print(
                f"ok {doc_id}: {rep.events} events (hash chain intact) and {rep.snapshots} "
                f"snapshots match their hashes; head {rep.head_seq} state {rep.head_hash} "
                f"chain {rep.head_chain}"
            )
    return 1 if failed else 0


@_user_errors
def cmd_export(args) -> int:
    from events.bundle import bundle_to_bytes  # noqa: PLC0415

    with _open(args) as store:
        data = bundle_to_bytes(store.export_document(args.doc))
    args.output.write_bytes(data)
    print(f"wrote {args.output} ({len(data)} bytes)", file=sys.stderr)
    return 0


@_user_errors
def cmd_import(args) -> int:
    from events.replay import import_bundle  # noqa: PLC0415

    data = args.file.read_bytes()
    with _open(args) as store:
        created = import_bundle(store, data, cache_dir=args.cache_dir)
    _print_json(
        {
            "doc_id": created.document.doc_id,
            "title": created.document.title,
            "edit_token": created.edit_token,
            "view_token": created.view_token,
            "head_seq": created.document.head_seq,
        }
    )
    return 0
