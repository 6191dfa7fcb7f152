"""The ``brushgraph`` command: one sub-command per module in ``brushgraph.commands``.

Each command module exposes ``register(subparsers)``, which adds its sub-parsers and sets
``func`` on them; ``func(args) -> int`` is the exit code. Errors a user can fix are raised as
:class:`UserError` and printed as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="brushgraph",
        description="Vectorize photographs with brushes, paint them as strokes, plot them.",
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
