"""What every board's sans-I/O protocol core has alike (GRBL, EBB, Dobot).

Each protocol has its own replies besides these; these are the ones they share, so a run can
treat an acknowledgement, an unexpected line and a host-side misuse the same way whatever the
board, and :class:`CommandQueue`, the bookkeeping of what was queued, sent and answered.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field


class ProtocolError(Exception):
    """The host tried something the protocol does not allow (a bug in the caller)."""


@dataclass(frozen=True)
class Ack:
    """The board took command ``id``; ``line``: the command as it was sent."""

    id: int
    line: str


@dataclass(frozen=True)
class Other:
    """A line from the board that answers nothing the host sent."""

    text: str


@dataclass
class CommandQueue(ABC):
    """The host side's queues: commands waiting to be written (``_pending``), written and not
    yet answered (``_in_flight``, oldest first; each entry has its ``id``), and the events
    parsed from the board's replies (``_events``). A protocol (a dataclass) derives from it,
    queues its commands with :meth:`_enqueue` and clears its own input buffer in
    :meth:`_clear_input`."""

    _pending: deque = field(default_factory=deque, kw_only=True)
    _in_flight: deque = field(default_factory=deque, kw_only=True)
    _events: list = field(default_factory=list, kw_only=True)
    _next_id: int = field(default=0, kw_only=True)

    def _enqueue(self, entry: Callable[[int], object]) -> int:
        """Queue ``entry(id)`` for the next id (0, 1, 2, ...); returns the id."""
        i = self._next_id
        self._next_id += 1
        self._pending.append(entry(i))
        return i

    def events_received(self) -> list:
        """Events parsed since the last call, oldest first."""
        ev, self._events = self._events, []
        return ev

    @property
    def in_flight(self) -> int:
        """Commands written and not yet answered."""
        return len(self._in_flight)

    @property
    def pending(self) -> int:
        """Commands queued and not yet written."""
        return len(self._pending)

    def drop_pending(self) -> list[int]:
        """Forget every queued, unwritten command (after an error or abort); their ids."""
        ids = [s.id for s in self._pending]
        self._pending.clear()
        return ids

    def connection_lost(self) -> list[int]:
        """The link is gone: every command in flight or queued is lost; their ids."""
        ids = [s.id for s in self._in_flight] + self.drop_pending()
        self._in_flight.clear()
        self._clear_input()
        return ids

    def _fill_window(self, window: int) -> list:
        """Move queued commands into flight, oldest first, while fewer than ``window`` are
        unanswered; the commands moved, to be written in that order."""
        moved = []
        while self._pending and len(self._in_flight) < window:
            s = self._pending.popleft()
            self._in_flight.append(s)
            moved.append(s)
        return moved

    @abstractmethod
    def _clear_input(self) -> None:
        """Forget the bytes received and not yet parsed (the link they came on is gone)."""


def complete_lines(buffer: bytearray) -> Iterator[str]:
    """Take each complete line (ending in ``\\n``) off the front of ``buffer`` as it is asked
    for, decoded as ASCII and stripped; blank lines are dropped, a partial line stays."""
    while (k := buffer.find(b"\n")) >= 0:
        text = bytes(buffer[:k]).decode("ascii", "replace").strip()
        del buffer[: k + 1]
        if text:
            yield text
