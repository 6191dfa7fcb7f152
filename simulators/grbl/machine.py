"""The state the layers of a simulated GRBL board share, and what acts on it below the line
parser: replies and errors, the motion plumbing between a line and the planner
(:class:`~simulators.grbl.planner.Planner`), feed hold and cycle start, and the alarms, as
GRBL's ``motion_control.c`` and ``limits.c`` do. Times in s of simulated time, lengths in
machine mm."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable

from simulators.clock import EventClock
from simulators.grbl.motion import Block
from simulators.grbl.parser import Modal
from simulators.grbl.planner import Planner
from simulators.toolpath import Contact, Segment


class Machine(EventClock):
    """The bottom layer of the board. The layers, bottom up: this,
    :class:`~simulators.grbl.gcode.GcodeLines`, :class:`~simulators.grbl.system.SystemCommands`
    and :class:`~simulators.grbl.board.GrblSim`, which sets up the state declared here. Each
    layer uses only the layers below it and this state, as GRBL's files share its globals."""

    settings: dict[int, float]  # the ``$`` settings
    contact: Contact
    motion: Planner
    modal: Modal
    state: str  # "Idle", "Run", "Hold", "Home" or "Alarm"
    alarm: bool  # locked: G-code lines answer ``error:9``
    # what the line parser waits for: "planner", "arc", "drain", "dwell", "homing",
    # "soft-limit" or None, and the action a "planner" or "drain" wait ends with
    wait: str | None
    wait_until: float
    pending_action: Callable[[], None] | None
    parse_line: bytes | None  # the line being parsed
    _line_no: int  # the number of the line being executed
    rx: bytearray  # the serial receive ring
    segments: list[Segment]
    errors: list[tuple[int, int]]  # (line number, code)
    alarms: list[int]
    locked_for_reset: bool  # a critical alarm: nothing is answered until a reset
    reset_armed_at: float | None  # when ``[MSG:Reset to continue]`` is printed
    critical_delay: float
    wcs: list[list[float]]  # G54..G59 offsets, machine mm
    g92: list[float]  # the G92 offset, machine mm

    @abstractmethod
    def reset(self) -> None:
        """Soft reset (0x18)."""

    def _reply(self, data: bytes) -> None:
        self._emit(data)

    def _error(self, code: int) -> None:
        self.errors.append((self._line_no, code))
        self._reply(f"error:{code}\r\n".encode())

    def _after_drain(self, action) -> None:
        """Run ``action`` once the planner has drained (GRBL's buffer synchronisation)."""
        self.wait = "drain"
        self.pending_action = action

    def _work_offset(self) -> list[float]:
        w = self.wcs[self.modal.wcs]
        return [w[i] + self.g92[i] for i in range(3)]

    @property
    def pos(self) -> list[float]:
        """Where the tool stood when it last stopped or a block was cut, machine mm."""
        return self.motion.pos

    @pos.setter
    def pos(self, value) -> None:
        self.motion.pos = value

    @property
    def frozen(self) -> bool:
        """A block of ``faults.freeze_on_line`` is stuck until a reset."""
        return self.motion.frozen

    @property
    def max_planner_used(self) -> int:
        """The most planner blocks ever in use at once."""
        return self.motion.max_used

    def _make_block(self, start, end, motion: int, line: int) -> Block | None:
        spindle = self.modal.spindle_s if self.modal.spindle_on else None
        return self.motion.make_block(start, end, motion == 0, self.modal.feed, line, spindle)

    def _queue(self, block: Block) -> None:
        if self.motion.queue(block, self.now):
            self._start_motion()

    def _start_motion(self) -> None:
        if not self.alarm and self.motion.start(self.now):
            self.state = "Run"

    def _record(self, a, b, t0, t1, line, spindle_s):
        # the path is kept in the work coordinates in effect (the paper's), not machine space
        off = self._work_offset()
        a = tuple(a[i] - off[i] for i in range(3))
        b = tuple(b[i] - off[i] for i in range(3))
        self.segments.extend(self.contact.segments(a, b, t0, t1, line, spindle_s))

    def _finish_block(self) -> None:
        m = self.motion
        m.finish()
        if not m.blocks and not m.hold:
            self.state = "Idle"
        self._start_motion()
        if m.running is None and not m.blocks and not m.hold:
            self.state = "Idle" if not self.alarm else "Alarm"

    def _halt(self) -> None:
        """Stop dead where the tool is now (reset, alarm, power loss)."""
        self.motion.halt(self.now)
        self.parse_line = None
        self.wait = None

    def _feed_hold(self) -> None:
        m = self.motion
        if m.hold or m.frozen or self.state not in ("Run", "Idle"):
            return
        m.feed_hold(self.now)
        self.state = "Hold"

    def _cycle_start(self) -> None:
        if self.motion.release():
            self.state = "Idle"
            self._start_motion()

    def _soft_limit(self) -> None:
        """A target outside the travel: GRBL holds the motion in progress to a controlled stop
        (so the position is kept), and only then raises ``ALARM:2``. The parser waits."""
        if self.motion.running is None and not self.motion.hold:
            self._hard_alarm(2)
            return
        self._feed_hold()
        self.wait = "soft-limit"

    def _hard_alarm(self, code: int) -> None:
        # a limit alarm is a critical event: halt, and nothing more until a reset
        self._halt()
        self.alarm = True
        self.state = "Alarm"
        self.alarms.append(code)
        self._emit(f"ALARM:{code}\r\n".encode())
        self.locked_for_reset = True
        self.rx.clear()
        self.reset_armed_at = self.now + self.critical_delay

    def position(self, t: float | None = None) -> tuple[float, float, float]:
        """Where the tool is at time ``t`` (default: now), machine mm."""
        return self.motion.position(self.now if t is None else t)
