"""The EiBotBoard (EBB) serial protocol as a sans-I/O state machine.

Shaped like :mod:`devices.grbl_protocol`: bytes from the board go in through
:meth:`EbbProtocol.receive_data`, parsed replies come out of :meth:`events_received`,
commands go in through :meth:`send_command`, and :meth:`data_to_send` returns the bytes that
may go on the wire now. No port, clock or thread inside.

The commands used (EBB firmware 2.x syntax, each ended by a carriage return):

* ``SM,<ms>,<steps 1>,<steps 2>``: move both motors by signed step counts in ``ms``
  milliseconds at constant rates; replies ``OK`` once the move is in the board's one-slot
  motion queue (so an ``OK`` also says the move before it has started).
* ``SP,<0|1>,<ms>``: pen down (0) or up (1), then hold the queue for ``ms``; queued like SM.
* ``SC,4,<n>`` / ``SC,5,<n>``: the servo's pen-up / pen-down positions; ``OK``.
* ``EM,<m1>,<m2>``: enable the motors (1: 1/16 microstepping, 0: off); ``OK``.
* ``QM``: motion status, replies ``QM,<cmd>,<m1>,<m2>,<fifo>`` (no ``OK``).
* ``QS``: the motors' step positions, ``<a>,<b>`` then ``OK``.
* ``QB``: whether the button was pressed since the last ``QB``, ``<0|1>`` then ``OK``.
* ``V``: the firmware's version line (no ``OK``).

A refused command is answered by ``!<n> Err: <message>`` instead of its reply. Replies come in
command order, so each acknowledges the oldest command in flight; a connection starts with
``V``, and anything before its version line is left over from an earlier connection. At most
``window`` commands are in flight: enough to hide the link's latency, few enough that a pause
or stop is prompt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from devices.link_events import Ack, CommandQueue, Other, ProtocolError, complete_lines

WINDOW = 3
MOTION = ("SM", "SP")  # commands that go through the motion queue


EbbProtocolError = ProtocolError


@dataclass(frozen=True)
class Error:
    id: int
    command: str
    message: str  # the firmware's line, e.g. "!8 Err: Unknown command 'XY:'"

    def __str__(self) -> str:
        return f"{self.message} (command {self.id}: {self.command})"


@dataclass(frozen=True)
class Version:
    id: int
    text: str


@dataclass(frozen=True)
class MotionStatus:
    """A ``QM`` reply: anything executing, motor 1 moving, motor 2 moving, queue not empty."""

    id: int
    command: bool
    motor1: bool
    motor2: bool
    fifo: bool

    @property
    def idle(self) -> bool:
        return not (self.command or self.motor1 or self.motor2 or self.fifo)


@dataclass(frozen=True)
class StepPosition:
    id: int
    a: int
    b: int


@dataclass(frozen=True)
class Button:
    id: int
    pressed: bool


@dataclass
class _Sent:
    id: int
    command: str
    value: str | None = None  # the data line of a two-line reply (QS, QB)


@dataclass
class EbbProtocol(CommandQueue):
    """Host side of one EBB link. See the module docstring."""

    window: int = WINDOW
    _in: bytearray = field(default_factory=bytearray)

    def send_command(self, command: str) -> int:
        """Queue one command (no terminator); returns its id (0, 1, 2, ...)."""
        command = command.strip()
        if not command or any(c in command for c in "\r\n"):
            raise EbbProtocolError(f"one command at a time: {command!r}")
        return self._enqueue(lambda i: _Sent(i, command))

    def data_to_send(self) -> bytes:
        return b"".join(s.command.encode("ascii") + b"\r" for s in self._fill_window(self.window))

    def receive_data(self, data: bytes) -> None:
        """Feed bytes read from the board; complete lines become events."""
        self._in += data.replace(b"\r", b"\n")
        for text in complete_lines(self._in):
            self._handle(text)

    def _handle(self, text: str) -> None:
        head = self._in_flight[0] if self._in_flight else None
        if head is None:
            self._events.append(Other(text))
            return
        name = head.command.split(",", 1)[0].upper()
        if name == "V" and not text.startswith("EBB"):
            # a reply left over from before this connection (a queued move taken by the board
            # after the link came back): it answers nothing we sent
            self._events.append(Other(text))
        elif text.startswith("!"):
            self._in_flight.popleft()
            self._events.append(Error(head.id, head.command, text))
        elif name == "V" and text.startswith("EBB"):
            self._in_flight.popleft()
            self._events.append(Version(head.id, text))
        elif name == "QM" and text.startswith("QM,"):
            self._in_flight.popleft()
            flags = [f.strip() == "1" for f in text.split(",")[1:5]]
            flags += [False] * (4 - len(flags))
            self._events.append(MotionStatus(head.id, *flags))
        elif text == "OK":
            self._in_flight.popleft()
            if name == "QS" and head.value is not None:
                a, _, b = head.value.partition(",")
                self._events.append(StepPosition(head.id, int(a), int(b)))
            elif name == "QB" and head.value is not None:
                self._events.append(Button(head.id, head.value.strip() == "1"))
            self._events.append(Ack(head.id, head.command))
        elif name in ("QS", "QB", "QP", "ES") and head.value is None:
            head.value = text
        else:
            self._events.append(Other(text))

    def sent_ids(self) -> list[int]:
        """Ids of the commands sent and not yet answered, oldest first."""
        return [s.id for s in self._in_flight]

    def _clear_input(self) -> None:
        self._in.clear()
