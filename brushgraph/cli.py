"""The ``brushgraph`` command: one sub-command per module in ``brushgraph.commands``.

Each command module exposes ``register(subparsers)``, which adds its sub-parsers and sets
``func`` on them; ``func(args) -> int`` is the exit code. Errors a user can fix are raised as
:class:`UserError` and printed as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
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
    _check_writable(p, what)


def check_not_the_input(source: str, outputs: dict[str, str | None]) -> None:
    """Refuse an output (``outputs``: by the option that names it) that is the input file
    ``source`` itself: writing it would destroy what the command reads."""
    src = Path(source)
    for flag, out in outputs.items():
        if out and src.exists() and Path(out).exists() and os.path.samefile(src, out):
            raise UserError(f"{flag} {out} is the input file; give the output another name")


def _check_writable(p: Path, what: str) -> None:
    """Refuse an output the system will not let us write (permissions, a read-only or virtual
    file system), by opening it for appending, which changes no file that is there; a file
    the probe made is removed."""
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise UserError(f"{p}: cannot write the {what} file ({exc.strerror or exc})") from None
    finally:
        if not existed and p.exists():
            p.unlink()


def as_option_error(exc: Exception, flags: dict[str, str]) -> UserError:
    """``exc``'s one-line message with the internal names in it (``flags``' keys, such as
    ``min_region``) replaced by the options the user typed (``--min-region``)."""
    text = str(exc).removeprefix("paint config: ")
    for name, flag in flags.items():
        text = re.sub(rf"(?<![\w-])'?{re.escape(name)}'?(?![\w-])", flag, text)
    return UserError(text)


#: The largest seq, count or line number a command takes: SQLite's and PostgreSQL's BIGINT.
MAX_COUNT = 2**63 - 1


def check_count(flag: str, value: int | None, least: int) -> None:
    """Refuse a ``flag`` whose integer value is given but outside ``least``..:data:`MAX_COUNT`."""
    if value is not None and not least <= value <= MAX_COUNT:
        raise UserError(f"{flag} must be {least} to {MAX_COUNT}, got {value}")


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


class _StderrTail:
    """``sys.stderr``, remembering whether what was last written left a line open (a progress
    line, a ``\r`` bar), so that an error message starts a line of its own with no blank line
    before it."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.line_open = False

    def write(self, text: str) -> int:
        n = self.stream.write(text)
        if text:
            self.line_open = not text.endswith("\n")
        return n

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    tail = _StderrTail(sys.stderr)
    sys.stderr = tail
    try:
        return int(args.func(args) or 0)
    except BrushgraphError as exc:
        _say_error(tail, str(exc))
        return 2
    except OSError as exc:
        if exc.filename is None:
            raise
        # a file the command reads or writes, refused by the system (permissions, disk full)
        _say_error(tail, f"{exc.filename}: {exc.strerror or exc}")
        return 2
    except KeyboardInterrupt:
        _say_error(tail, "interrupted", prefix="brushgraph: ")
        return 130
    finally:
        sys.stderr = tail.stream


def _say_error(tail: _StderrTail, message: str, prefix: str = "brushgraph: error: ") -> None:
    """One line on stderr, ending any progress line left open first."""
    # a message of several lines (or a file name with a newline in it) is kept on one line
    one_line = " ".join(part.strip() for part in message.splitlines() if part.strip())
    start = "\n" if tail.line_open else ""
    print(f"{start}{prefix}{one_line or 'error'}", file=tail.stream, flush=True)
