"""A simulated Dobot Magician, byte for byte on its binary serial protocol.

Same driving interface as :class:`~simulators.grbl.GrblSim` (``receive``, ``advance``,
``take_output``, ``next_event``, ``reconnect``), so :class:`~simulators.pty.PtyPlotter` serves
it on a real pty. It shares nothing with ``devices/``: its frame codec and kinematics are its
own, written from the protocol and the arm's geometry (:mod:`simulators.dobot_arm`). It
models what a host depends on:

* frames ``AA AA len id ctrl params checksum``; taking one takes ``parse_time``; a frame with a
  bad length or checksum is dropped without an answer, and so is a frame of an id the arm does
  not know or with params of the wrong size; the search for the next header goes on;
* immediate commands are answered when taken; queued ones (ctrl bit 1) go into a command queue
  of ``queue_size`` and are answered with their 64-bit queue index (a queued command that finds
  the queue full is dropped unanswered, like a frame the arm cannot take);
* the queue runs one command at a time while execution is started: ``SetPTPCmd`` moves the
  tool tip in a straight line (MOVL_XYZ, mode 2) or joint-interpolated (MOVJ_XYZ, mode 1) from
  rest to rest, a trapezoid at the PTP speed and acceleration times their ratios; a target out
  of reach or past a joint limit raises an alarm and the command is skipped without moving;
  ``SetWAITCmd`` holds; ``SetHOMECmd`` runs a homing cycle of ``home_seconds`` to the home pose;
* the pose (``GetPose``: tip x, y, z, r and the joint angles) follows the joints, and the tool
  offset of ``SetEndEffectorParams``; ``GetQueuedCmdCurrentIndex`` is the executing command's
  index, or the last one's when idle;
* the pen path is recorded as :class:`Segment` s in the paper's frame (x, y on the paper, z
  above it), ``touch`` when the tip is on the paper (within ``contact`` mm of its plane);
* faults: the link drops when the N-th frame arrives (the arm is self-powered: it goes on with
  its queue), the N-th frame arrives garbled, or the N-th reply leaves garbled.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass

from simulators import dobot_arm as arm
from simulators.clock import EventClock
from simulators.dobot_arm import HOME_JOINTS
from simulators.toolpath import Contact, Segment

VERSION = (3, 7, 0)
ALARM_INVERSE_KINEMATICS = 0x11  # plan: the target has no joint solution
ALARM_JOINT_LIMIT = 0x12  # plan: the solution passes a joint limit

# params a frame must carry, by id and whether it sets (rw = 1); None: anything
_PARAMS = {
    (2, 0): 0, (10, 0): 0, (20, 0): 0, (21, 1): 0, (31, 1): 4, (60, 1): 12, (60, 0): 0,
    (81, 1): 16, (83, 1): 8, (84, 1): 17, (110, 1): 4, (240, 1): 0, (241, 1): 0, (242, 1): 0,
    (245, 1): 0, (246, 0): 0,
}  # fmt: skip


@dataclass
class DobotFaults:
    """Injected failures; frames count from 1 since power-up, replies likewise."""

    drop_at_frame: int | None = None
    garble_frame: int | None = None
    garble_reply: int | None = None


def _sum_check(payload: bytes) -> int:
    return (256 - sum(payload) % 256) % 256


def _frame(fid: int, ctrl: int, params: bytes = b"") -> bytes:
    payload = bytes([fid, ctrl]) + params
    return b"\xaa\xaa" + bytes([len(payload)]) + payload + bytes([_sum_check(payload)])


@dataclass
class _Job:
    index: int
    fid: int
    params: bytes


@dataclass
class _Running:
    job: _Job
    t0: float
    t1: float
    start: tuple[float, float, float]  # joints at the start, degrees
    end: tuple[float, float, float]
    linear: bool  # straight in Cartesian space (else joint-interpolated)


class DobotSim(EventClock):
    def __init__(
        self,
        paper_origin: tuple[float, float] = (170.0, 100.0),
        paper_rotation: float = -90.0,
        paper_plane: tuple[float, float, float] = (0.0, 0.0, -55.0),
        faults: DobotFaults | None = None,
        parse_time: float = 0.002,
        queue_size: int = 32,
        home_seconds: float = 10.0,
        contact: float = 0.05,
    ):
        self.paper_origin = paper_origin
        self.paper_rotation = paper_rotation
        self.paper_plane = paper_plane
        self.faults = faults or DobotFaults()
        self.parse_time = parse_time
        self.queue_size = queue_size
        self.home_seconds = home_seconds
        self.contact_mm = contact
        self.contact = Contact(paper_z=0.0)  # for render_path: segments' z is above the paper
        self.now = 0.0
        self.joints = HOME_JOINTS
        self.bias = (0.0, 0.0, 0.0)
        self.r = 0.0
        self.ptp = [100.0, 100.0]  # xyz velocity mm/s, acceleration mm/s²
        self.ratio = [100.0, 100.0]  # percent
        self.executing = True
        self.alarms: set[int] = set()
        self.segments: list[Segment] = []
        self.arm_path: list[tuple[tuple, tuple, bool]] = []  # arm-frame tip moves
        self.frames_received = 0
        self.replies_sent = 0
        self.dropped_frames = 0
        self.link_down = False
        self.dropped_bytes = 0
        self._rx = bytearray()
        self._out: list[tuple[float, bytes]] = []
        self._parsing: tuple[bytes, float] | None = None  # (payload, done at)
        self._queue: deque[_Job] = deque()
        self._next_index = 1  # 0 is the index reported before anything has run
        self._last_index = 0
        self._running: _Running | None = None

    # ---- geometry -----------------------------------------------------------------------

    def tip(self, joints=None) -> tuple[float, float, float]:
        """The tool tip (arm frame, mm) for ``joints`` (degrees; default: now)."""
        return arm.tip(joints or self.joints, self.bias)

    def solve(self, x: float, y: float, z: float) -> tuple[float, float, float] | None:
        """Joint angles (degrees) putting the tip at (x, y, z), or None (no solution)."""
        return arm.solve(x, y, z, self.bias)

    def to_paper(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        """Arm-frame point -> paper frame (x, y on the sheet, z above its surface)."""
        dx, dy = p[0] - self.paper_origin[0], p[1] - self.paper_origin[1]
        t = math.radians(self.paper_rotation)
        a, b, c = self.paper_plane
        return (
            dx * math.cos(t) + dy * math.sin(t),
            -dx * math.sin(t) + dy * math.cos(t),
            p[2] - (a * p[0] + b * p[1] + c),
        )

    # ---- link ---------------------------------------------------------------------------

    def _reply(self, fid: int, ctrl: int, params: bytes = b"") -> None:
        if self.link_down:
            return
        data = bytearray(_frame(fid, ctrl, params))
        self.replies_sent += 1
        if self.replies_sent == self.faults.garble_reply:
            data[-1] ^= 0x5A
        self._out.append((self.now, bytes(data)))

    def receive(self, data: bytes, t: float) -> None:
        self.advance(t)
        if self.link_down:
            self.dropped_bytes += len(data)
            return
        self._rx += data
        self._step()

    def drop_link(self) -> None:
        """The USB link is gone; the arm goes on with its queue."""
        self.link_down = True
        self._rx.clear()
        self._parsing = None

    def reconnect(self, reset: bool = False) -> None:
        """The host opened the port again; opening it does not reset the Magician."""
        self.link_down = False

    def _next_frame(self) -> bytes | None:
        """The payload (id, ctrl, params) of the next good frame in the receive buffer."""
        while True:
            k = self._rx.find(b"\xaa\xaa")
            if k < 0:
                del self._rx[: max(len(self._rx) - 1, 0)]
                return None
            del self._rx[:k]
            if len(self._rx) < 3:
                return None
            n = self._rx[2]
            if n < 2:
                del self._rx[:2]
                self.dropped_frames += 1
                continue
            if len(self._rx) < 4 + n:
                return None
            payload = bytes(self._rx[3 : 3 + n])
            check = self._rx[3 + n]
            self.frames_received += 1
            if self.frames_received == self.faults.drop_at_frame:
                self.drop_link()
                return None
            if self.frames_received == self.faults.garble_frame:
                check ^= 0x5A
            if check != _sum_check(payload):
                del self._rx[:2]
                self.dropped_frames += 1
                continue
            del self._rx[: 4 + n]
            return payload

    # ---- time ---------------------------------------------------------------------------

    def next_event(self) -> float | None:
        return self._earliest(
            self._running.t1 if self._running is not None else None,
            self._parsing[1] if self._parsing is not None else None,
        )

    def _step(self) -> None:
        self._until_still(self._end_move, self._start_move, self._end_parse, self._start_parse)

    def _end_move(self) -> bool:
        if self._running is None or self.now < self._running.t1 - 1e-12:
            return False
        self._finish_running()
        return True

    def _start_move(self) -> bool:
        if self._running is not None or not self._queue or not self.executing:
            return False
        self._start(self._queue.popleft())
        return True

    def _end_parse(self) -> bool:
        if self._parsing is None or self.now < self._parsing[1] - 1e-12:
            return False
        payload, _ = self._parsing
        self._parsing = None
        self._execute(payload)
        return True

    def _start_parse(self) -> bool:
        if self._parsing is not None or self.link_down:
            return False
        payload = self._next_frame()
        if payload is None:
            return False
        self._parsing = (payload, self.now + self.parse_time)
        return True

    # ---- the queue ----------------------------------------------------------------------

    def _start(self, job: _Job) -> None:
        self._last_index = job.index
        here = self.joints
        if job.fid == 84:
            mode, x, y, z, r = struct.unpack("<B4f", job.params)
            target = self.solve(x, y, z)
            linear = mode != 1
            if target is None:
                self.alarms.add(ALARM_INVERSE_KINEMATICS)
                return
            if not arm.path_within_limits(here, target, linear, self.bias):
                self.alarms.add(ALARM_JOINT_LIMIT)
                return
            a, b = self.tip(here), self.tip(target)
            dist = math.dist(a, b)  # MOVJ timed like MOVL: the host here sends MOVL only
            v = self.ptp[0] * self.ratio[0] / 100.0
            acc = self.ptp[1] * self.ratio[1] / 100.0
            self.r = r
            self._running = _Running(job, self.now, self.now + arm.trapezoid(dist, v, acc), here,
                                     target, linear)  # fmt: skip
        elif job.fid == 110:
            (ms,) = struct.unpack("<I", job.params)
            self._running = _Running(job, self.now, self.now + ms / 1000.0, here, here, True)
        elif job.fid == 31:
            self._running = _Running(
                job, self.now, self.now + self.home_seconds, here, HOME_JOINTS, False
            )
        elif job.fid == 83:
            self.ratio = list(struct.unpack("<2f", job.params))

    def _joints_at(self, run: _Running, t: float) -> tuple[float, float, float]:
        """Joints along ``run`` at time ``t`` (the trapezoid's share of the way)."""
        total = run.t1 - run.t0
        s = 1.0 if total <= 0 else arm.trapezoid_share(min(max((t - run.t0) / total, 0.0), 1.0))
        if run.linear:
            p, q = self.tip(run.start), self.tip(run.end)
            return self.solve(*(u + s * (w - u) for u, w in zip(p, q, strict=True))) or run.end
        return tuple(u + s * (w - u) for u, w in zip(run.start, run.end, strict=True))

    def _finish_running(self, at: float | None = None) -> None:
        run = self._running
        self._running = None
        t = run.t1 if at is None else at
        end = run.end if at is None else self._joints_at(run, at)
        if run.job.fid in (84, 31) and end != run.start:
            self._record(self.tip(run.start), self.tip(end), run.t0, t, run.job.index)
        self.joints = end
        self.now = max(self.now, t)

    def _record(self, a, b, t0, t1, index) -> None:
        pa, pb = self.to_paper(a), self.to_paper(b)
        on_a, on_b = pa[2] <= self.contact_mm, pb[2] <= self.contact_mm
        self.segments.append(Segment(pa, pb, t0, t1, on_a and on_b, index))
        if on_b and not on_a:  # the pen lands: a dot, if nothing follows
            self.segments.append(Segment(pb, pb, t1, t1, True, index))
        self.arm_path.append((a, b, on_a and on_b))

    # ---- commands -----------------------------------------------------------------------

    def _execute(self, payload: bytes) -> None:
        fid, ctrl, params = payload[0], payload[1], payload[2:]
        rw, queued = ctrl & 1, ctrl & 2
        need = _PARAMS.get((fid, rw))
        if need is None or len(params) != need or (queued and fid not in (31, 83, 84, 110)):
            self.dropped_frames += 1  # an id, direction or size the arm does not take
            return
        if queued:
            if len(self._queue) >= self.queue_size:
                self.dropped_frames += 1
                return
            job = _Job(self._next_index, fid, params)
            self._next_index += 1
            self._queue.append(job)
            self._reply(fid, ctrl, struct.pack("<Q", job.index))
            return
        reply = b""
        if fid == 2:
            reply = bytes(VERSION)
        elif fid == 10:
            reply = struct.pack("<8f", *self.tip(), self.r, *self.joints, self.r)
        elif fid == 20:
            bits = bytearray(16)
            for a in self.alarms:
                bits[a // 8] |= 1 << (a % 8)
            reply = bytes(bits)
        elif fid == 21:
            self.alarms.clear()
        elif fid == 60:
            self.bias = struct.unpack("<3f", params) if rw else self.bias
        elif fid == 81:
            v, _, acc, _ = struct.unpack("<4f", params)
            self.ptp = [v, acc]
        elif fid == 83:
            self.ratio = list(struct.unpack("<2f", params))
        elif fid == 240:
            self.executing = True
        elif fid == 241:
            self.executing = False
        elif fid == 242:
            self.executing = False
            if self._running is not None:
                self._finish_running(at=self.now)
        elif fid == 245:
            self._queue.clear()
        elif fid == 246:
            reply = struct.pack("<Q", self._last_index)
        self._reply(fid, ctrl, reply)

    # ---- what a test reads --------------------------------------------------------------

    @property
    def idle(self) -> bool:
        return self._running is None and not self._queue

    def pen_up(self) -> bool:
        return self.to_paper(self.tip())[2] > self.contact_mm

    def drawn_segments(self) -> list[Segment]:
        """Segments drawn with the pen on the paper."""
        return [s for s in self.segments if s.touch and s.start[:2] != s.end[:2]]
