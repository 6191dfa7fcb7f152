"""The Dobot Magician's serial protocol as a sans-I/O state machine.

Shaped like :mod:`devices.ebb_protocol`: frames go in through :meth:`DobotProtocol.send`,
:meth:`data_to_send` returns the bytes that may go on the wire now, bytes from the arm go in
through :meth:`receive_data` and parsed replies come out of :meth:`events_received`. No port,
clock or thread inside (the caller passes ``now`` where a deadline is kept).

A frame (Dobot Magician Communication Protocol, little-endian)::

    0xAA 0xAA  len  id  ctrl  params...  checksum

``len`` counts ``id``, ``ctrl`` and the params (so 2..255); ``ctrl`` bit 0 is *rw* (1: set,
0: get) and bit 1 *isQueued* (1: put the command in the arm's command queue); the checksum is
the two's complement of the low byte of the sum of ``id``, ``ctrl`` and the params, so that sum
plus the checksum is 0 modulo 256. The arm answers every frame it accepts with a frame of the
same id: a get with its values, an immediate set with no params, a queued command with the
64-bit index the queue gave it. The protocol has no error reply: a frame the arm cannot take
(a bad checksum or length) is not answered, so the host sees silence.

Commands used here (id: what, params):

* 2 GetDeviceVersion: reply 3 bytes (major, minor, revision).
* 10 GetPose: reply x, y, z, r (mm, degrees) and the four joint angles, eight float32.
* 20 GetAlarmsState: reply the alarm bits (16 bytes).  21 ClearAllAlarmsState.
* 31 SetHOMECmd (queued): uint32 reserved.
* 60 SetEndEffectorParams: x, y, z bias of the tool, float32 mm.
* 81 SetPTPCoordinateParams: xyz velocity, r velocity, xyz acceleration, r acceleration.
* 83 SetPTPCommonParams (may be queued): velocity ratio, acceleration ratio, percent.
* 84 SetPTPCmd (queued): mode (uint8) then x, y, z, r float32; mode 2 is MOVL_XYZ, a
  straight line in Cartesian space from rest to rest.
* 110 SetWAITCmd (queued): uint32 ms.
* 240 SetQueuedCmdStartExec, 241 SetQueuedCmdStopExec, 242 SetQueuedCmdForceStopExec,
  245 SetQueuedCmdClear; 246 GetQueuedCmdCurrentIndex: reply uint64, the index of the queued
  command the arm is executing (or executed last).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from devices.link_events import CommandQueue, ProtocolError

HEADER = b"\xaa\xaa"
RW = 0x01
QUEUED = 0x02
MOVL_XYZ = 2

GET_DEVICE_VERSION = 2
GET_POSE = 10
GET_ALARMS = 20
CLEAR_ALARMS = 21
SET_HOME_CMD = 31
SET_END_EFFECTOR = 60
SET_PTP_COORDINATE = 81
SET_PTP_COMMON = 83
SET_PTP_CMD = 84
SET_WAIT_CMD = 110
QUEUE_START = 240
QUEUE_STOP = 241
QUEUE_FORCE_STOP = 242
QUEUE_CLEAR = 245
GET_QUEUE_INDEX = 246

NAMES = {
    GET_DEVICE_VERSION: "GetDeviceVersion",
    GET_POSE: "GetPose",
    GET_ALARMS: "GetAlarmsState",
    CLEAR_ALARMS: "ClearAllAlarmsState",
    SET_HOME_CMD: "SetHOMECmd",
    SET_END_EFFECTOR: "SetEndEffectorParams",
    SET_PTP_COORDINATE: "SetPTPCoordinateParams",
    SET_PTP_COMMON: "SetPTPCommonParams",
    SET_PTP_CMD: "SetPTPCmd",
    SET_WAIT_CMD: "SetWAITCmd",
    QUEUE_START: "SetQueuedCmdStartExec",
    QUEUE_STOP: "SetQueuedCmdStopExec",
    QUEUE_FORCE_STOP: "SetQueuedCmdForceStopExec",
    QUEUE_CLEAR: "SetQueuedCmdClear",
    GET_QUEUE_INDEX: "GetQueuedCmdCurrentIndex",
}


DobotProtocolError = ProtocolError


def checksum(payload: bytes) -> int:
    """The frame checksum of ``payload`` (id, ctrl and params): two's complement of its sum."""
    return (-sum(payload)) & 0xFF


@dataclass(frozen=True)
class Frame:
    """One frame: command ``id`` (0..255), the two ctrl bits and the raw ``params``."""

    id: int
    rw: bool = False
    queued: bool = False
    params: bytes = b""

    def encode(self) -> bytes:
        if not 0 <= self.id <= 255 or len(self.params) > 253:
            raise DobotProtocolError(f"no such frame: id {self.id}, {len(self.params)} bytes")
        payload = bytes([self.id, (RW if self.rw else 0) | (QUEUED if self.queued else 0)])
        payload += self.params
        return HEADER + bytes([len(payload)]) + payload + bytes([checksum(payload)])

    @property
    def name(self) -> str:
        return NAMES.get(self.id, f"command {self.id}")


@dataclass(frozen=True)
class Malformed:
    """Bytes that were not a frame: a bad length or checksum (``raw``: the bytes dropped)."""

    reason: str
    raw: bytes

    def __str__(self) -> str:
        return f"{self.reason} ({self.raw[:16].hex(' ')})"


class FrameDecoder:
    """Frames out of a byte stream. Bytes before a header are skipped; a frame whose length or
    checksum is wrong is reported as :class:`Malformed` and the search goes on from the byte
    after its header (so a damaged frame cannot swallow the good one behind it)."""

    def __init__(self):
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Frame | Malformed]:
        self._buf += data
        out: list[Frame | Malformed] = []
        while True:
            k = self._buf.find(HEADER)
            if k < 0:
                del self._buf[: max(len(self._buf) - 1, 0)]  # keep a lone trailing 0xAA
                return out
            del self._buf[:k]
            if len(self._buf) < 3:
                return out
            n = self._buf[2]
            if n < 2:
                out.append(Malformed(f"frame length {n} < 2", bytes(self._buf[:3])))
                del self._buf[:2]
                continue
            if len(self._buf) < 4 + n:
                return out
            payload = bytes(self._buf[3 : 3 + n])
            got = self._buf[3 + n]
            if got != checksum(payload):
                raw = bytes(self._buf[: 4 + n])
                out.append(
                    Malformed(f"checksum 0x{got:02x}, expected 0x{checksum(payload):02x}", raw)
                )
                del self._buf[:2]
                continue
            del self._buf[: 4 + n]
            ctrl = payload[1]
            out.append(Frame(payload[0], bool(ctrl & RW), bool(ctrl & QUEUED), payload[2:]))

    def clear(self) -> None:
        self._buf.clear()


def decode_frames(data: bytes) -> list[Frame | Malformed]:
    """Every frame (or malformed stretch) in ``data``."""
    return FrameDecoder().feed(data)


# ---- command builders ----------------------------------------------------------------------


def get_device_version() -> Frame:
    return Frame(GET_DEVICE_VERSION)


def get_pose() -> Frame:
    return Frame(GET_POSE)


def get_alarms() -> Frame:
    return Frame(GET_ALARMS)


def clear_alarms() -> Frame:
    return Frame(CLEAR_ALARMS, rw=True)


def set_home_cmd() -> Frame:
    return Frame(SET_HOME_CMD, rw=True, queued=True, params=struct.pack("<I", 0))


def set_end_effector_params(x_bias: float, y_bias: float, z_bias: float) -> Frame:
    return Frame(SET_END_EFFECTOR, rw=True, params=struct.pack("<3f", x_bias, y_bias, z_bias))


def set_ptp_coordinate_params(velocity: float, acceleration: float) -> Frame:
    """Cartesian PTP speed (mm/s) and acceleration (mm/s²); the r axis gets the same."""
    params = struct.pack("<4f", velocity, velocity, acceleration, acceleration)
    return Frame(SET_PTP_COORDINATE, rw=True, params=params)


def set_ptp_common_params(velocity_ratio: float, acceleration_ratio: float, queued=True) -> Frame:
    params = struct.pack("<2f", velocity_ratio, acceleration_ratio)
    return Frame(SET_PTP_COMMON, rw=True, queued=queued, params=params)


def set_ptp_cmd(x: float, y: float, z: float, r: float = 0.0, mode: int = MOVL_XYZ) -> Frame:
    params = struct.pack("<B4f", mode, x, y, z, r)
    return Frame(SET_PTP_CMD, rw=True, queued=True, params=params)


def set_wait_cmd(ms: int) -> Frame:
    return Frame(SET_WAIT_CMD, rw=True, queued=True, params=struct.pack("<I", ms))


def queue_start() -> Frame:
    return Frame(QUEUE_START, rw=True)


def queue_force_stop() -> Frame:
    return Frame(QUEUE_FORCE_STOP, rw=True)


def queue_clear() -> Frame:
    return Frame(QUEUE_CLEAR, rw=True)


def get_queue_index() -> Frame:
    return Frame(GET_QUEUE_INDEX)


def ptp_target(frame: Frame) -> tuple[int, float, float, float, float]:
    """(mode, x, y, z, r) of a SetPTPCmd frame."""
    return struct.unpack("<B4f", frame.params)


# ---- replies -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reply:
    """The arm's answer to command ``seq`` (the number :meth:`DobotProtocol.send` gave it)."""

    seq: int
    frame: Frame


@dataclass(frozen=True)
class Queued(Reply):
    index: int  # the arm's queue index of the command


@dataclass(frozen=True)
class Pose(Reply):
    x: float
    y: float
    z: float
    r: float
    joints: tuple[float, float, float, float]


@dataclass(frozen=True)
class QueueIndex(Reply):
    index: int  # the queued command executing now (or last executed)


@dataclass(frozen=True)
class Version(Reply):
    version: tuple[int, int, int]


@dataclass(frozen=True)
class Alarms(Reply):
    bits: bytes

    @property
    def active(self) -> list[int]:
        """Numbers of the alarm bits set (bit k of byte j is alarm 8 j + k)."""
        return [8 * j + k for j, b in enumerate(self.bits) for k in range(8) if b >> k & 1]


@dataclass(frozen=True)
class BadReply:
    """Something the host cannot take as the answer to command ``seq``: a malformed frame, a
    frame of another id, or values of the wrong size."""

    seq: int
    command: str
    problem: str

    def __str__(self) -> str:
        return f"{self.problem} (in reply to {self.command}, command {self.seq})"


@dataclass(frozen=True)
class Unsolicited:
    """A frame or malformed bytes when no command was waiting for an answer."""

    what: Frame | Malformed


def parse_reply(seq: int, sent: Frame, got: Frame) -> Reply | BadReply:
    """The typed reply to ``sent`` in frame ``got``."""
    if got.id != sent.id:
        return BadReply(seq, sent.name, f"a reply of id {got.id} ({got.name})")
    p = got.params
    try:
        if sent.queued:
            return Queued(seq, got, struct.unpack("<Q", p)[0])
        if sent.id == GET_POSE:
            v = struct.unpack("<8f", p)
            return Pose(seq, got, *v[:4], tuple(v[4:]))
        if sent.id == GET_QUEUE_INDEX:
            return QueueIndex(seq, got, struct.unpack("<Q", p)[0])
        if sent.id == GET_DEVICE_VERSION:
            return Version(seq, got, tuple(struct.unpack("<3B", p)))
        if sent.id == GET_ALARMS:
            return Alarms(seq, got, bytes(p))
    except struct.error:
        return BadReply(seq, sent.name, f"{len(p)} bytes of values")
    return Reply(seq, got)


@dataclass
class _Sent:
    id: int
    frame: Frame
    at: float = 0.0


@dataclass
class DobotProtocol(CommandQueue):
    """Host side of one Dobot link: at most ``window`` commands unanswered (the Dobot's own
    library waits for each answer: 1). See the module docstring."""

    window: int = 1
    _decoder: FrameDecoder = field(default_factory=FrameDecoder)

    def send(self, frame: Frame) -> int:
        """Queue one frame; returns its sequence number (0, 1, 2, ...)."""
        frame.encode()  # refuse an impossible frame here, not at the wire
        return self._enqueue(lambda seq: _Sent(seq, frame))

    def data_to_send(self, now: float = 0.0) -> bytes:
        """The frames that may go out now (``now``: s, when they are written)."""
        moved = self._fill_window(self.window)
        for s in moved:
            s.at = now
        return b"".join(s.frame.encode() for s in moved)

    def receive_data(self, data: bytes) -> None:
        for item in self._decoder.feed(data):
            head = self._in_flight.popleft() if self._in_flight else None
            if head is None:
                self._events.append(Unsolicited(item))
            elif isinstance(item, Malformed):
                self._events.append(
                    BadReply(head.id, head.frame.name, f"a malformed frame: {item}")
                )
            else:
                self._events.append(parse_reply(head.id, head.frame, item))

    def overdue(self, now: float, timeout: float) -> tuple[int, str] | None:
        """(seq, command name) of the oldest command unanswered for over ``timeout`` s."""
        if self._in_flight and now - self._in_flight[0].at > timeout:
            head = self._in_flight[0]
            return head.id, head.frame.name
        return None

    def _clear_input(self) -> None:
        self._decoder.clear()
