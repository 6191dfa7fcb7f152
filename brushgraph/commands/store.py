"""The event log from the command line: new, apply, docs, history, replay, verify, export, import.

Every command takes ``--db URL`` (default ``$BRUSHGRAPH_DB``, else SQLite in the per-user data
directory, :func:`brushgraph.cli.data_dir`) and ``--cache-dir`` for prepared Bases (default
``$BRUSHGRAPH_CACHE``, else :func:`brushgraph.cli.cache_dir`).
"""

from __future__ import annotations

import functools
import json
import math
import sys
from pathlib import Path

from brushgraph.cli import (
    UserError,
    add_db_argument,
    as_option_error,
    check_count,
    check_output_path,
    default_cache_dir,
    resolve_db,
)
from engine.errors import BrushgraphError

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
        except Exception as err:
            from sqlalchemy.exc import SQLAlchemyError

            if isinstance(err, SQLAlchemyError):  # the database went away mid-command
                orig = getattr(err, "orig", None) or err
                raise UserError("database error: " + " ".join(str(orig).split())[:300]) from err
            raise

    return wrapper


def _open(args):
    from events.store import Store  # keep `brushgraph --help` fast

    args.cache_dir = args.cache_dir or default_cache_dir()
    return Store(resolve_db(args.db))


def _say_if_compiling() -> None:
    """Before a command's first use of the engine: the first-run line when its kernels are not
    compiled on this machine yet (``make setup`` compiles them)."""
    from engine.jit_cache import PREPARE_MODULES, first_run_notice

    notice = first_run_notice("contour-graph", PREPARE_MODULES)
    if notice:
        print(f"  {notice}", file=sys.stderr, flush=True)


def _common(p) -> None:
    add_db_argument(p)
    p.add_argument(
        "--cache-dir",
        default=None,
        metavar="DIR",
        help="cache of prepared images (default $BRUSHGRAPH_CACHE, else $XDG_CACHE_HOME/"
        "brushgraph or ~/.cache/brushgraph)",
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
    p.add_argument("image", type=Path, help="the photograph (PNG, JPEG, TIFF, WebP, BMP, GIF)")
    p.add_argument("--title", default="", help="the document's title (≤ 500 characters)")
    p.add_argument("--author", default="", help="who made it (stored with its first event)")
    p.add_argument(
        "--max-side",
        type=int,
        default=None,
        metavar="N",
        help="working size: longest side in pixels (default the engine's)",
    )
    p.add_argument(
        "--edges",
        choices=("builtin", "se", "learned"),
        default=None,
        help="edge detector: builtin (default), se (structured forests; needs --se-model) or "
        "learned (the shipped CNN)",
    )
    p.add_argument(
        "--se-model", default=None, metavar="FILE", help="structured-forest model file (--edges se)"
    )
    _common(p)
    p.set_defaults(func=cmd_new)

    p = subparsers.add_parser("apply", help="append events from a JSONL file (one event a line)")
    p.add_argument("doc", help="document id")
    p.add_argument("file", type=Path, help="JSONL: {type, payload, event_id?, author?} a line")
    p.add_argument("--author", default="", help="author for lines that name none")
    p.add_argument(
        "--snapshot-every",
        type=int,
        default=None,
        metavar="N",
        help="store the State every N events (default 100)",
    )
    _common(p)
    p.set_defaults(func=cmd_apply)

    p = subparsers.add_parser("docs", help="list documents")
    p.add_argument("--json", action="store_true", help="one document as JSON a line")
    _common(p)
    p.set_defaults(func=cmd_docs)

    p = subparsers.add_parser(
        "history", help="a document's events: seq, time, author, type, what it did"
    )
    p.add_argument("doc", help="document id")
    p.add_argument("--after", type=int, default=0, metavar="SEQ", help="start after this seq")
    p.add_argument("--limit", type=int, default=None, metavar="N", help="at most N events")
    p.add_argument("--json", action="store_true", help="one stored event as JSON a line")
    p.add_argument(
        "--no-reports",
        action="store_true",
        help="skip what each event did (saves replaying the events shown)",
    )
    _common(p)
    p.set_defaults(func=cmd_history)

    p = subparsers.add_parser("replay", help="the drawing at any seq, as SVG")
    p.add_argument("doc", help="document id")
    p.add_argument("--to", type=int, default=None, metavar="SEQ", help="default: the head")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.svg", help="SVG file")
    p.add_argument("--outline", action="store_true", help="edges only, no fills")
    _common(p)
    p.set_defaults(func=cmd_replay)

    p = subparsers.add_parser("verify", help="replay everything and check every stored hash")
    p.add_argument("doc", nargs="?", help="default: every document")
    _common(p)
    p.set_defaults(func=cmd_verify)

    p = subparsers.add_parser("export", help="image + log as one portable file")
    p.add_argument("doc", help="document id")
    p.add_argument(
        "-o", "--output", type=Path, required=True, metavar="FILE", help="the file to write (zip)"
    )
    _common(p)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("import", help="import an exported file (hashes re-checked)")
    p.add_argument("file", type=Path, help="a file written by brushgraph export")
    _common(p)
    p.set_defaults(func=cmd_import)


@_user_errors
def cmd_new(args) -> int:
    from brushgraph.commands.vectorize import PREPARE_OPTIONS
    from engine.core import PrepareParams
    from engine.errors import InputError
    from events.live_document import LiveDocument

    params = {
        k: v
        for k, v in (
            ("max_side", args.max_side),
            ("edges", args.edges),
            ("se_model", args.se_model),
        )
        if v is not None
    }
    try:
        PrepareParams.from_dict(params)  # a bad option is named as such, not as a bad image
    except InputError as exc:
        raise as_option_error(exc, PREPARE_OPTIONS) from None
    data = _read_image_file(args.image)
    with _open(args) as store:
        print(f"preparing {args.image} …", file=sys.stderr, flush=True)
        _say_if_compiling()
        try:
            live, created = LiveDocument.create(
                store,
                data,
                params=params,
                title=args.title,
                author=args.author,
                media_type=_media_type(data),
                cache_dir=args.cache_dir,
            )
        except InputError as err:
            # the decoder names the bytes it was given "image"; the user knows them by the path
            raise UserError(f"{args.image}: {str(err).removeprefix('image: ')}") from err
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


def _read_image_file(path: Path) -> bytes:
    """The bytes of the image file ``path``; one line naming the path when it cannot be read."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a directory, not an image") from None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number (JSON has no NaN or Infinity)")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is out of range for a number")
    return value


def parse_line(line: str):
    """One line of a JSONL file as JSON, refusing NaN, Infinity and numbers that overflow to
    them; a ValueError names the column (of this line: the file's line is the caller's)."""
    text = line.rstrip("\r\n")
    try:
        return json.loads(text, parse_constant=_no_constant, parse_float=_finite)
    except json.JSONDecodeError as err:
        raise ValueError(f"{err.msg} at column {err.colno}") from None


def _read_lines(path: Path, doc_id: str, author: str):
    """Yield (line number, ValidEvent); a bad line raises UserError naming its number."""
    from events.replay import derived_event_id
    from events.schema import EventValidationError, canonical_json, validate_event

    with path.open("rb") as fh:
        for n, raw in enumerate(fh, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as err:
                raise _BadLine(n, f"not UTF-8 text (byte {err.start + 1})") from None
            if not line.strip():
                continue
            try:
                obj = parse_line(line)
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
    from engine.core import state_hash
    from events.live_document import LiveDocument
    from events.replay import SNAPSHOT_EVERY, EventRejected

    check_count("--snapshot-every", args.snapshot_every, 1)
    _say_if_compiling()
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
                e = applied.event
                did = "already stored" if applied.duplicate else describe(applied.report)
                print(f"  seq {e.seq} {e.type}: {did or 'stored'}", file=sys.stderr)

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


def describe(report: dict | None) -> str:
    """What an applied event did, from the engine's report: "changed nothing (why)", or its
    action and the edges it changed ("" for events that do not reach the engine)."""
    if report is None or report.get("reason") == "not a state event":
        return ""
    if not report.get("applied", True):
        reason = report.get("reason")
        return "changed nothing" + (f" ({reason})" if reason else "")
    what = str(report.get("behaviour") or report.get("action") or report.get("type", ""))
    if report.get("mode"):
        what += f" {report['mode']}"
    counts = []
    if report.get("edges_added"):
        counts.append(f"{len(report['edges_added'])} edges added")
    if report.get("edges_changed") is not None:
        counts.append(f"{len(report['edges_changed'])} edges changed")
    return what + (": " + ", ".join(counts) if counts else "")


def _reports(store, doc_id: str, evs, cache_dir) -> list[dict | None]:
    """The engine's report of each of ``evs`` (consecutive stored events), by replaying them
    from the State before the first (the nearest snapshot, then the events between)."""
    from events.replay import fold_one, load_base, replay

    if not evs:
        return []
    if evs[0].seq > 1:
        r = replay(store, doc_id, evs[0].seq - 1, cache_dir=cache_dir)
        base, state = r.base, r.state
    else:
        base, state = load_base(store, store.get_document(doc_id), cache_dir), None
    reports = []
    for e in evs:
        state, _, report = fold_one(base, e, state, check=False, with_diff=False)
        reports.append(report)
    return reports


@_user_errors
def cmd_history(args) -> int:
    check_count("--after", args.after, 0)
    check_count("--limit", args.limit, 1)
    with _open(args) as store:
        evs = store.read(args.doc, args.after, limit=args.limit)
        if args.json:
            for e in evs:
                row = {**e.to_dict(), "chain_hash": e.chain_hash}
                print(json.dumps(row, sort_keys=True, ensure_ascii=False))
            return 0
        if args.no_reports:
            reports = [None] * len(evs)
        else:
            _say_if_compiling()
            reports = _reports(store, args.doc, evs, args.cache_dir)
    for e, report in zip(evs, reports, strict=True):
        when = e.created_at[:19].replace("T", " ")
        did = describe(report)
        print(
            f"{e.seq:>6}  {when}  {e.author or '-':12}  {e.type:16}  "
            f"{summarize(e.type, e.payload)}" + (f"  → {did}" if did else "")
        )
    return 0


@_user_errors
def cmd_replay(args) -> int:
    from engine.core import render_svg
    from events.replay import replay

    check_output_path(args.output, "SVG")
    check_count("--to", args.to, 1)
    _say_if_compiling()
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
    from events.replay import HashMismatch, verify

    _say_if_compiling()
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
    from events.store.bundle import bundle_to_bytes

    check_output_path(args.output, "export")
    with _open(args) as store:
        data = bundle_to_bytes(store.export_document(args.doc))
    args.output.write_bytes(data)
    print(f"wrote {args.output} ({len(data)} bytes)", file=sys.stderr)
    return 0


@_user_errors
def cmd_import(args) -> int:
    from events.replay import import_bundle

    try:
        data = args.file.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{args.file}: no such file") from None
    _say_if_compiling()
    with _open(args) as store:
        try:
            created = import_bundle(store, data, cache_dir=args.cache_dir)
        except BrushgraphError as err:
            raise UserError(f"{args.file}: {err}") from err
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
