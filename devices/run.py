"""Driving one plot over a GRBL link, without I/O: which lines to stream, what is finished,
pause / resume / abort, and how the plot ends.

:class:`PlotRun` wraps a :class:`~devices.grbl_protocol.GrblProtocol`. It feeds the protocol
one plan step at a time, so a pause can stop at a step boundary, where the pen is up; it marks a
step finished when the step's last line is acknowledged, and every draw step ends with a dwell
that GRBL acknowledges only after its planner drained, so "acknowledged" means "drawn". On an
``error:N`` or ``ALARM:N`` it stops streaming, holds and resets the board, lifts the pen and
ends with the firmware's message.

Every wait of the stop has a way out, because real boards do not always answer:

* after a critical alarm (``ALARM:1`` hard limit, ``ALARM:2`` soft limit) GRBL 1.1h discards a
  reset that arrives before it prints ``[MSG:Reset to continue]``: the reset is sent on that
  message, or after ``alarm_message_timeout`` without it, and sent again every
  ``reset_timeout`` until a banner comes;
* a feed hold that never reports ``Hold:0``, or a position that stops changing while the board
  still reports ``Run`` or ``Hold``, is ended by a reset after ``hold_timeout`` or
  ``stall_timeout``;
* an alarm while lifting the pen (the pen-up height outside the travel) resets the board and ends
  the job saying the pen was not lifted, instead of waiting for the lift's ``ok``;
* a second :meth:`PlotRun.abort` during the stop resets the board and ends at once.

A streamer (serial, or a simulated link) calls :meth:`receive_data` and :meth:`data_to_send`
with the current time and reads :meth:`events` for progress.
"""

from __future__ import annotations

from collections import deque

from devices.board_check import board_problems, parse_offset
from devices.gcode import Program, fmt
from devices.grbl_protocol import (
    STATUS_INTERVAL,
    Ack,
    Alarm,
    Error,
    GrblProtocol,
    Message,
    Reset,
    Setting,
    Status,
)
from devices.link_run import Finished, LinkRun, Notice, Paused, Progress
from devices.plan import Plan
from devices.run_lines import tagged_lines

# the run's events and base live in devices.link_run; they are named here as before
__all__ = ["Finished", "LinkRun", "Notice", "Paused", "PlotRun", "Progress"]

CRITICAL_ALARMS = (1, 2)  # hard and soft limit: GRBL waits for a reset after its message
# While lines stream, the acks say what is drawn and a status only costs the link and the
# board's time; a stop or a pause watches the machine closely (STATUS_INTERVAL).
STREAMING_STATUS_INTERVAL = 2.0  # s


class PlotRun(LinkRun):
    """One plot (or the resumed rest of one) over one connection. See the module docstring."""

    def __init__(
        self,
        plan: Plan,
        program: Program,
        start_step: int = 0,
        mode: str = "count",
        *,
        alarm_message_timeout: float = 1.0,
        reset_timeout: float = 2.0,
        hold_timeout: float = 10.0,
        stall_timeout: float = 3.0,
        lift_timeout: float = 60.0,
    ):
        self.plan = plan
        self.program = program
        self.protocol = GrblProtocol(mode=mode)
        self.start_step = start_step
        self.alarm_message_timeout = alarm_message_timeout
        self.reset_timeout = reset_timeout
        self.hold_timeout = hold_timeout
        self.stall_timeout = stall_timeout
        self.lift_timeout = lift_timeout
        p = plan.profile
        self._pen_up = f"M3S{p.servo_up}" if p.lift == "servo" else f"G0Z{fmt(p.z_up)}"
        # the lines to stream, each tagged with the plan step it ends (or -1), and each one's
        # number in the G-code file (1-based; 0: the resume preamble)
        self._lines, self._file_line = tagged_lines(plan, program, start_step)
        self._file_line_of_id: dict[int, int] = {}
        self._next = 0  # next index into _lines to hand to the protocol
        self._step_of_id: dict[int, int] = {}
        self.last_finished_step = start_step - 1
        self.acked = 0
        self.paused = False
        self.pause_requested = False
        self.result: Finished | None = None
        self._stopping: tuple[str, str] | None = None  # (status, reason) while winding down
        self._stop_phase = ""
        self._phase_since: float | None = None  # when the current stop phase began (or None)
        self._reset_sent_at: float | None = None
        self._last_move: tuple[tuple[float, ...] | None, float | None] = (None, None)
        self._lift_failed = ""
        self._events: list = []
        self._unlock_sent = False
        self._lift_sent = False
        self._held_for_pen = -1  # a pen change's M0 was sent: the pen the operator puts in
        self.started = False
        # the board's $$ and $# are read and checked before the first line (devices.board_check)
        self._checked = not p.check_board
        self._check_ids: tuple[int, int] | None = None
        self._board_settings: dict[int, float] = {}
        self._board_offsets: dict[str, tuple[float, ...]] = {}
        self.log: deque = deque(maxlen=2000)  # the latest protocol events, for debugging

    @property
    def stopping(self) -> bool:
        """A stop (an abort, an error, an alarm) has begun; it stays so once the run ended."""
        return self._stopping is not None

    @property
    def lines(self) -> list[str]:
        """The lines this run streams, in order (a resume's preamble first)."""
        return [line for line, _ in self._lines]

    @property
    def ready(self) -> bool:
        """The board greeted the run (or the run has already started streaming)."""
        return self.protocol.ready or self.started

    def final_bytes(self) -> bytes:
        """A forced stop's reset is queued as the run ends: it must still reach the board."""
        return self.protocol.data_to_send()

    # ---- control ------------------------------------------------------------------------

    def pause(self) -> None:
        """Stop at the first step boundary after what the board already has: the lines handed
        to the protocol but not yet written are taken back (a pen change's ``M0`` once sent is
        kept), so the machine halts with the pen up after at most the lines in GRBL's receive
        buffer and planner, and the rest of the step they end in."""
        self.pause_requested = True
        if self._stopping is not None or self._held_for_pen >= 0:
            return
        taken = self.protocol.drop_pending()
        for i in taken:
            self._step_of_id.pop(i, None)
            self._file_line_of_id.pop(i, None)
        self._next -= len(taken)

    def resume(self) -> None:
        if self._held_for_pen >= 0 and self.paused:
            self.protocol.cycle_start()  # the board holds on M0 until a cycle start
            self._held_for_pen = -1
        self.pause_requested = False
        self.paused = False

    def abort(self, reason: str = "aborted by the user") -> None:
        """Stop now: feed hold, soft reset when the hold is complete, lift the pen. A second
        abort while stopping resets the board and ends at once (the pen may stay down)."""
        if self.result is not None:
            return
        if self._stopping is None:
            self._begin_stop("aborted", reason)
            return
        status, first = self._stopping
        self.protocol.drop_pending()
        self.protocol.soft_reset()
        self._finish(
            status,
            f"{first}; stop forced ({reason}) while {self._phase_name()}: the pen may be down",
        )

    @property
    def done(self) -> bool:
        return self.result is not None

    # ---- I/O hooks ----------------------------------------------------------------------

    def receive_data(self, data: bytes, now: float) -> None:
        self.protocol.receive_data(data)
        for ev in self.protocol.events_received():
            self.log.append(ev)
            self._on_event(ev, now)

    def data_to_send(self, now: float) -> bytes:
        if self.result is None:
            self._check_stop_timeouts(now)
        if self.result is None:
            self._feed()
            watching = self._stopping is not None or self.pause_requested or self.paused
            self.protocol.status_interval = (
                STATUS_INTERVAL if watching else STREAMING_STATUS_INTERVAL
            )
            if self.protocol.ready:
                self.protocol.query_status(now)
        return self.protocol.data_to_send()

    # ---- internals ----------------------------------------------------------------------

    def _feed(self) -> None:
        if self._stopping is not None or not self.protocol.ready:
            return
        if self.protocol.alarm and not self._unlock_sent:
            # A board that came up in alarm (reset while moving): unlock it. Our own resume
            # preamble re-homes where the profile homes.
            self.protocol.send_line("$X")
            self._unlock_sent = True
        if not self._checked:
            if self._check_ids is None:
                self._check_ids = (self.protocol.send_line("$$"), self.protocol.send_line("$#"))
            return
        if (
            self.pause_requested
            and not self.paused
            and self.protocol.in_flight == 0
            and self.protocol.pending == 0
        ):
            self.paused = True
            self._events.append(Paused(self.last_finished_step, self._held_for_pen))
        # Keep only a few lines queued past what GRBL's buffer holds, so a pause takes effect
        # at the next step boundary.
        while self._next < len(self._lines) and self.protocol.pending < 8:
            if self.pause_requested and self._at_step_boundary():
                break
            line, step = self._lines[self._next]
            i = self.protocol.send_line(line)
            self._step_of_id[i] = step
            self._file_line_of_id[i] = self._file_line[self._next]
            self._next += 1
            if line == "M0":
                # a pen change: pause here, and resume with the cycle start the board waits for
                self._held_for_pen = self._pen_of_line(self._next - 1)
                self.pause_requested = True
        self.started = True

    def _pen_of_line(self, index: int) -> int:
        """The pen a streamed ``M0`` line asks for (from the program's moves), else 0."""
        file_line = self._file_line[index]
        if file_line <= 0:
            return 0
        return max(self.program.moves[file_line - 1].tool, 0)

    def _at_step_boundary(self) -> bool:
        return self._next == 0 or self._lines[self._next - 1][1] >= 0

    def _phase_name(self) -> str:
        return {
            "hold": "waiting for the feed hold",
            "alarm": "waiting for the alarm's reset message",
            "reset": "waiting for the board to reset",
            "lifting": "lifting the pen",
        }.get(self._stop_phase, self._stop_phase)

    def _enter(self, phase: str, now: float | None) -> None:
        self._stop_phase = phase
        self._phase_since = now
        if phase == "reset":
            self._reset_sent_at = now
            self.protocol.drop_pending()
            self.protocol.soft_reset()

    def _check_stop_timeouts(self, now: float) -> None:
        """Give every wait of the stop sequence an end; see the module docstring."""
        if self._stopping is None:
            return
        if self._phase_since is None:
            self._phase_since = now  # the phase began in an event handler without a clock
        waited = now - self._phase_since
        phase = self._stop_phase
        if phase == "hold":
            pos, since = self._last_move
            stalled = since is not None and now - since > self.stall_timeout
            if waited > self.hold_timeout or stalled:
                self._enter("reset", now)
        elif phase == "alarm" and waited > self.alarm_message_timeout:
            self._enter("reset", now)
        elif phase == "reset":
            if self._reset_sent_at is None:
                self._reset_sent_at = now
            elif now - self._reset_sent_at > self.reset_timeout:
                self._enter("reset", now)
        elif phase == "lifting" and waited > self.lift_timeout:
            status, reason = self._stopping
            self._finish(status, f"{reason}; the pen lift was not confirmed")

    def _on_alarm_while_stopping(self, ev: Alarm, now: float) -> None:
        if self._stop_phase == "lifting":
            # the lift itself alarmed (e.g. the pen-up height is outside the travel)
            self._lift_failed = str(ev)
        elif self._stop_phase != "hold":
            return  # e.g. ALARM:3 reported by the reset we sent
        self.protocol.drop_pending()
        self._enter("alarm" if ev.code in CRITICAL_ALARMS else "reset", now)

    def _on_board_check(self, ev) -> None:
        """Collect the replies to ``$$`` and ``$#``; once ``$#`` is answered, refuse the job
        or warn (devices.board_check)."""
        if isinstance(ev, Setting):
            try:
                self._board_settings[ev.key] = float(ev.value)
            except ValueError:
                pass
        elif isinstance(ev, Message):
            parsed = parse_offset(ev.text)
            if parsed is not None:
                self._board_offsets[parsed[0]] = parsed[1]
        elif isinstance(ev, Reset):
            self._check_ids = None  # the questions were lost with the reset: ask again
        elif isinstance(ev, Ack) and self._check_ids and ev.id == self._check_ids[1]:
            self._checked = True
            refuse, warn = board_problems(
                self.plan.profile, self._board_settings, self._board_offsets
            )
            for text in warn:
                self._events.append(Notice(text))
            if refuse:
                self._finish("error", "nothing sent: " + "; ".join(refuse))

    def _on_event(self, ev, now: float) -> None:
        if not self._checked:
            self._on_board_check(ev)
        if isinstance(ev, Ack):
            self.acked += 1
            step = self._step_of_id.pop(ev.id, -1)
            if step >= 0 and self._stopping is None:
                self.last_finished_step = step
                self._events.append(
                    Progress(step, len(self.plan.steps), self.acked, len(self._lines))
                )
            if self._stopping is not None and self._stop_phase == "lifting":
                if self.protocol.in_flight == 0 and self.protocol.pending == 0:
                    self._finish(*self._stopping)
            elif (
                self._next >= len(self._lines)
                and self.protocol.in_flight == 0
                and (self.protocol.pending == 0 and self._stopping is None and self.result is None)
            ):
                self._finish("finished", "all steps drawn")
        elif isinstance(ev, Error):
            if self._stopping is None:
                self._begin_stop("error", self._describe_error(ev))
            elif self._stop_phase == "lifting":
                self._finish(*self._stopping)
        elif isinstance(ev, Alarm):
            if self._stopping is None:
                self._begin_stop("alarm", str(ev))
                self._stop_phase = "hold"
            self._on_alarm_while_stopping(ev, now)
        elif isinstance(ev, Message):
            if self._stopping is not None and ev.text == "MSG:Reset to continue":
                if self._stop_phase in ("alarm", "reset"):
                    self._enter("reset", now)  # any reset sent before this was discarded
        elif isinstance(ev, Status):
            if self._stopping is not None and self._stop_phase == "hold":
                if ev.state == "Hold" and ev.substate == 0 or ev.state in ("Idle", "Alarm"):
                    self._enter("reset", now)
                elif ev.mpos is not None and ev.mpos != self._last_move[0]:
                    self._last_move = (ev.mpos, now)
        elif isinstance(ev, Reset):
            if self._stopping is not None and self._stop_phase == "reset":
                self._step_of_id.clear()
                self.protocol.drop_pending()
                if self._lift_failed:
                    status, reason = self._stopping
                    self._finish(status, f"{reason}; the pen was not lifted: {self._lift_failed}")
                    return
                self._enter("lifting", now)
            elif self.started and self._stopping is None and self.acked > 0:
                # the board reset under us: everything in flight is gone
                self._begin_stop("alarm", f"board reset unexpectedly ({ev.banner})")
                self._stop_phase = "lifting"
                self.protocol.drop_pending()
        if self._stopping is not None and self._stop_phase == "lifting" and self.protocol.ready:
            if not self._lift_sent:
                self._lift_sent = True
                # $X is harmless when not locked, and needed after an alarm.
                self.protocol.send_line("$X")
                for line in self.program.modal:
                    self.protocol.send_line(line)
                self.protocol.send_line(self._pen_up)
                self.protocol.send_line("G4P0")  # its ok: the pen is up, the machine still

    def _describe_error(self, ev: Error) -> str:
        """The firmware's message and the line it refused, by its number in the G-code file."""
        n = self._file_line_of_id.get(ev.id, 0)
        where = f"G-code line {n}" if n else "a line the streamer added"
        return f"error:{ev.code} {ev.message} ({where}: {ev.line})"

    def _begin_stop(self, status: str, reason: str) -> None:
        self._stopping = (status, reason)
        self._stop_phase = "hold"
        self._phase_since = None
        self.protocol.drop_pending()
        self.protocol.feed_hold()

    def _finish(self, status: str, reason: str) -> None:
        self.result = Finished(status, reason, self.last_finished_step)
        self._events.append(self.result)
