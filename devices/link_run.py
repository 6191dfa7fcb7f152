"""What every machine's plot run shares, without I/O: the events a run emits for the I/O loop
(:class:`Progress`, :class:`Paused`, :class:`Notice`, :class:`Finished`) and
:class:`LinkRun`, the base that hands the board's replies to the run and ends it when the link
goes. GRBL's run is :class:`devices.run.PlotRun`, the EBB's and the Dobot's are in
:mod:`devices.ebb_run` and :mod:`devices.dobot_run`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Progress:
    step: int  # the last plan step known finished
    steps: int
    lines_acked: int
    lines: int


@dataclass(frozen=True)
class Paused:
    """The machine stopped at a step boundary with the pen up: as asked, or at a pen change
    (``pen``: the index of the profile's pen to put in, else -1), where the board holds on
    ``M0`` until the run resumes it with a cycle start."""

    last_finished_step: int
    pen: int = -1


@dataclass(frozen=True)
class Notice:
    """Something the operator should know that does not stop the plot (a board setting that
    makes it slower than estimated, say)."""

    text: str


@dataclass(frozen=True)
class Finished:
    status: str  # "finished" | "aborted" | "error" | "alarm"
    reason: str
    last_finished_step: int


class LinkRun:
    """What every machine's run does alike with its protocol core (``self.protocol``): hand
    the board's replies to the run's ``_on_event``, collect the events the run emits
    (``self._events``) for the I/O loop, and end the plot as "disconnected" when the link goes
    (``self.result``, ``_finish``). GRBL's run also logs each reply (its own receive_data).

    The serial loop (:func:`devices.streamer.drive`) also reads ``ready`` (the board answered
    its hello), ``last_line`` and :meth:`final_bytes`."""

    #: the last program line the board took, for a run that tracks it (-1: none)
    last_line: int = -1

    def final_bytes(self) -> bytes:
        """What must still reach the board after the run ended (nothing, unless a run says)."""
        return b""

    def receive_data(self, data: bytes, now: float) -> None:
        self.protocol.receive_data(data)
        for ev in self.protocol.events_received():
            self._on_event(ev)

    def events(self) -> list:
        ev, self._events = self._events, []
        return ev

    def connection_lost(self, reason: str = "link lost") -> None:
        self.protocol.connection_lost()
        if self.result is None:
            self._finish("disconnected", reason)
