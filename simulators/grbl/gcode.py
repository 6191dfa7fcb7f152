"""The G-code lines of a simulated GRBL board, as GRBL 1.1's ``gcode.c`` executes them once
:mod:`simulators.grbl.parser` read them: moves (G0-G3, arcs cut into chords), dwells, spindle
changes, program end and pause, and the work coordinate systems (G10, G28/G30, G92). Each
answers ``ok`` or ``error:N``, some only once the planner has room or has drained."""

from __future__ import annotations

from simulators.grbl.machine import Machine
from simulators.grbl.motion import PLANNER_BLOCKS, arc_points
from simulators.grbl.parser import Command, parse_command, parse_modes


class GcodeLines(Machine):
    """The layer above :class:`~simulators.grbl.machine.Machine` that runs G-code lines."""

    check_mode: bool  # ``$C``: lines are parsed and checked, nothing moves
    g28: list[float]  # the G28 and G30 stored positions, machine mm
    g30: list[float]
    _arc_queue: list[tuple[float, float, float]]  # chord ends of the arc being cut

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
