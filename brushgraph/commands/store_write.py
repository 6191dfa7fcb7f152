"""The event-log commands that add to it: ``new`` (a document from an image), ``apply`` (events
from a JSONL file, one a line) and ``import`` (a file ``export`` wrote)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from brushgraph.cli import UserError, as_option_error, check_count
from brushgraph.commands.store_common import (
    open_store,
    print_json,
    say_if_compiling,
    user_errors,
)
from brushgraph.commands.store_read import describe
from engine.errors import BrushgraphError

APPLY_CHUNK = 256  # events per transaction when applying a file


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


@user_errors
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
    _check_decodes(data, args.image)
    with open_store(args, create=True) as store:
        print(f"preparing {args.image} …", file=sys.stderr, flush=True)
        say_if_compiling()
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
    print_json({**_created(created), "seq": 1, "state_hash": created.event.state_hash})
    return 0


def _created(created) -> dict:
    """What ``new`` and ``import`` print of the document they made: its id, title and tokens."""
    return {
        "doc_id": created.document.doc_id,
        "title": created.document.title,
        "edit_token": created.edit_token,
        "view_token": created.view_token,
    }


def _check_decodes(data: bytes, path: Path) -> None:
    """Refuse, before saying "preparing", bytes that are not an image this engine reads (not
    one, truncated, too small, too many pixels): one line naming ``path``."""
    from engine.errors import InputError
    from engine.image import load_image_bytes

    try:
        load_image_bytes(data, max_side=None, name=str(path))
    except InputError as err:
        raise UserError(str(err)) from None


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


@user_errors
def cmd_apply(args) -> int:
    from engine.core import state_hash
    from events.live_document import LiveDocument
    from events.replay import SNAPSHOT_EVERY, EventRejected

    check_count("--snapshot-every", args.snapshot_every, 1)
    say_if_compiling()
    with open_store(args, create=True) as store:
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
        print_json(
            {
                "doc_id": args.doc,
                "stored": counts["stored"],
                "duplicates": counts["duplicates"],
                "head_seq": live.head,
                "state_hash": state_hash(live.state),
            }
        )
    return 0


@user_errors
def cmd_import(args) -> int:
    from events.replay import import_bundle

    try:
        data = args.file.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{args.file}: no such file") from None
    say_if_compiling()
    with open_store(args, create=True) as store:
        try:
            created = import_bundle(store, data, cache_dir=args.cache_dir)
        except BrushgraphError as err:
            raise UserError(f"{args.file}: {err}") from err
    print_json({**_created(created), "head_seq": created.document.head_seq})
    return 0
