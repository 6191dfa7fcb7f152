"""A deadline for engine work, with cooperative cancellation.

The owner of a computation (the hub, for one edit) runs it inside :func:`deadline`; long
engine loops call :func:`check` between steps, which raises :class:`DeadlineExceeded` once the
time is up. Engine functions are pure (they build new States, never change old ones), so an
interrupted edit leaves nothing half done: the caller answers with the error and keeps its
State. The deadline only ever refuses an edit: what an accepted edit produces does not depend
on it, nor on the machine's speed. It is carried by a context variable, so it follows the
work into ``asyncio.to_thread`` and is absent (no limit) in a replay or a CLI run.
"""

from __future__ import annotations

import contextvars
import time
from collections.abc import Iterator
from contextlib import contextmanager

from engine.errors import BrushgraphError


class DeadlineExceeded(BrushgraphError):
    """Engine work ran past its deadline and was stopped; nothing was changed."""

    def __init__(self, seconds: float, where: str):
        self.seconds, self.where = seconds, where
        super().__init__(
            f"the edit needed more than {seconds * 1000:.0f} ms of engine time ({where}) and "
            "was stopped; nothing changed: try a shorter stroke or a smaller brush"
        )


_DEADLINE: contextvars.ContextVar[tuple[float, float] | None] = contextvars.ContextVar(
    "brushgraph_engine_deadline", default=None
)


@contextmanager
def deadline(seconds: float | None) -> Iterator[None]:
    """Run the body with a deadline ``seconds`` from now (None or ≤ 0: no deadline)."""
    if not seconds or seconds <= 0:
        yield
        return
    token = _DEADLINE.set((time.perf_counter() + float(seconds), float(seconds)))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def check(where: str) -> None:
    """Raise :class:`DeadlineExceeded` when the current deadline has passed."""
    d = _DEADLINE.get()
    if d is not None and time.perf_counter() > d[0]:
        raise DeadlineExceeded(d[1], where)
