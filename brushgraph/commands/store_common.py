"""What the event-log commands (:mod:`brushgraph.commands.store`) share: the one-line error
for anything a user can act on, opening the store, the first-run compile line, JSON output."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

from brushgraph.cli import UserError, default_cache_dir, default_db_url, resolve_db
from engine.errors import BrushgraphError


def user_errors(func):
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


def sqlite_file(url: str) -> Path | None:
    """The file a ``sqlite:///FILE`` URL names; None for an in-memory or non-SQLite URL."""
    if not url.startswith("sqlite:///") or url in ("sqlite:///", "sqlite:///:memory:"):
        return None
    return Path(url.removeprefix("sqlite:///").split("?", 1)[0])


def refuse_missing_database(url: str) -> None:
    """A command that only reads must not make the SQLite file (or its directory) it was
    pointed at: a mistyped path would otherwise look like an empty store."""
    path = sqlite_file(url)
    if path is not None and not path.exists():
        raise UserError(
            f"no database at {path}: create one with `brushgraph new IMAGE --db {url}`"
            " or give --db the URL of an existing one"
        )


def open_store(args, *, create: bool = False):
    """The store ``args.db`` names (``args.cache_dir`` set to its default when not given).
    Only when ``create`` is a missing SQLite database (and its directory) made."""
    from events.store import Store  # keep `brushgraph --help` fast

    args.cache_dir = args.cache_dir or default_cache_dir()
    if not create:
        refuse_missing_database(args.db or default_db_url())
    return Store(resolve_db(args.db))


def say_if_compiling() -> None:
    """Before a command's first use of the engine: the first-run line when its kernels are not
    compiled on this machine yet (``make setup`` compiles them)."""
    from engine.jit_cache import PREPARE_MODULES, first_run_notice

    notice = first_run_notice("contour-graph", PREPARE_MODULES)
    if notice:
        print(f"  {notice}", file=sys.stderr, flush=True)


def print_json(obj) -> None:
    """``obj`` as indented JSON with sorted keys, on stdout."""
    print(json.dumps(obj, indent=2, sort_keys=True))
