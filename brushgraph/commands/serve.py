"""``brushgraph serve``: the live hub, the browser client and the HTTP API on one port.
``brushgraph run-default``: the same on SQLite at a default path (what ``make run`` starts).
"""

from __future__ import annotations

import argparse
import asyncio
import importlib
import logging
import re
import signal
import sys
from pathlib import Path

from brushgraph.cli import (
    UserError,
    add_db_argument,
    check_max_side,
    default_cache_dir,
    make_dir,
    port_number,
    resolve_db,
)
from events.live.settings import DEFAULTS, LOCAL_ORIGINS, HubSettings


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "serve",
        help="run the collaborative hub and the browser client",
        description="Serve the websocket hub, the browser client and the HTTP API on one port.",
    )
    _options(p)
    p.set_defaults(func=run_serve)
    d = subparsers.add_parser(
        "run-default",
        help="serve on the default database and print the URL to open",
        description="Start `serve` with the default database and print the URL to open.",
    )
    _options(d)
    d.set_defaults(func=run_serve, announce=True)


def _options(p: argparse.ArgumentParser) -> None:
    add_db_argument(p)
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument(
        "--port", type=port_number, default=8765, help="port (default 8765; 0 picks a free one)"
    )
    p.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="also accept browsers from this Origin (repeatable; localhost is always accepted)",
    )
    p.add_argument(
        "--cache-dir",
        default=None,
        help="where prepared images are cached (default $BRUSHGRAPH_CACHE, else "
        "$XDG_CACHE_HOME/brushgraph or ~/.cache/brushgraph)",
    )
    p.add_argument(
        "--sqlite-synchronous",
        default="FULL",
        choices=["OFF", "NORMAL", "FULL", "EXTRA"],
        help="SQLite durability (default FULL: an acknowledged edit survives power loss)",
    )
    p.add_argument(
        "--max-side",
        type=int,
        default=DEFAULTS.default_max_side,
        help=f"default working size of uploads (default {DEFAULTS.default_max_side})",
    )
    p.add_argument(
        "--poll-interval",
        type=float,
        default=DEFAULTS.poll_interval,
        metavar="S",
        help="seconds between checks for edits made through other hub processes (default "
        f"{DEFAULTS.poll_interval:g}; on PostgreSQL notifications bring them at once, the poll "
        "is the fallback)",
    )
    p.add_argument(
        "--max-upload-pixels",
        type=int,
        default=DEFAULTS.max_upload_pixels,
        metavar="N",
        help="refuse uploaded images of more pixels (width × height), read from the image "
        f"header before decoding (default {DEFAULTS.max_upload_pixels:,})",
    )
    p.add_argument(
        "--max-connections",
        type=int,
        default=DEFAULTS.max_connections,
        metavar="N",
        help=f"most open connections in total (default {DEFAULTS.max_connections})",
    )
    p.add_argument(
        "--max-connections-per-ip",
        type=int,
        default=DEFAULTS.max_connections_per_ip,
        metavar="N",
        help=f"most open connections from one address (default {DEFAULTS.max_connections_per_ip})",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log connections")


def run_serve(args) -> int:
    from engine.jit_cache import PAINT_MODULES, PREPARE_MODULES, kernels_compiled
    from events.live.server import HubServer  # slow imports
    from events.store import Store, StoreError

    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(name)s %(message)s",
    )
    check_max_side(args.max_side)
    if not 0.05 <= args.poll_interval <= 3600:
        raise UserError(f"--poll-interval {args.poll_interval}: expected 0.05 to 3600 seconds")
    for name in ("max_upload_pixels", "max_connections", "max_connections_per_ip"):
        if getattr(args, name) < 1:
            flag = "--" + name.replace("_", "-")
            raise UserError(f"{flag} {getattr(args, name)}: expected a positive integer")
    for o in args.allow_origin:
        if not re.match(r"^https?://[^/\s]+$", o):
            raise UserError(f"--allow-origin {o!r}: expected scheme://host[:port]")
    args.db = resolve_db(args.db)
    args.cache_dir = args.cache_dir or default_cache_dir()
    make_dir(Path(args.cache_dir), "for prepared images")
    try:
        store = Store(args.db, sqlite_synchronous=args.sqlite_synchronous)
    except StoreError as exc:
        raise UserError(f"--db {args.db}: {exc}") from exc
    settings = HubSettings(
        origins=(*LOCAL_ORIGINS, *args.allow_origin),
        cache_dir=args.cache_dir,
        default_max_side=args.max_side,
        poll_interval=args.poll_interval,
        max_upload_pixels=args.max_upload_pixels,
        max_connections=args.max_connections,
        max_connections_per_ip=args.max_connections_per_ip,
    )
    hub = HubServer(store, settings)

    async def main() -> None:
        try:
            await hub.start(args.host, args.port)
        except OSError as exc:
            raise UserError(f"cannot listen on {args.host}:{args.port}: {exc.strerror}") from exc
        host = f"[{args.host}]" if ":" in args.host else args.host
        url = f"http://{host}:{hub.port}/"
        if getattr(args, "announce", False):
            print(f"brushgraph is running: open {url}", flush=True)
            print(f"  database {args.db}; stop with Ctrl+C", flush=True)
        else:
            print(url, flush=True)
        modules = [importlib.import_module(m) for m in (*PREPARE_MODULES, *PAINT_MODULES)]
        if not kernels_compiled(modules):
            print(
                "  first run here: the first document compiles the engine's kernels "
                "(20–40 s, once; later runs load them)",
                file=sys.stderr,
                flush=True,
            )
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await stop.wait()
        await hub.close()

    try:
        asyncio.run(main())
    finally:
        store.close()
    print("brushgraph: stopped", file=sys.stderr)
    return 0
