"""Versioned schema migrations of the event store (Alembic, driven from code; no alembic.ini).

``upgrade(engine)`` brings a database to :data:`HEAD` (``Store`` does it on open). A new
migration is a file in ``versions/``: ``python -m events.store.migrations revision -m "what
changes"`` writes one from ``script.py.mako``; then update :data:`HEAD` (a test checks it is
the newest revision).
Migrations use only Alembic operations (batch mode on SQLite), so they run on PostgreSQL too.
``env`` is the environment Alembic runs them in (the connection handed over by :func:`upgrade`).

Public API: :func:`upgrade`, :func:`current_revision` and :data:`HEAD`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from sqlalchemy import Engine, inspect, text

#: The newest revision; opening a database already there skips importing Alembic at all.
HEAD = "0005"
SCRIPT_LOCATION = Path(__file__).parent
_LOCK_KEY = 0x6272757368  # "brush": the advisory lock migrations take on PostgreSQL


def _config(connection=None):
    from alembic.config import Config  # slow import, needed only to migrate

    cfg = Config()
    cfg.set_main_option("script_location", str(SCRIPT_LOCATION))
    cfg.attributes["connection"] = connection
    return cfg


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at (``None`` for an empty database)."""
    with engine.connect() as conn:
        if not inspect(conn).has_table("alembic_version"):
            return None
        return conn.execute(text("SELECT version_num FROM alembic_version")).scalar()


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Upgrade the database to ``revision`` in one write transaction (writers serialize on it)."""
    if revision in ("head", HEAD) and current_revision(engine) == HEAD:
        return
    from alembic import command

    with engine.connect() as conn:
        conn.execution_options(brushgraph_write=True)
        # One transaction, begun here, for every step: Alembic then leaves it alone. Left to
        # itself on a dialect without transactional DDL (SQLite) it commits after each step,
        # so a process that read the revision before another's first commit re-runs that
        # other's later steps ("table snapshots already exists").
        conn.begin()  # BEGIN IMMEDIATE on SQLite: processes starting together queue here
        if engine.dialect.name == "postgresql":
            # The same queue on PostgreSQL; the next one in finds the schema at HEAD.
            conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": _LOCK_KEY})
        command.upgrade(_config(conn), revision)
        conn.commit()


def main(argv: list[str] | None = None) -> int:
    """``python -m events.store.migrations revision -m MSG`` / ``heads``: developer helpers."""
    from alembic import command

    args = sys.argv[1:] if argv is None else argv
    cfg = _config()
    if args[:1] == ["revision"] and len(args) == 3 and args[1] == "-m":
        command.revision(cfg, message=args[2])
    elif args[:1] == ["heads"]:
        command.heads(cfg)
    else:
        print("usage: python -m events.store.migrations (revision -m MSG | heads)", file=sys.stderr)
        return 2
    return 0
