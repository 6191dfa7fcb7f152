"""What the event-log commands (:mod:`brushgraph.commands.store`) share: the one-line error
for anything a user can act on, opening the store, the first-run compile line, JSON output."""

from __future__ import annotations

import functools
import json
import sys

from brushgraph.cli import UserError, default_cache_dir, resolve_db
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


def open_store(args):
    """The store ``args.db`` names (``args.cache_dir`` set to its default when not given)."""
    from events.store import Store  # keep `brushgraph --help` fast

    args.cache_dir = args.cache_dir or default_cache_dir()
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
