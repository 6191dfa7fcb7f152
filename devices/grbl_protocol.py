"""The GRBL serial protocol as a sans-I/O state machine.

Shaped like the ``websockets`` library's ``Protocol``: bytes from the board go in through
:meth:`GrblProtocol.receive_data`, parsed messages come out of :meth:`events_received`, lines to
stream go in through :meth:`send_line` (and real-time commands through :meth:`feed_hold` and
friends), and :meth:`data_to_send` returns the bytes that may go on the wire *now*. No port, no
clock, no thread inside: the caller passes ``now`` (seconds, any monotonic origin) where timing
matters, so tests and simulated-time benchmarks drive it exactly as the serial streamer does.

Streaming follows GRBL's character-counting rule: GRBL's receive buffer holds 128 bytes, of which
127 are usable; a line may be sent when the bytes of every sent-but-unacknowledged line plus this
one fit. Each ``ok`` or ``error:N`` acknowledges the oldest such line. ``mode="send-response"``
keeps at most one line in flight instead (slow but simple: every line waits a round trip).
``$`` commands (settings writes, ``$H``, ``$X``) are sent alone, with nothing else in flight and
nothing after them until they are acknowledged, because GRBL drops bytes while it writes EEPROM.
Real-time commands (``?``, ``!``, ``~``, 0x18) bypass the buffer. A soft reset, an alarm that
resets the board, or a new start-up banner means every line in flight is lost.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from devices.grbl_messages import alarm_text, error_text
from devices.link_events import Ack, CommandQueue, Other, ProtocolError, complete_lines

RX_BUFFER_SIZE = 128
RX_USABLE = RX_BUFFER_SIZE - 1
STATUS_INTERVAL = 0.2  # s: status queries at most 5 times a second
MAX_LINE = 80  # GRBL's LINE_BUFFER_SIZE; longer lines are error:11 on the board


# ---- events -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Error:
    id: int
    line: str
    code: int
    message: str

    def __str__(self) -> str:
        return f"error:{self.code} {self.message} (line {self.id}: {self.line})"


@dataclass(frozen=True)
class Alarm:
    code: int
    message: str

    def __str__(self) -> str:
        return f"ALARM:{self.code} {self.message}"


@dataclass(frozen=True)
class Status:
    """A ``<...>`` report. ``state``: Idle, Run, Hold, Jog, Alarm, Door, Check, Home, Sleep;
    ``substate``: e.g. 0 in ``Hold:0`` (hold complete); positions in mm; ``planner_free`` and
    ``rx_free`` from ``Bf:``; ``feed`` from ``FS:``."""

    state: str
    substate: int | None
    mpos: tuple[float, ...] | None
    wpos: tuple[float, ...] | None
    planner_free: int | None
    rx_free: int | None
    line_number: int | None
    feed: float | None
    raw: str


@dataclass(frozen=True)
class Reset:
    """The board started (power-up, soft reset, or reset after an alarm): its banner."""

    banner: str
    lost: tuple[int, ...]  # ids of lines that were in flight and are gone


@dataclass(frozen=True)
class Message:
    """A ``[...]`` feedback message, e.g. ``[MSG:'$H'|'$X' to unlock]``."""

    text: str


@dataclass(frozen=True)
class Setting:
    key: int
    value: str


_STATUS_RE = re.compile(r"^<([^>]*)>$")
_BANNER_RE = re.compile(r"^Grbl \S+ \[.*\]$")


def parse_status(text: str) -> Status:
    """Parse a GRBL 1.1 status report such as ``<Run|MPos:1.000,2.000,0.000|Bf:12,96|FS:500,0>``."""
    m = _STATUS_RE.match(text)
    if not m:
        raise ValueError(f"not a status report: {text!r}")
    fields = m.group(1).split("|")
    state, _, sub = fields[0].partition(":")
    values: dict[str, str] = {}
    for f in fields[1:]:
        k, _, v = f.partition(":")
        values[k] = v

    def nums(key):
        if key not in values:
            return None
        return tuple(float(x) for x in values[key].split(","))

    bf = nums("Bf")
    fs = nums("FS") or nums("F")
    ln = values.get("Ln")
    return Status(
        state=state,
        substate=int(sub) if sub.isdigit() else None,
        mpos=nums("MPos"),
        wpos=nums("WPos"),
        planner_free=int(bf[0]) if bf else None,
        rx_free=int(bf[1]) if bf and len(bf) > 1 else None,
        line_number=int(ln) if ln and ln.isdigit() else None,
        feed=fs[0] if fs else None,
        raw=text,
    )


@dataclass
class _Sent:
    id: int
    line: str
    size: int  # bytes on the wire, with the newline


@dataclass
class GrblProtocol(CommandQueue):
    """Host side of one GRBL link. See the module docstring."""

    mode: str = "count"  # "count" (character counting) | "send-response"
    rx_size: int = RX_USABLE
    status_interval: float = STATUS_INTERVAL
    _out: bytearray = field(default_factory=bytearray)
    _in: bytearray = field(default_factory=bytearray)
    _last_status_query: float | None = None
    _status_outstanding: bool = False
    ready: bool = False  # a banner and then a status report seen since the last reset
    _syncing: bool = False
    alarm: bool = False
    last_status: Status | None = None

    def __post_init__(self):
        if self.mode not in ("count", "send-response"):
            raise ProtocolError(f"unknown streaming mode {self.mode!r}")

    # ---- host → board ---------------------------------------------------------------------

    def send_line(self, line: str) -> int:
        """Queue one line (no newline) for streaming; returns its id (0, 1, 2, ...)."""
        line = line.strip()
        if "\n" in line or "\r" in line:
            raise ProtocolError("one line at a time")
        if len(line) + 1 > min(MAX_LINE, self.rx_size):
            raise ProtocolError(f"line longer than GRBL accepts ({len(line)} chars): {line!r}")
        if any(c in line for c in "?!~\x18"):
            raise ProtocolError(f"real-time characters inside a line: {line!r}")
        return self._enqueue(lambda i: _Sent(i, line, len(line.encode("ascii")) + 1))

    def feed_hold(self) -> None:
        self._out += b"!"

    def cycle_start(self) -> None:
        self._out += b"~"

    def soft_reset(self) -> None:
        """Ctrl-X: the board stops, forgets its buffers and prints its banner again."""
        self._out += b"\x18"
        self.ready = False
        self._syncing = False

    def query_status(self, now: float) -> bool:
        """Send ``?`` if the last one was at least ``status_interval`` ago; True if sent."""
        if self._last_status_query is not None and now - self._last_status_query < (
            self.status_interval - 1e-9
        ):
            return False
        self._last_status_query = now
        self._status_outstanding = True
        self._out += b"?"
        return True

    def data_to_send(self) -> bytes:
        """Bytes that may be written now: real-time bytes, then every queued line that fits."""
        if self.ready:
            self._fill()
        data = bytes(self._out)
        self._out.clear()
        return data

    def _fill(self) -> None:
        used = sum(s.size for s in self._in_flight)
        while self._pending:
            nxt = self._pending[0]
            if self._in_flight and (
                self.mode == "send-response"
                or nxt.line.startswith("$")
                or self._in_flight[-1].line.startswith("$")
            ):
                break
            if used + nxt.size > self.rx_size:
                break
            self._pending.popleft()
            self._in_flight.append(nxt)
            used += nxt.size
            self._out += nxt.line.encode("ascii") + b"\n"

    # ---- board → host ---------------------------------------------------------------------

    def receive_data(self, data: bytes) -> None:
        """Feed bytes read from the board; complete lines become events."""
        self._in += data
        for text in complete_lines(self._in):
            self._handle(text)

    def _handle(self, text: str) -> None:
        if text == "ok":
            self._events.append(Ack(*self._acknowledge()))
        elif text.startswith("error:"):
            code = int(text[6:]) if text[6:].isdigit() else -1
            i, line = self._acknowledge()
            self._events.append(Error(i, line, code, error_text(code)))
        elif text.startswith("ALARM:"):
            code = int(text[6:]) if text[6:].isdigit() else -1
            self.alarm = True
            self._events.append(Alarm(code, alarm_text(code)))
        elif text.startswith("<"):
            try:
                st = parse_status(text)
            except ValueError:
                self._events.append(Other(text))
                return
            self._status_outstanding = False
            self.last_status = st
            self.alarm = st.state == "Alarm"
            if self._syncing:
                # the first status after a banner: no older banner can still be on its way
                self._syncing = False
                self.ready = True
            self._events.append(st)
        elif _BANNER_RE.match(text):
            lost = tuple(s.id for s in self._in_flight)
            self._in_flight.clear()
            self.ready = False
            # A banner may be stale (the board's power-up banner arriving after our reset was
            # sent): stream only once a status reply proves this banner was the last one.
            self._syncing = True
            self._out += b"?"
            self._events.append(Reset(text, lost))
        elif text.startswith("[") and text.endswith("]"):
            if "'$H'|'$X' to unlock" in text:
                self.alarm = True
            self._events.append(Message(text[1:-1]))
        elif text.startswith("$") and "=" in text:
            k, _, v = text[1:].partition("=")
            if k.isdigit():
                self._events.append(Setting(int(k), v))
            else:
                self._events.append(Other(text))
        else:
            self._events.append(Other(text))

    def _acknowledge(self) -> tuple[int, str]:
        if not self._in_flight:
            # An ok for nothing we sent: GRBL answers a bare newline too; report it as id -1.
            return -1, ""
        s = self._in_flight.popleft()
        if s.line.startswith("$X"):
            self.alarm = False
        return s.id, s.line

    # ---- introspection --------------------------------------------------------------------

    @property
    def buffered_bytes(self) -> int:
        """Bytes GRBL's receive buffer holds for us by our count."""
        return sum(s.size for s in self._in_flight)

    def _clear_input(self) -> None:
        """After a lost link: no partial line, and no banner trusted until the next one."""
        self._in.clear()
        self.ready = False
        self._syncing = False
