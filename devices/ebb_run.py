"""Driving one plot over an EBB link, without I/O, and the thin serial loop around it.

:class:`EbbRun` wraps an :class:`~devices.ebb_protocol.EbbProtocol`. It checks the board with
``V``, hands the protocol one plan step at a time (so a pause stops at a pen-up), and marks a
step finished when the board has taken its pen-up: the board runs whatever it has queued, link
or no link. On a refusal it stops streaming, lifts the pen and ends with the firmware's line;
an abort stops the motors at once (``ES``) and lifts the pen.

Every run first asks where the motors are (``QS``, once ``QM`` says they stand still); a
fresh plot away from home goes home first. A resumed run (``start_step`` > 0) uses it to find
its place: the board may have gone on past the last reply the host saw (by at most the
commands in flight), so the board's place in the program is the first line at or after the
last acknowledged one whose planned position is the board's (the first, so a closed loop's end
is never taken for its start), and the first unfinished step is the first whose drawing ends
after it. The run then lifts the pen, travels there and goes on. The job log keeps the last
acknowledged line (a stopped job's last ``plot.progress``) for this.
"""

from __future__ import annotations

import numpy as np

from devices.ebb_adapter import header_commands, steps_after
from devices.ebb_motion import carriage_mm, plan_polyline
from devices.ebb_protocol import Ack, EbbProtocol, Error, MotionStatus, StepPosition, Version
from devices.gcode import Program
from devices.plan import Plan
from devices.run import Finished, LinkRun, Paused, Progress
from devices.streamer import streamer


class EbbRun(LinkRun):
    def __init__(
        self, plan: Plan, program: Program, start_step: int = 0, last_acked_line: int = -1
    ):
        self.plan = plan
        self.last_acked_line = last_acked_line  # of the stopped job this one resumes
        self.program = program
        self.protocol = EbbProtocol()
        self.start_step = start_step
        self.last_finished_step = start_step - 1
        self._lines: list[tuple[str, int, int]] = []  # (command, step it ends or -1, line)
        self._next = 0
        self._tag: dict[int, tuple[int, int]] = {}  # protocol id -> (step ended, line)
        self.ready = False
        self.started = False
        self.paused = False
        self.pause_requested = False
        self.result: Finished | None = None
        self._stopping: tuple[str, str] | None = None
        self._final_poll = False
        self._events: list = []
        self.last_line = -1  # the last program line the board took
        self.protocol.send_command("V")
        for text in header_commands(plan.profile):
            self.protocol.send_command(text)
        # where the motors are, once they stand still (the board may still be running moves
        # queued before a drop)
        self._locating = True
        self.protocol.send_command("QM")

    # ---- control ------------------------------------------------------------------------

    def pause(self) -> None:
        self.pause_requested = True

    def resume(self) -> None:
        self.pause_requested = False
        self.paused = False

    def abort(self, reason: str = "aborted by the user") -> None:
        if self.result is None and self._stopping is None:
            self._stop("aborted", reason, emergency=True)

    @property
    def done(self) -> bool:
        return self.result is not None

    # ---- I/O hooks ----------------------------------------------------------------------

    def data_to_send(self, now: float) -> bytes:
        if self.result is None and self._stopping is None and self.ready:
            self._feed()
        return self.protocol.data_to_send()

    # ---- internals ----------------------------------------------------------------------

    def _queue_program(self, step: int, preamble: list[str] = ()) -> None:
        prog = self.program
        ends = {last: k for k, (_, last) in enumerate(prog.step_lines)}
        first = prog.step_lines[step][0] if step else 0
        self._lines = [(c, -1, -1) for c in preamble]
        self._lines += [(prog.lines[i], ends.get(i, -1), i) for i in range(first, len(prog.lines))]

    def _feed(self) -> None:
        if self.pause_requested and not self.paused and self.protocol.in_flight == 0:
            if self.protocol.pending == 0:
                self.paused = True
                self._events.append(Paused(self.last_finished_step))
        while self._next < len(self._lines) and self.protocol.pending < 2:
            if self.pause_requested and (self._next == 0 or self._lines[self._next - 1][1] >= 0):
                break
            text, step, line = self._lines[self._next]
            self._tag[self.protocol.send_command(text)] = (step, line)
            self._next += 1
            self.started = True
        if self._next >= len(self._lines) and not self._final_poll and self._lines:
            self._final_poll = True
            self.protocol.send_command("QM")

    def _resume_at(self, a: int, b: int) -> None:
        """Where the board is (steps): the first unfinished step from there, and the way to it."""
        prog, p = self.program, self.plan.profile
        s = self.start_step
        here = np.array([a, b])
        if s == 0 and self.last_acked_line < 0:
            if (here == 0).all():
                self._queue_program(0)  # a fresh plot from home
                return
            lo = hi = -1  # a fresh plot with the carriage elsewhere: go home first
        else:
            lo = max(prog.step_lines[s - 1][1] if s else -1, self.last_acked_line)
            hi = min(lo + self.protocol.window + 1, len(prog.lines) - 1)
        reached = lo
        for j in range(lo, hi + 1):
            if np.abs(steps_after(prog, j, p.steps_per_mm) - here).max() <= 1:
                reached = j
                break
        k = s
        while k < len(prog.step_lines) and prog.step_lines[k][1] - 1 <= reached:
            k += 1
        self.last_finished_step = k - 1
        if k >= len(prog.step_lines):
            self._lines = []
            self._finish("finished", "all steps drawn")
            return
        ms = int(round(p.dwell * 1000))
        pre = [f"SP,1,{ms}"]
        target = steps_after(prog, prog.step_lines[k][0] - 1, p.steps_per_mm)
        mm = carriage_mm(np.array([here, target]), p.steps_per_mm)
        moved = here.copy()
        for dt, da, db in plan_polyline(
            mm, p.feed_travel / 60, p.acceleration, p.junction_deviation, p.steps_per_mm
        ):
            pre.append(f"SM,{dt},{da},{db}")
            moved += (da, db)
        if (moved != target).any():  # rounding on the way there: land on the exact step
            pre.append(f"SM,10,{target[0] - moved[0]},{target[1] - moved[1]}")
        self.start_step = k
        self._queue_program(k, pre)

    def _on_event(self, ev) -> None:
        if isinstance(ev, Version):
            self.ready = True
        elif isinstance(ev, StepPosition) and self._stopping is None:
            self._resume_at(ev.a, ev.b)
        elif isinstance(ev, Error):
            if self._stopping is None:
                self._stop("error", f"the board refused a command: {ev}")
            else:
                self._finish(*self._stopping)
        elif isinstance(ev, MotionStatus) and self._locating:
            self.protocol.send_command("QS" if ev.idle else "QM")
            self._locating = not ev.idle
        elif isinstance(ev, MotionStatus):
            if not ev.idle:
                self.protocol.send_command("QM")
            elif self._stopping is not None:
                self._finish(*self._stopping)
            elif self._next >= len(self._lines):
                self._finish("finished", "all steps drawn")
        elif isinstance(ev, Ack):
            step, line = self._tag.pop(ev.id, (-1, -1))
            if line >= 0:
                self.last_line = line
            if step >= 0 and self._stopping is None:
                self.last_finished_step = step
                self._events.append(Progress(step, len(self.plan.steps), ev.id, line))

    def _stop(self, status: str, reason: str, emergency: bool = False) -> None:
        self._stopping = (status, reason)
        self.protocol.drop_pending()
        if emergency:
            self.protocol.send_command("ES")
        ms = int(round(self.plan.profile.dwell * 1000))
        self.protocol.send_command(f"SP,1,{ms}")
        self.protocol.send_command("QM")

    def _finish(self, status: str, reason: str) -> None:
        if self.result is None:
            self.result = Finished(status, reason, self.last_finished_step)
            self._events.append(self.result)


#: Plot a program on a port from plan step ``start_step``; returns (result, job id). Options
#: (baud, log, job_id, controls, on_event, progress_interval, banner_timeout, show_progress)
#: and the job log are :func:`devices.streamer.drive`'s.
stream_ebb = streamer(EbbRun, "ebb", "EBB version reply")
