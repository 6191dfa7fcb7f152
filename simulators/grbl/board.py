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

from simulators.clock import EventClock
from simulators.grbl.motion import PLANNER_BLOCKS, Block, arc_points
from simulators.grbl.parser import (
    LINE_MAX,
    WCS_NAMES,
    Command,
    Modal,
    clean_line,
    jog_error,
    modal_report,
    parameters_report,
    parse_command,
    parse_modes,
)
from simulators.grbl.planner import Planner
from simulators.grbl.settings import (
    DEFAULT_SETTINGS,
    is_setting_write,
    settings_report,
    write_error,
)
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


class GrblSim(EventClock):
    """See the module docstring. Times are seconds of simulated time."""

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

    # ---- power, reset -----------------------------------------------------------------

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

    # ---- input ------------------------------------------------------------------------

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

    # ---- time -------------------------------------------------------------------------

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

    # ---- parser -----------------------------------------------------------------------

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

    def _queue_arc_chords(self) -> None:
        """Plan the chords of the arc being cut while the planner has room."""
        m = self.motion
        while self._arc_queue and m.used() < PLANNER_BLOCKS:
            end = self._arc_queue.pop(0)
            blk = self._make_block(m.planned_end(), end, 1, self._line_no)
            if blk is not None:
                m.blocks.append(blk)
                if m.replan(self.now):
                    self._start_motion()
            self._start_motion()

    def _reply(self, data: bytes) -> None:
        self._emit(data)

    def _error(self, code: int) -> None:
        self.errors.append((self._line_no, code))
        self._reply(f"error:{code}\r\n".encode())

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

    def _system(self, text: str) -> None:
        if text == "$X":
            if self.alarm:
                self.alarm = False
                self.state = "Idle"
                self._reply(b"[MSG:Caution: Unlocked]\r\n")
            self._reply(b"ok\r\n")
        elif text == "$H":
            if self.settings[22] < 1:
                self._error(5)
                return
            self._after_drain(self._start_homing)
        elif text == "$$":
            for line in settings_report(self.settings):
                self._reply(line)
            self._reply(b"ok\r\n")
        elif text == "$G":
            self._reply(modal_report(self.modal))
            self._reply(b"ok\r\n")
        elif text == "$#":
            for line in parameters_report(self.wcs, self.g28, self.g30, self.g92):
                self._reply(line)
        elif text == "$C":
            self.check_mode = not self.check_mode
            if self.check_mode:
                self._reply(b"[MSG:Enabled]\r\nok\r\n")
            else:  # leaving check mode resets the board, as GRBL does
                self._reply(b"[MSG:Disabled]\r\nok\r\n")
                self.reset()
        elif text.startswith("$J="):
            self._jog(text[3:])
        elif text == "$I":
            self._reply(b"[VER:1.1h.sim:]\r\n[OPT:V,15,128]\r\nok\r\n")
        elif is_setting_write(text):
            self._write_setting(text)
        else:
            self._error(3)

    def _write_setting(self, text: str) -> None:
        """``$N=value``: refused while anything moves; the EEPROM write then deafens the port."""
        if self.motion.running is not None or self.motion.blocks:
            self._error(8)
            return
        k, v = text[1:].split("=")
        code = write_error(self.settings, int(k), float(v))
        if code is not None:
            self._error(code)
            return
        self.settings[int(k)] = float(v)
        self.eeprom_busy_until = self.now + self.eeprom_time
        self._reply(b"ok\r\n")

    def _start_homing(self) -> None:
        """``$H`` as GRBL 1.1 runs it: Z first, then X and Y together, each group seeking its
        switches at ``$25``, then pulling off, touching again and pulling off at ``$24``
        (``$27`` each); the ``ok`` comes when the tool stands at the home position."""
        seek, feed, pulloff = self.settings[25] / 60.0, self.settings[24] / 60.0, self.settings[27]
        here, home = tuple(self.pos), self._homed_position()
        above = (here[0], here[1], home[2])
        t = self.now
        for a, b in ((here, above), (above, home)):
            d = max(abs(p - q) for p, q in zip(a, b, strict=True))
            t1 = t + (d + pulloff) / seek + 3 * pulloff / feed
            if a != b:
                self._record(a, b, t, t1, self._line_no, None)
            t = t1
        self.state = "Home"
        self.wait = "homing"
        self.wait_until = t

    def _homed_position(self) -> tuple[float, float, float]:
        if self.home is not None:
            return self.home
        return (-self.settings[27],) * 3

    def _finish_homing(self) -> None:
        self.wait = None
        self.pos = list(self._homed_position())
        self.alarm = False
        self.state = "Idle"
        self._reply(b"ok\r\n")

    def _jog(self, body: str) -> None:
        """``$J=``: a G1 at its own F, in axis words only, leaving the modal state as it was."""
        if self.alarm:
            self._error(9)
            return
        code = jog_error(body)
        if code is not None:
            self._error(code)
            return
        m = self.modal
        saved = (m.motion, m.feed, m.absolute, m.inches)
        self._gcode("G1" + body)
        m.motion, m.feed, m.absolute, m.inches = saved

    def _gcode(self, text: str) -> None:
        cmd = parse_command(text, self.modal)
        if isinstance(cmd, int):
            self._error(cmd)
            return
        if cmd.special is not None and cmd.special not in (28, 30):
            self._coordinates(cmd.special, cmd.words)
            return
        code = parse_modes(cmd, self.modal)
        if code is not None:
            self._error(code)
            return
        if cmd.program_end and not self.check_mode:
            self._after_drain(self._program_end)
        elif cmd.program_pause and not self.check_mode:
            self._after_drain(self._program_pause)
        elif "S" in cmd.words and cmd.spindle is None:
            self.modal.spindle_s = int(cmd.words["S"])
            self._reply(b"ok\r\n")
        elif self.check_mode:
            self._reply(b"ok\r\n")  # parsed and checked; nothing moves
        elif cmd.dwell:
            self._dwell(cmd.words)
        elif cmd.spindle is not None:
            self._spindle(cmd.spindle, int(cmd.words.get("S", self.modal.spindle_s)))
        else:
            self._move(cmd)

    def _after_drain(self, action) -> None:
        """Run ``action`` once the planner has drained (GRBL's buffer synchronisation)."""
        self.wait = "drain"
        self.pending_action = action

    def _program_end(self) -> None:
        # M2 / M30: GRBL finishes the motion queued before it, then resets the modes a program
        # end resets (G1 G17 G90 G94 G54 M5 M9; units, feed value and G92 stay)
        modal = self.modal
        modal.motion = 1
        modal.absolute = True
        modal.wcs = 0
        modal.spindle_on = False
        self._reply(b"ok\r\n")

    def _program_pause(self) -> None:
        # M0: GRBL drains the planner, then holds (Hold:0) until a cycle start; lines after it
        # are still parsed and queued meanwhile.
        self.motion.hold = True
        self.motion.hold_done = True
        self.state = "Hold"
        self._reply(b"ok\r\n")

    def _dwell(self, words: dict[str, float]) -> None:
        if "P" not in words:
            self._error(28)
            return
        if words["P"] < 0:
            self._error(4)
            return
        seconds = words["P"]

        def do_dwell():
            self.wait = "dwell"
            self.wait_until = self.now + seconds
            self.state = "Idle"

        self._after_drain(do_dwell)

    def _spindle(self, on: bool, s: int) -> None:
        def do_spindle():
            self.modal.spindle_on = on
            self.modal.spindle_s = s
            self._reply(b"ok\r\n")

        # GRBL synchronises the planner on every spindle change
        self._after_drain(do_spindle)

    def _move(self, cmd: Command) -> None:
        """A line that moves (or only sets the motion mode): G0/G1/G2/G3, G28/G30."""
        modal, words, special = self.modal, cmd.words, cmd.special
        if cmd.motion is not None:
            modal.motion = cmd.motion
        if cmd.arc and special is None and not any(k in words for k in "XY"):
            self._error(26 if not cmd.axes else 32)  # an arc needs an in-plane axis word
            return
        if not cmd.axes and special is None:
            self._reply(b"ok\r\n")  # a bare G0/G1 only sets the motion mode
            return
        if modal.motion in (1, 2, 3) and not modal.feed and special is None:
            self._error(22)
            return
        base = self.motion.planned_end()
        target = self._target(cmd, base)
        if special in (28, 30):
            self._go_home_via(target, tuple(self.g28 if special == 28 else self.g30))
        elif self.settings[20] >= 1 and not self._within_travel(target):
            self._soft_limit()
        elif cmd.arc:
            points = arc_points(
                base, target, words, modal.motion == 2, modal.scale, self.settings[12]
            )
            if isinstance(points, int):
                self._error(points)
                return
            self._arc_queue = points
            self.wait = "arc"
        else:
            self._line_to(base, target)

    def _target(self, cmd: Command, base: tuple) -> tuple[float, float, float]:
        """Where the line's axis words send the tool, machine mm."""
        scale = self.modal.scale
        target = list(base)
        off = [0.0] * 3 if cmd.machine else self._work_offset()
        for i, k in enumerate("XYZ"):
            if k in cmd.words:
                v = cmd.words[k] * scale
                target[i] = v + off[i] if self.modal.absolute or cmd.machine else base[i] + v
        return tuple(target)

    def _within_travel(self, target: tuple) -> bool:
        limits = (self.settings[130], self.settings[131], self.settings[132])
        # GRBL 1.1 homing toward the positive ends: the machine space is [-max_travel, 0]
        return all(-limits[i] - 1e-9 <= target[i] <= 1e-9 for i in range(3))

    def _line_to(self, base: tuple, target: tuple) -> None:
        block = self._make_block(base, target, self.modal.motion, self._line_no)
        if block is None:
            self._reply(b"ok\r\n")  # zero-length: GRBL drops it
            return

        if self.motion.used() >= PLANNER_BLOCKS:
            self.wait = "planner"
            self.pending_action = lambda: self._queue(block)
            return
        self._queue(block)
        self._reply(b"ok\r\n")
        self._start_motion()

    # ---- coordinate systems -----------------------------------------------------------

    def _work_offset(self) -> list[float]:
        w = self.wcs[self.modal.wcs]
        return [w[i] + self.g92[i] for i in range(3)]

    def _coordinates(self, g: float, words: dict[str, float]) -> None:
        """G10 L2/L20, G28.1, G30.1 and G92: set offsets or stored positions, no motion."""
        scale = self.modal.scale
        pos = self.motion.planned_end()
        given = {i: words[k] * scale for i, k in enumerate("XYZ") if k in words}
        if g == 10:
            if "L" not in words or "P" not in words:
                self._error(28)
                return
            n = int(words["P"])
            if words["L"] not in (2, 20) or not 0 <= n <= 6:
                self._error(20 if words["L"] not in (2, 20) else 29)
                return
            w = self.wcs[(n or self.modal.wcs + 1) - 1]
            for i, v in given.items():
                w[i] = v if words["L"] == 2 else pos[i] - self.g92[i] - v
        elif g == 92:
            if not given:
                self._error(26)
                return
            for i, v in given.items():
                self.g92[i] = pos[i] - self.wcs[self.modal.wcs][i] - v
        else:
            (self.g28 if g == 28.1 else self.g30)[:] = pos
        self._reply(b"ok\r\n")

    def _go_home_via(self, via: tuple, stored: tuple) -> None:
        """G28/G30: a rapid to the intermediate point, then to the stored machine position."""

        def go():
            m = self.motion
            a = self._make_block(m.planned_end(), via, 0, self._line_no)
            if a is not None:
                m.blocks.append(a)
            b = self._make_block(m.planned_end(), stored, 0, self._line_no)
            if b is not None:
                m.blocks.append(b)
            self.modal.motion = 0
            self._reply(b"ok\r\n")
            self._start_motion()

        self._after_drain(go)

    # ---- motion (simulators.grbl.planner) ---------------------------------------------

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

    # ---- status -----------------------------------------------------------------------

    def position(self, t: float | None = None) -> tuple[float, float, float]:
        """Where the tool is at time ``t`` (default: now), machine mm."""
        return self.motion.position(self.now if t is None else t)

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

    # ---- results ----------------------------------------------------------------------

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
