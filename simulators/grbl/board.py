"""A GRBL-1.1-like plotter in simulated time, without I/O.

The core of the simulator: bytes arrive with :meth:`GrblSim.receive` at a simulated time, the
machine runs with :meth:`GrblSim.advance`, and its replies come out of :meth:`GrblSim.take_output`
as ``(time, bytes)`` pairs. A pseudo-terminal (``simulators.pty``) or a simulated link wraps it.
It shares nothing with ``devices``: it knows GRBL's wire protocol and G-code, not our planner.

What it models, as the real board does:

* a 128-byte serial receive ring (127 usable); bytes arriving when it is full are dropped, which
  corrupts the line they belonged to (the host must count characters);
* real-time bytes picked out of the stream on arrival: ``?`` status, ``!`` feed hold,
  ``~`` cycle start, 0x18 soft reset;
* a line parser taking ``line_time`` seconds per line, answering ``ok`` once the line is
  planned (so ``ok`` waits while the 15-block planner is full), ``error:N`` for bad lines and
  ``error:9`` while locked by an alarm; ``G4`` answers only after the planner drained and the
  dwell passed, ``M3``/``M5`` wait for the planner to drain;
* motion: G0 at the axes' maximum rates, G1 at the feed, both capped per axis, junction speeds
  by GRBL's junction-deviation rule, each block planned when it starts (backwards from a stop at
  the end of what the planner holds) and run with a trapezoidal speed profile;
* faults: link drop after line N (the board halts, as on a power or USB reset), error on line N,
  alarm on line N (a hard limit: halt, ``ALARM:1``, wait for a reset, then locked until ``$X``);
* critical alarms (hard limit ``ALARM:1``, soft limit ``ALARM:2``) as GRBL 1.1h handles them: the
  board halts, reports the alarm, and only ``critical_delay`` later prints
  ``[MSG:Reset to continue]`` and arms its reset; a reset that arrived before that is discarded,
  and nothing else (not even ``?``) is answered until a reset arrives after it;
* work coordinates (G54-G59, G10 L2/L20, G92, G53, G28/G30, ``$#``), check mode (``$C``) and
  jogging (``$J=``), with the error codes GRBL 1.1h's docs give for malformed lines;
* the tool's path, recorded segment by segment with whether the tool touched the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simulators.grbl.motion import PLANNER_BLOCKS
from simulators.grbl.parser import LINE_MAX, WCS_NAMES, Modal, clean_line
from simulators.grbl.planner import Planner
from simulators.grbl.settings import DEFAULT_SETTINGS
from simulators.grbl.system import SystemCommands
from simulators.toolpath import Contact, Segment

RX_RING = 128  # bytes; one slot stays empty, so 127 usable
BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"


@dataclass
class Faults:
    """Injected failures. Line numbers count complete lines received since power-up, from 1."""

    drop_after_line: int | None = None
    error_on_line: int | None = None
    error_code: int = 20
    alarm_on_line: int | None = None
    alarm_code: int = 1
    # a stuck machine: motion of this line never progresses (``Run``, position unchanged, feed
    # hold ignored) until a reset
    freeze_on_line: int | None = None
    hold_never_completes: bool = False  # a feed hold stays ``Hold:1``


class GrblSim(SystemCommands):
    """See the module docstring. Times are seconds of simulated time. The G-code lines, the
    ``$`` commands and the machine below them are the layers this class stands on
    (:mod:`simulators.grbl.system`, :mod:`simulators.grbl.gcode`,
    :mod:`simulators.grbl.machine`)."""

    def __init__(
        self,
        settings: dict | None = None,
        faults: Faults | None = None,
        contact: Contact | None = None,
        line_time: float = 0.0025,
        homing: bool | None = None,
        eeprom_time: float = 0.02,
        home: tuple[float, float, float] | None = None,
        critical_delay: float = 0.1,
    ):
        self.settings = dict(DEFAULT_SETTINGS)
        if settings:
            self.settings.update({int(k): float(v) for k, v in settings.items()})
        if homing is not None:
            self.settings[22] = 1.0 if homing else 0.0
        self.faults = faults or Faults()
        self.contact = contact or Contact()
        self.line_time = line_time
        self.critical_delay = critical_delay
        self.discarded_resets = 0
        self.eeprom_time = eeprom_time
        # where $H leaves the tool, machine mm; None: as GRBL 1.1 homing toward +X +Y +Z, each
        # axis $27 short of its switch, in the machine space [-max_travel, 0]
        self.home = None if home is None else tuple(float(v) for v in home)
        self.now = 0.0
        self.segments: list[Segment] = []
        self.motion = Planner(self.settings, self.faults, self._record)
        self.lines_received = 0
        self.dropped_bytes = 0
        self.overflows = 0
        self.errors: list[tuple[int, int]] = []  # (line number, code)
        self.alarms: list[int] = []
        self.link_down = False
        self.max_rx_used = 0
        # work coordinate offsets (kept in EEPROM: they survive a reset), G28/G30 positions
        self.wcs = [[0.0, 0.0, 0.0] for _ in WCS_NAMES]
        self.g28 = [0.0, 0.0, 0.0]
        self.g30 = [0.0, 0.0, 0.0]
        self._out: list[tuple[float, bytes]] = []
        self._line_no = 0
        self._boot(power_up=True)

    # ---- power, reset -------------------------------------------------------------

    def _boot(self, power_up: bool = False, alarm: bool = False) -> None:
        self.rx = bytearray()
        self.motion.clear()
        self.modal = Modal()
        self.g92 = [0.0, 0.0, 0.0]  # cleared by a reset
        self._arc_queue: list[tuple[float, float, float]] = []
        self.check_mode = False
        self.parse_line: bytes | None = None
        self.parse_done_at = 0.0
        self.wait: str | None = None  # "planner" | "drain" | "dwell"
        self.wait_until = 0.0
        self.pending_action = None
        self.locked_for_reset = False
        self.reset_armed_at: float | None = None  # when [MSG:Reset to continue] is printed
        self.eeprom_busy_until = -1.0
        locked = alarm or (power_up and self.settings[22] >= 1) or getattr(self, "alarm", False)
        self.alarm = locked
        self.state = "Alarm" if locked else "Idle"
        self._emit(BANNER)
        if locked:
            self._emit(b"[MSG:'$H'|'$X' to unlock]\r\n")

    def reset(self) -> None:
        """Soft reset (0x18). Stopping a moving machine costs its position certainty: alarm 3."""
        if self.locked_for_reset and self.reset_armed_at is not None:
            # GRBL clears any pending reset when it enters the critical-event loop
            self.discarded_resets += 1
            return
        m = self.motion
        moving = m.running is not None and not (m.hold and m.hold_done)
        homing = self.wait == "homing"  # GRBL: ALARM:6, reset during an active homing cycle
        self._halt()
        if self.locked_for_reset:
            self.locked_for_reset = False
            self._boot(alarm=True)
            return
        if moving or homing:
            code = 6 if homing else 3
            self.alarms.append(code)
            self._emit(f"ALARM:{code}\r\n".encode())
        self._boot(alarm=moving or homing)

    def reconnect(self, reset: bool = True) -> None:
        """The host opened the port again (after a drop); with ``reset`` the board reboots."""
        self.link_down = False
        if reset:
            self._boot(alarm=self.alarm)

    # ---- input --------------------------------------------------------------------

    def receive(self, data: bytes, t: float) -> None:
        """Bytes arrive from the host at time ``t`` (≥ the last ``advance``)."""
        self.advance(t)
        if self.link_down:
            return
        for b in data:
            if self.locked_for_reset and b != 0x18:
                if b not in (0x3F, 0x21, 0x7E):
                    self.dropped_bytes += 1  # the ring is flushed by the reset anyway
                continue
            if b == 0x3F:  # ?
                self._emit(self.status_report().encode() + b"\r\n")
            elif b == 0x21:  # !
                self._feed_hold()
            elif b == 0x7E:  # ~
                self._cycle_start()
            elif b == 0x18:
                self.reset()
            elif self.now < self.eeprom_busy_until:
                self.dropped_bytes += 1  # interrupts off while EEPROM is written
            elif len(self.rx) >= RX_RING - 1:
                self.dropped_bytes += 1
                self.overflows += 1
            else:
                self.rx.append(b)
                self.max_rx_used = max(self.max_rx_used, len(self.rx))
                if b == 0x0A:
                    self.lines_received += 1
                    if (
                        self.faults.drop_after_line is not None
                        and self.lines_received == self.faults.drop_after_line
                    ):
                        self.drop_link()
                        return
        self._step_parser()

    def drop_link(self) -> None:
        """The link is gone and the board halts where it is (power or USB reset)."""
        moving = self.motion.running is not None
        self._halt()
        self.link_down = True
        self.alarm = self.alarm or moving
        self.rx.clear()

    # ---- time ---------------------------------------------------------------------

    def next_event(self) -> float | None:
        """The next simulated time at which something happens by itself, or None."""
        times = []
        if self.motion.running is not None:
            times.append(self.motion.running.t_end)
        if self.motion.hold and not self.motion.hold_done:
            times.append(self.motion.hold_until)
        if self.parse_line is not None and self.wait is None:
            times.append(self.parse_done_at)
        if self.wait in ("dwell", "homing"):
            times.append(self.wait_until)
        if self.eeprom_busy_until > self.now:
            times.append(self.eeprom_busy_until)
        if self.reset_armed_at is not None:
            times.append(self.reset_armed_at)
        return min(times) if times else None

    def advance(self, t: float) -> None:
        """Run the machine until time ``t``. Its state changes only at its events (the parser
        and motion are moved on at each), so nothing is left to bring up to ``t``."""
        self._run_events_until(t)

    def _step(self) -> None:
        if self.reset_armed_at is not None and self.now >= self.reset_armed_at - 1e-12:
            self.reset_armed_at = None
            self._emit(b"[MSG:Reset to continue]\r\n")
        m = self.motion
        if m.hold and not m.hold_done and self.now >= m.hold_until - 1e-12:
            m.hold_done = True
        if self.wait == "soft-limit" and m.hold_done:
            m.hold = m.hold_done = False
            self._hard_alarm(2)
        if m.running is not None and self.now >= m.running.t_end - 1e-12:
            self._finish_block()
        if self.wait == "dwell" and self.now >= self.wait_until - 1e-12:
            self.wait = None
            self._reply(b"ok\r\n")
        if self.wait == "homing" and self.now >= self.wait_until - 1e-12:
            self._finish_homing()
        self._step_parser()
        self._start_motion()

    # ---- parser -------------------------------------------------------------------

    def _step_parser(self) -> None:
        """Move the parser on as far as it can at the current time."""
        for _ in range(64):
            if self.link_down or self.locked_for_reset or not self._end_wait():
                return
            if self.parse_line is not None:
                if self.now + 1e-12 < self.parse_done_at:
                    return
                line, self.parse_line = self.parse_line, None
                self._execute(line)
                continue
            k = self.rx.find(b"\n")
            if k < 0:
                return
            raw = bytes(self.rx[: k + 1])
            del self.rx[: k + 1]
            self.parse_line = raw
            self.parse_done_at = self.now + self.line_time
            self._line_no = self.lines_received - self.rx.count(b"\n")

    def _end_wait(self) -> bool:
        """End the wait the last line left the parser in if it can end now; whether the parser
        is free to go on."""
        m = self.motion
        if self.wait == "planner":
            if m.used() >= PLANNER_BLOCKS:
                return False
            self.wait = None
            self.pending_action()
            self._reply(b"ok\r\n")
            self._start_motion()
        elif self.wait == "arc":
            self._queue_arc_chords()
            if self._arc_queue:
                return False
            self.wait = None
            self._reply(b"ok\r\n")
        elif self.wait == "drain":
            if m.running is not None or m.blocks:
                return False
            self.wait = None
            self.pending_action()
        elif self.wait in ("dwell", "soft-limit", "homing"):
            return False
        return True

    def _execute(self, raw: bytes) -> None:
        line_no = self._line_no
        text = clean_line(raw)
        # GRBL stores a line without spaces or comments in an 80-byte buffer, one byte its end
        if len(text) >= LINE_MAX:
            self._error(11)
            return
        if not text:
            self._reply(b"ok\r\n")
            return
        if self.faults.alarm_on_line is not None and line_no == self.faults.alarm_on_line:
            self._hard_alarm(self.faults.alarm_code)
            return
        if self.faults.error_on_line is not None and line_no == self.faults.error_on_line:
            self._error(self.faults.error_code)
            return
        if text.startswith("$"):
            self._system(text)
            return
        if self.alarm:
            self._error(9)
            return
        self._gcode(text)

    # ---- status -------------------------------------------------------------------

    def status_report(self) -> str:
        """The ``<...>`` line GRBL answers ``?`` with (without its line end)."""
        x, y, z = self.position()
        state = self.state
        m = self.motion
        if m.hold:
            state = "Hold:0" if m.hold_done or self.now >= m.hold_until else "Hold:1"
        elif self.alarm:
            state = "Alarm"
        elif self.check_mode:
            state = "Check"
        elif m.running is not None:
            state = "Run"
        elif self.wait == "dwell":
            state = "Idle"
        free = PLANNER_BLOCKS - m.used()
        feed = 0.0 if m.running is None else m.running.v_nom * 60
        s = self.modal.spindle_s if self.modal.spindle_on else 0
        return (
            f"<{state}|MPos:{x:.3f},{y:.3f},{z:.3f}|Bf:{free},{RX_RING - 1 - len(self.rx)}"
            f"|FS:{feed:.0f},{s}>"
        )

    # ---- results ------------------------------------------------------------------

    def drawn_segments(self) -> list[Segment]:
        """Segments drawn on the paper with XY motion."""
        return [
            s
            for s in self.segments
            if s.touch and math.hypot(s.end[0] - s.start[0], s.end[1] - s.start[1]) > 1e-9
        ]

    @property
    def idle(self) -> bool:
        return (
            self.motion.running is None
            and not self.motion.blocks
            and self.parse_line is None
            and self.wait is None
            and b"\n" not in self.rx
        )
