"""The event log from the command line: new, apply, docs, history, replay, verify, export, import.

Every command takes ``--db URL`` (default ``$BRUSHGRAPH_DB``, else SQLite in the per-user data
directory, :func:`brushgraph.cli.data_dir`) and ``--cache-dir`` for prepared Bases (default
``$BRUSHGRAPH_CACHE``, else :func:`brushgraph.cli.cache_dir`). This module builds their
parsers; the commands that add to the log are in :mod:`brushgraph.commands.store_write`, those
that read it in :mod:`brushgraph.commands.store_read`.
"""

from __future__ import annotations

from pathlib import Path

from brushgraph.cli import add_db_argument
from brushgraph.commands.store_read import (
    cmd_docs,
    cmd_export,
    cmd_history,
    cmd_replay,
    cmd_verify,
)
from brushgraph.commands.store_write import cmd_apply, cmd_import, cmd_new


def _common(p) -> None:
    add_db_argument(p)
    p.add_argument(
        "--cache-dir",
        default=None,
        metavar="DIR",
        help="cache of prepared images (default $BRUSHGRAPH_CACHE, else $XDG_CACHE_HOME/"
        "brushgraph or ~/.cache/brushgraph)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser("new", help="create a document from an image; prints id and tokens")
    p.add_argument("image", type=Path, help="the photograph (PNG, JPEG, TIFF, WebP)")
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
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="FILE.zip",
        help="the file to write (a .zip)",
    )
    _common(p)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("import", help="import an exported file (hashes re-checked)")
    p.add_argument("file", type=Path, help="a file written by brushgraph export")
    _common(p)
    p.set_defaults(func=cmd_import)
