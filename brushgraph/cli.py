"""The ``brushgraph`` command: one sub-command per module in ``brushgraph.commands``.

Each command module exposes ``register(subparsers)``, which adds its sub-parsers and sets
``func`` on them; ``func(args) -> int`` is the exit code. Errors a user can fix are raised as
:class:`UserError` and printed as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from brushgraph import __version__
from engine.errors import BrushgraphError

# Command modules, in the order ``brushgraph --help`` lists them.
COMMAND_MODULES = [
    "vectorize",
    "store",
    "plot",
    "serve",
    "paint",
]


class UserError(BrushgraphError):
    """An error the user can fix (bad input file, bad argument); printed as one line."""


def add_max_side_argument(parser: argparse.ArgumentParser) -> None:
    """``--max-side N``: the working size every command that reads an image shares."""
    from engine.defaults import DEFAULT_MAX_SIDE

    parser.add_argument(
        "--max-side",
        type=int,
        default=DEFAULT_MAX_SIDE,
        metavar="N",
        help=f"working size: longest side in pixels (default {DEFAULT_MAX_SIDE})",
    )


def check_max_side(value: int) -> None:
    """Refuse a ``--max-side`` outside the engine's working sizes."""
    from engine.limits import MAX_MAX_SIDE, MIN_MAX_SIDE

    if not MIN_MAX_SIDE <= value <= MAX_MAX_SIDE:
        raise UserError(f"--max-side must be in {MIN_MAX_SIDE}..{MAX_MAX_SIDE}, got {value}")


def data_dir() -> Path:
    """Where brushgraph keeps its database by default: ``$XDG_DATA_HOME/brushgraph`` or
    ``~/.local/share/brushgraph`` (the same whatever the current directory)."""
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "brushgraph"


def cache_dir() -> Path:
    """Where prepared images are cached by default: ``$XDG_CACHE_HOME/brushgraph`` or
    ``~/.cache/brushgraph``."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "brushgraph"


def default_db_url() -> str:
    """``$BRUSHGRAPH_DB``, else SQLite in :func:`data_dir`."""
    return os.environ.get("BRUSHGRAPH_DB") or f"sqlite:///{data_dir() / 'brushgraph.db'}"


def default_cache_dir() -> str:
    """``$BRUSHGRAPH_CACHE``, else :func:`cache_dir`."""
    return os.environ.get("BRUSHGRAPH_CACHE") or str(cache_dir())


def add_db_argument(parser: argparse.ArgumentParser, *names: str, hidden: tuple = ()) -> None:
    """``--db URL`` (and any ``hidden`` old spellings, accepted but not listed): resolved by
    :func:`resolve_db` to ``$BRUSHGRAPH_DB`` or the per-user default."""
    parser.add_argument(
        *(names or ("--db",)),
        dest="db",
        default=None,
        metavar="URL",
        help="database: sqlite:///FILE or postgresql+psycopg://USER@HOST/DB (default "
        "$BRUSHGRAPH_DB, else sqlite in $XDG_DATA_HOME/brushgraph or "
        "~/.local/share/brushgraph)",
    )
    for old in hidden:
        parser.add_argument(old, dest="db", metavar="URL", help=argparse.SUPPRESS)


def resolve_db(given: str | None) -> str:
    """The database URL a command uses, said on stderr when it is the per-user default, and any
    directory SQLite needs made (said too)."""
    url = given or default_db_url()
    if not given and not os.environ.get("BRUSHGRAPH_DB"):
        print(f"brushgraph: database {url}", file=sys.stderr, flush=True)
    if url.startswith("sqlite:///") and url not in ("sqlite:///", "sqlite:///:memory:"):
        parent = Path(url.removeprefix("sqlite:///").split("?", 1)[0]).parent
        make_dir(parent, "for the database")
    return url


def make_dir(path: Path, why: str) -> None:
    """Create ``path`` (and its parents) if missing, saying so on stderr."""
    if path.is_dir():
        return
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create directory {path} {why}: {exc.strerror or exc}") from exc
    print(f"brushgraph: created directory {path} {why}", file=sys.stderr, flush=True)


def check_output_path(path: str | None, what: str, suffixes: tuple[str, ...] = ()) -> None:
    """Refuse, before any work, an output ``path`` that cannot be written: its directory
    missing, a directory itself, or (when ``suffixes`` are given) a name not ending in one."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p}: is a directory; give the {what} file's name")
    if not p.parent.is_dir():
        raise UserError(f"{p.parent}: output directory does not exist")
    if suffixes and p.suffix.lower() not in suffixes:
        raise UserError(f"{p}: {what} file must end in {' or '.join(suffixes)}")


def positive(flag: str, value: float | None) -> None:
    """Refuse a ``flag`` whose value is given but not a finite number above 0."""
    if value is not None and not 0 < value < float("inf"):
        raise UserError(f"{flag} must be a positive number, got {value}")


def port_number(text: str) -> int:
    """An argparse ``type``: a TCP port, 0..65535 (0: any free one)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is outside 0..65535")
    return port


class _Parser(argparse.ArgumentParser):
    """argparse's parser, but a bad argument is one line naming it (and where help is), not the
    whole usage block above it; exit code 2 as argparse's."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="brushgraph",
        description="Vectorize photographs with brushes, paint them as strokes, plot them.",
    )
    parser.add_argument(
        "--version", action="version", version=f"brushgraph {__version__}", help="print the version"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"brushgraph.commands.{name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except BrushgraphError as exc:
        # A progress line may be open on stderr; end it before the message.
        print(f"\nbrushgraph: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("brushgraph: interrupted", file=sys.stderr)
        return 130
