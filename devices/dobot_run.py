"""Driving one plot on a Dobot arm, without I/O, and the serial loop around it.

:class:`DobotRun` wraps a :class:`~devices.dobot_protocol.DobotProtocol` (one frame in flight,
as the Dobot's own library works). It starts every connection the same way: the firmware's
version (the hello), the alarms cleared, the queue started, the tool offset and PTP speeds,
then a zero wait queued as a marker: once the arm's queue index reaches it, everything queued
before (by an earlier connection too) is done, and ``GetPose`` says where the pen is.

Flow control is by the queue index: a queued command's reply carries its index, and the run
polls ``GetQueuedCmdCurrentIndex`` to keep at most ``queue_ahead`` commands unexecuted. The
index is the command executing, so a command is done once the index has moved past it: a draw
step is finished when the index passes its pen-up, and the program ends with a zero wait
whose index marks the end of the last move.

A fresh plot lifts the pen straight up where it is, then draws. A resumed plot (``start_step``
> 0) finds its place from the pose: the arm ran every command it had taken, so it stands where
the last one it took (the job log's last line, or one after it) left it; the first unfinished
step is the first whose pen-up is not behind that line. It lifts the pen, travels there and
goes on. Pause stops feeding at a pen-up and reports once a marker shows the arm idle. Abort,
a malformed or unexpected reply, and a reply that never comes (the firmware drops a frame it
cannot take without answering) stop the queue at once (``SetQueuedCmdForceStopExec``), clear
it, lift the pen, and end with a one-line reason. Alarms the arm raised (a move it skipped)
are read at the end and make the job an error.
"""

from __future__ import annotations

import numpy as np

from devices.arm import why_not_straight
from devices.dobot_adapter import frame_of, header_lines, speeds
from devices.dobot_protocol import (
    Alarms,
    BadReply,
    DobotProtocol,
    Frame,
    Pose,
    Queued,
    QueueIndex,
    Unsolicited,
    Version,
    clear_alarms,
    get_alarms,
    get_device_version,
    get_pose,
    get_queue_index,
    ptp_target,
    queue_clear,
    queue_force_stop,
    queue_start,
    set_ptp_cmd,
    set_ptp_common_params,
    set_wait_cmd,
)
from devices.gcode import Program
from devices.plan import Plan
from devices.run import Finished, LinkRun, Paused, Progress
from devices.streamer import streamer

REPLY_TIMEOUT = 1.0  # s without the answer to a frame: the arm did not take it
AT = 0.05  # mm: how near a planned target the pose must be to be taken for it


def line_target(line: str) -> tuple[float, float, float] | None:
    """The arm-frame target (x, y, z) of a ``SetPTPCmd`` program line, else None."""
    if not line.startswith("SetPTPCmd,"):
        return None
    _, _, x, y, z, _ = line.split(",")
    return (float(x), float(y), float(z))


def targets_after(program: Program) -> np.ndarray:
    """(N, 3) where the pen stands after each program line (NaN before the first move)."""
    out = np.full((len(program.lines), 3), np.nan)
    here = np.full(3, np.nan)
    for j, line in enumerate(program.lines):
        t = line_target(line)
        if t is not None:
            here = np.array(t)
        out[j] = here
    return out


class DobotRun(LinkRun):
    def __init__(
        self,
        plan: Plan,
        program: Program,
        start_step: int = 0,
        last_acked_line: int = -1,
        reply_timeout: float = REPLY_TIMEOUT,
    ):
        self.plan = plan
        self.program = program
        self.arm = plan.profile.arm
        self.start_step = start_step
        self.last_acked_line = last_acked_line
        self.reply_timeout = reply_timeout
        self.protocol = DobotProtocol()
        self.last_finished_step = start_step - 1
        self.ready = False
        self.result: Finished | None = None
        self.last_line = -1  # the last program line the arm took
        self.pause_requested = False
        self.paused = False
        self._events: list = []
        self._phase = "hello"  # hello, drain, locate, stream, pause, end, stop
        self._stopping: tuple[str, str] | None = None
        self._lines: list[tuple[Frame, int, int]] = []  # (frame, step it ends or -1, line)
        self._next = 0
        self._what: dict[int, tuple[int, int]] = {}  # protocol seq -> (step ended, line)
        self._step_of_index: dict[int, int] = {}  # arm queue index of a pen-up -> its step
        self._last_queued = -1  # the arm's index of the last command we queued
        self._marker: int | None = None  # seq, then the arm index, of the wait we watch
        self._marker_seq: int | None = None
        self._current = -1  # the arm's queue index, as last polled
        self._polling = False
        for frame in (get_device_version(), clear_alarms(), queue_start()):
            self.protocol.send(frame)
        for line in header_lines(plan.profile):
            self.protocol.send(frame_of(line))
        self._queue_marker()

    # ---- control ------------------------------------------------------------------------

    def pause(self) -> None:
        self.pause_requested = True

    def resume(self) -> None:
        self.pause_requested = False
        if self._phase == "pause":
            self._phase = "stream"
        self.paused = False

    def abort(self, reason: str = "aborted by the user") -> None:
        if self.result is None and self._stopping is None:
            self._stop("aborted", reason)

    @property
    def done(self) -> bool:
        return self.result is not None

    # ---- I/O hooks ----------------------------------------------------------------------

    def data_to_send(self, now: float) -> bytes:
        late = self.protocol.overdue(now, self.reply_timeout)
        if late is not None and self.result is None:
            seq, name = late
            why = (
                f"no reply from the arm to {name} (command {seq}) within "
                f"{self.reply_timeout:g} s: the frame was lost or refused"
            )
            self.protocol.connection_lost()
            self._polling = False
            if self._stopping is None:
                self._stop("error", why)
            else:
                self._finish(*self._stopping)
        if self.result is None and self.protocol.pending == 0 and self.protocol.in_flight == 0:
            self._next_frame()
        return self.protocol.data_to_send(now)

    # ---- what to send next --------------------------------------------------------------

    def _queue_marker(self) -> None:
        self._marker = None
        self._marker_seq = self.protocol.send(set_wait_cmd(0))

    def _poll(self) -> None:
        self._polling = True
        self.protocol.send(get_queue_index())

    def _next_frame(self) -> None:
        """Called when nothing is in flight: the one frame to send now, if any."""
        if self._marker is not None or self._marker_seq is not None:
            self._poll()  # waiting for the marker's index to come up
        elif self._phase == "stream":
            room = self._last_queued - self._current < self.arm.queue_ahead
            at_boundary = self._next == 0 or self._lines[self._next - 1][1] >= 0
            if self.pause_requested and at_boundary:
                self._phase = "pause"
                self._queue_marker()
            elif self._next < len(self._lines) and room:
                frame, step, line = self._lines[self._next]
                self._what[self.protocol.send(frame)] = (step, line)
                self._next += 1
            else:
                self._poll()

    def _on_marker_reached(self) -> None:
        if self._stopping is not None:
            self.protocol.send(get_alarms())  # then finish (see Alarms)
            self._phase = "end"
        elif self._phase == "hello":
            self._phase = "locate"
            self.protocol.send(get_pose())
        elif self._phase == "pause":
            self.paused = True
            self._events.append(Paused(self.last_finished_step))
        elif self._phase == "stream":  # the end of the program
            self._phase = "end"
            self.protocol.send(get_alarms())

    # ---- replies ------------------------------------------------------------------------

    def _on_event(self, ev) -> None:
        if isinstance(ev, Version):
            self.ready = True
        elif isinstance(ev, BadReply):
            self._polling = False
            if self._stopping is None:
                self._stop("error", f"the arm's reply was not understood: {ev}")
            else:
                self._finish(*self._stopping)
        elif isinstance(ev, Unsolicited):
            pass  # an answer that came after its deadline: nothing waits for it
        elif isinstance(ev, Queued):
            self._on_queued(ev)
        elif isinstance(ev, QueueIndex):
            self._polling = False
            self._on_index(ev.index)
        elif isinstance(ev, Pose):
            if self._stopping is not None:
                self._lift_from(ev)
            elif self._phase == "locate":
                self._locate(ev)
        elif isinstance(ev, Alarms) and self._phase == "end":
            if self._stopping is not None:
                self._finish(*self._stopping)
            elif ev.active:
                codes = ", ".join(f"0x{a:02x}" for a in ev.active)
                self._finish("error", f"the arm raised alarm {codes} (a move it skipped)")
            else:
                self._finish("finished", "all steps drawn")

    def _on_queued(self, ev: Queued) -> None:
        self._last_queued = ev.index
        if ev.seq == self._marker_seq:
            self._marker, self._marker_seq = ev.index, None
            return
        step, line = self._what.pop(ev.seq, (-1, -1))
        if line >= 0:
            self.last_line = line
        if line == len(self.program.lines) - 1:
            self._marker = ev.index  # the program's closing wait: its index ends the plot
        if step >= 0:
            self._step_of_index[ev.index] = step

    def _on_index(self, index: int) -> None:
        self._current = index
        if self._stopping is None:
            done = [i for i in self._step_of_index if i < index]
            for i in sorted(done):
                step = self._step_of_index.pop(i)
                self.last_finished_step = step
                self._events.append(
                    Progress(step, len(self.plan.steps), i, self.program.step_lines[step][1])
                )
        if self._marker is not None and index >= self._marker:
            self._marker = None
            self._on_marker_reached()

    # ---- where to go on from ------------------------------------------------------------

    def _lift_frames(self, pose: Pose) -> list[Frame]:
        """Pen straight up from ``pose`` to pen-up height at travel speed."""
        _, travel, _ = speeds(self.plan.profile)
        paper = float(self.arm.paper_z([[pose.x, pose.y]])[0])
        z = max(pose.z, paper + self.plan.profile.z_up)
        return [set_ptp_common_params(travel, 100), set_ptp_cmd(pose.x, pose.y, z)]

    def _locate(self, pose: Pose) -> None:
        prog, s = self.program, self.start_step
        k = s
        if s > 0 or self.last_acked_line >= 0:
            lo = max(prog.step_lines[s - 1][1] if s else -1, self.last_acked_line)
            after = targets_after(prog)
            here = np.array([pose.x, pose.y, pose.z])
            reached = lo
            for j in range(max(lo, 0), min(lo + 2, len(prog.lines))):
                if np.abs(after[j] - here).max() <= AT:
                    reached = j
                    break
            while k < len(prog.step_lines) and prog.step_lines[k][1] <= reached:
                k += 1
        self.last_finished_step = k - 1
        if k >= len(prog.step_lines):
            self._finish("finished", "all steps drawn")
            return
        self.start_step = k
        first = prog.step_lines[k][0]
        why = self._way_in(pose, first)
        if why is not None:
            stroke = self.plan.paths[self.plan.steps[k].index].strokes[0]
            self._finish(
                "error",
                f"nothing moved: the arm stands at (x {pose.x:.1f}, y {pose.y:.1f}, z "
                f"{pose.z:.1f}) and the way from there to stroke {stroke} leaves its workspace "
                f"{why}; move it nearer the paper (or home it) first",
            )
            return
        ends = {last: n for n, (_, last) in enumerate(prog.step_lines)}
        self._lines = [(f, -1, -1) for f in self._lift_frames(pose)]
        self._lines += [
            (frame_of(prog.lines[i]), ends.get(i, -1), i) for i in range(first, len(prog.lines))
        ]
        self._phase = "stream"

    def _way_in(self, pose: Pose, first: int) -> str | None:
        """Why the lift from ``pose`` and the travel to program line ``first``'s first move
        would leave the workspace (the plan's own moves were checked when it was made)."""
        _, lifted = self._lift_frames(pose)
        up = ptp_target(lifted)[1:4]
        target = next(
            (t for t in map(line_target, self.program.lines[first:]) if t is not None), None
        )
        for a, b in (((pose.x, pose.y, pose.z), up), (up, target)):
            if b is not None:
                why = why_not_straight(self.arm, a, b)
                if why is not None:
                    return why
        return None

    # ---- stopping -----------------------------------------------------------------------

    def _stop(self, status: str, reason: str) -> None:
        self._stopping = (status, reason)
        # the queue is cleared: of what the arm took, only the finished steps are drawn
        done = self.last_finished_step
        self.last_line = self.program.step_lines[done][1] if done >= 0 else -1
        self.protocol.drop_pending()
        self._marker = self._marker_seq = None
        for frame in (queue_force_stop(), queue_clear(), queue_start(), get_pose()):
            self.protocol.send(frame)

    def _lift_from(self, pose: Pose) -> None:
        for frame in self._lift_frames(pose):
            self.protocol.send(frame)
        self._queue_marker()

    def _finish(self, status: str, reason: str) -> None:
        if self.result is None:
            self.result = Finished(status, reason, self.last_finished_step)
            self._events.append(self.result)


#: Plot a program on a port from plan step ``start_step``; returns (result, job id). Options
#: (baud, log, job_id, controls, on_event, progress_interval, banner_timeout, show_progress)
#: and the job log are :func:`devices.streamer.drive`'s.
stream_dobot = streamer(DobotRun, "dobot", "Dobot version reply")
