"""The simulated time of a board whose state changes only at known moments.

A simulator derives from :class:`EventClock` and gives :meth:`next_event` (when its state
changes next, or None) and :meth:`_step` (bring the state up to ``now``); :meth:`advance` then
runs it event by event to any time, and :meth:`take_output` hands over what it said as
``(time, bytes)`` pairs, the interface :class:`~simulators.pty.PtyPlotter` drives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable


class EventClock(ABC):
    now: float
    link_down: bool
    _out: list[tuple[float, bytes]]

    @abstractmethod
    def next_event(self) -> float | None:
        """The simulated time (s) at which the board's state changes next, or None."""

    @abstractmethod
    def _step(self) -> None:
        """Bring the board's state up to ``self.now``."""

    def advance(self, t: float) -> None:
        """Run the board until time ``t`` (s)."""
        self._run_events_until(t)
        self._step()

    def _run_events_until(self, t: float) -> None:
        """Step through each event due by time ``t`` (s) at its own time, then stand at ``t``."""
        while True:
            nxt = self.next_event()
            if nxt is None or nxt > t + 1e-12:
                break
            self.now = max(self.now, nxt)
            self._step()
        self.now = max(self.now, t)

    def _until_still(self, *moves: Callable[[], bool]) -> None:
        """Run ``moves`` in turn, round after round, until a round changes nothing; each move
        returns whether it changed the board's state."""
        changed = True
        while changed:
            changed = False
            for move in moves:
                changed = move() or changed

    @staticmethod
    def _earliest(*times: float | None) -> float | None:
        """The earliest of ``times`` (s) that are not None, or None."""
        known = [t for t in times if t is not None]
        return min(known) if known else None

    def _emit(self, data: bytes) -> None:
        if not self.link_down:
            self._out.append((self.now, data))

    def take_output(self) -> list[tuple[float, bytes]]:
        out, self._out = self._out, []
        return out
