"""A simulated EiBotBoard (the AxiDraw's controller), byte for byte on the EBB protocol.

Same driving interface as :class:`~simulators.grbl.GrblSim` (``receive``, ``advance``,
``take_output``, ``next_event``, ``reconnect``), so :class:`~simulators.pty.PtyPlotter` serves
it on a real pty. It models what the host depends on:

* commands end with a carriage return; parsing one takes ``parse_time``;
* ``SM`` and ``SP`` go through a motion queue of one slot behind the move being executed: the
  parser blocks while the slot is full, and ``OK`` is sent when the command enters the slot;
* each ``SM`` moves both motors at constant rates; ``SP`` switches the pen and holds the queue
  for its delay; the pen path is recorded as segments (carriage mm, ``touch`` when pen down);
* refusals in the firmware's shape ``!<n> Err: <message>``: an unknown command, a missing or
  non-integer parameter, a duration outside 1..16777215 ms, a step rate over 25 kHz;
* faults: the link drops at the N-th command (the board is self-powered: it finishes what it
  has queued and keeps its step position), or the N-th command arrives garbled.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from simulators.clock import EventClock
from simulators.toolpath import Contact, Segment

VERSION = b"EBBv13_and_above EB Firmware Version 2.8.1\r\n"
MAX_RATE = 25000.0
MAX_MS = 16777215


@dataclass
class EbbFaults:
    """Injected failures; commands count from 1 since power-up."""

    drop_at_command: int | None = None
    garble_command: int | None = None


@dataclass
class _Motion:
    kind: str  # "move" | "pen"
    ms: int
    da: int = 0
    db: int = 0
    pen_up: bool = True
    index: int = 0  # which received command


class EbbSim(EventClock):
    def __init__(
        self,
        steps_per_mm: float = 80.0,
        faults: EbbFaults | None = None,
        parse_time: float = 0.001,
    ):
        self.steps_per_mm = steps_per_mm
        self.faults = faults or EbbFaults()
        self.parse_time = parse_time
        self.contact = Contact(servo_down=1)
        self.now = 0.0
        self.a = self.b = 0
        self.pen_up = True
        self.servo = {4: 16000, 5: 12000}
        self.motors = (0, 0)
        self.segments: list[Segment] = []
        self.errors: list[str] = []
        self.commands_received = 0
        self.link_down = False
        self.dropped_bytes = 0
        self.button = False
        self._rx = bytearray()
        self._out: list[tuple[float, bytes]] = []
        self._parsing: tuple[str, float, int] | None = None  # (command, done at, index)
        self._blocked: _Motion | None = None
        self._fifo: deque[_Motion] = deque()
        self._running: _Motion | None = None
        self._run_start = self._run_end = 0.0

    # ---- link -------------------------------------------------------------------------

    def receive(self, data: bytes, t: float) -> None:
        self.advance(t)
        if self.link_down:
            self.dropped_bytes += len(data)
            return
        for byte in data:
            self._rx.append(byte)
            if byte == 0x0D:
                self.commands_received += 1
                n = self.commands_received
                if n == self.faults.garble_command:
                    k = self._rx.rfind(b"\r", 0, len(self._rx) - 1) + 1
                    self._rx[k] = ord("X")
                if n == self.faults.drop_at_command:
                    self.drop_link()
                    return
        self._step()

    def drop_link(self) -> None:
        """The USB link is gone; the board keeps running what it already has queued."""
        self.link_down = True
        self._rx.clear()

    def reconnect(self, reset: bool = False) -> None:
        """The host opened the port again. Opening the EBB's port does not reset it."""
        self.link_down = False

    # ---- time -------------------------------------------------------------------------

    def next_event(self) -> float | None:
        return self._earliest(
            self._run_end if self._running is not None else None,
            self._parsing[1] if self._parsing is not None and self._blocked is None else None,
        )

    def _step(self) -> None:
        self._until_still(
            self._end_motion, self._start_queued, self._unblock, self._end_parse, self._parse
        )

    def _end_motion(self) -> bool:
        if self._running is None or self.now < self._run_end - 1e-12:
            return False
        self._finish_motion()
        return True

    def _start_queued(self) -> bool:
        if self._running is not None or not self._fifo:
            return False
        self._start_motion(self._fifo.popleft())
        return True

    def _unblock(self) -> bool:
        """A motion command waiting for room in the FIFO gets it, and its ``OK``."""
        if self._blocked is None or self._fifo:
            return False
        self._fifo.append(self._blocked)
        self._blocked = None
        self._emit(b"OK\r\n")
        return True

    def _end_parse(self) -> bool:
        if self._parsing is None or self._blocked is not None:
            return False
        cmd, done, index = self._parsing
        if self.now < done - 1e-12:
            return False
        self._parsing = None
        self._execute(cmd, index)
        return True

    def _parse(self) -> bool:
        if self._parsing is not None or self._blocked is not None:
            return False
        k = self._rx.find(b"\r")
        if k < 0:
            return False
        raw = bytes(self._rx[:k]).decode("ascii", "replace").strip()
        del self._rx[: k + 1]
        self._parsing = (raw, self.now + self.parse_time, self.commands_received)
        return True

    # ---- motion -----------------------------------------------------------------------

    def _start_motion(self, m: _Motion) -> None:
        self._running = m
        self._run_start = self.now
        self._run_end = self.now + m.ms / 1000.0
        if m.kind == "pen":
            if self.pen_up and not m.pen_up:  # the pen lands: a dot, if nothing follows
                here = self._xy(self.a, self.b)[:2] + (0.0,)
                self.segments.append(Segment(here, here, self.now, self.now, True, m.index))
            self.pen_up = m.pen_up

    def _finish_motion(self) -> None:
        m = self._running
        self._running = None
        if m.kind == "move":
            start = self._xy(self.a, self.b)
            self.a += m.da
            self.b += m.db
            end = self._xy(self.a, self.b)
            self.segments.append(
                Segment(start, end, self._run_start, self._run_end, not self.pen_up, m.index)
            )
        self.now = max(self.now, self._run_end)

    def _xy(self, a: int, b: int) -> tuple[float, float, float]:
        s = 2 * self.steps_per_mm
        return ((a + b) / s, (a - b) / s, 0.0 if not self.pen_up else 1.0)

    def drawn_segments(self) -> list[Segment]:
        """Segments drawn with the pen down."""
        return [s for s in self.segments if s.touch and s.start[:2] != s.end[:2]]

    @property
    def idle(self) -> bool:
        return self._running is None and not self._fifo and self._blocked is None

    def position_mm(self) -> tuple[float, float]:
        x, y, _ = self._xy(self.a, self.b)
        return x, y

    # ---- commands ---------------------------------------------------------------------

    def _error(self, text: str) -> None:
        self.errors.append(text)
        self._emit(f"!8 Err: {text}\r\n".encode())

    def _ints(self, args: list[str], n_min: int, n_max: int, name: str) -> list[int] | None:
        if not n_min <= len(args) <= n_max:
            self._error(f"{name} takes {n_min} to {n_max} parameters, got {len(args)}")
            return None
        try:
            return [int(a) for a in args]
        except ValueError:
            self._error(f"{name}: parameters must be integers: {','.join(args)}")
            return None

    def _execute(self, raw: str, index: int) -> None:
        name, *args = raw.split(",")
        name = name.strip().upper()
        if name == "V":
            self._emit(VERSION)
        elif name == "EM":
            v = self._ints(args, 1, 2, "EM")
            if v is not None:
                self.motors = (v[0], v[1] if len(v) > 1 else v[0])
                self._emit(b"OK\r\n")
        elif name == "SC":
            v = self._ints(args, 2, 2, "SC")
            if v is not None:
                self.servo[v[0]] = v[1]
                self._emit(b"OK\r\n")
        elif name == "SP":
            v = self._ints(args, 1, 3, "SP")
            if v is not None:
                if v[0] not in (0, 1):
                    self._error(f"SP: value must be 0 or 1, got {v[0]}")
                    return
                ms = v[1] if len(v) > 1 else 0
                self._queue(_Motion("pen", ms, pen_up=v[0] == 1, index=index))
        elif name == "SM":
            v = self._ints(args, 2, 3, "SM")
            if v is None:
                return
            ms, da, db = v[0], v[1], v[2] if len(v) > 2 else 0
            if not 1 <= ms <= MAX_MS:
                self._error(f"SM: duration {ms} ms outside 1..{MAX_MS}")
                return
            for axis, steps in (("axis1", da), ("axis2", db)):
                if abs(steps) * 1000.0 / ms > MAX_RATE:
                    self._error(f"SM: {axis} step rate > 25K steps/second")
                    return
            self._queue(_Motion("move", ms, da, db, index=index))
        elif name == "QM":
            busy = self._running is not None
            moving = busy and self._running.kind == "move"
            self._emit(
                f"QM,{int(busy)},{int(moving)},{int(moving)},{int(bool(self._fifo))}\n\r".encode()
            )
        elif name == "QS":
            self._emit(f"{self.a},{self.b}\n\rOK\r\n".encode())
        elif name == "CS":
            self.a = self.b = 0
            self._emit(b"OK\r\n")
        elif name == "QB":
            self._emit(f"{int(self.button)}\r\nOK\r\n".encode())
            self.button = False
        elif name == "ES":
            self._emergency_stop()
        elif name == "QP":
            self._emit(f"{int(self.pen_up)}\r\nOK\r\n".encode())
        else:
            self._error(f"Unknown command '{name}:'")

    def _emergency_stop(self) -> None:
        """Stop the motors where they are and forget the queue."""
        m = self._running
        if m is not None and m.kind == "move":
            frac = (self.now - self._run_start) / max(self._run_end - self._run_start, 1e-12)
            m.da, m.db = int(m.da * frac), int(m.db * frac)
            self._run_end = self.now
            self._finish_motion()
        self._running = None
        self._fifo.clear()
        self._blocked = None
        self._emit(b"0,0,0,0,0\n\rOK\r\n")

    def _queue(self, m: _Motion) -> None:
        if self._fifo:
            self._blocked = m  # the parser waits for the slot; OK when it is taken
        else:
            self._fifo.append(m)
            self._emit(b"OK\r\n")
