"""The ``$`` system commands of a simulated GRBL board, as GRBL 1.1's ``system.c`` runs them:
unlock, homing, the settings and parameter reports, check mode, jogging, the build info and
setting writes (after which the EEPROM write deafens the serial port for a moment)."""

from __future__ import annotations

from simulators.grbl.gcode import GcodeLines
from simulators.grbl.parser import jog_error, modal_report, parameters_report
from simulators.grbl.settings import is_setting_write, settings_report, write_error


class SystemCommands(GcodeLines):
    """The layer above :class:`~simulators.grbl.gcode.GcodeLines` that runs ``$`` lines."""

    home: tuple[float, ...] | None  # where ``$H`` leaves the tool, machine mm
    eeprom_time: float  # how long a setting write deafens the port, s
    eeprom_busy_until: float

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
