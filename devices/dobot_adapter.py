"""The Dobot Magician's program: a plan as Dobot commands, and their time.

The program reuses :class:`devices.gcode.Program`'s shape. ``lines`` are the commands as text,
one frame each (``SetPTPCmd,2,<x>,<y>,<z>,<r>`` in the arm's frame, mm; see
:func:`frame_of`), so a program can be read, hashed and logged like G-code; ``moves`` say what
each does in the plan's bed coordinates with z the height above the paper (a "rapid" pen-up
move, a "feed" on the paper, lasting ``seconds``), so the as-plotted preview and the medium
model read an arm's program as they read a Z plotter's; ``step_lines`` give each plan step's
commands, so ordering, job logs and resume work unchanged.

The header (two immediate commands: the tool's offset and the PTP speed and acceleration at
100 %) is sent by the run after it has found the arm idle. A draw step is: the travel speed
ratio, a move to the path's start at pen-up height, the drawing speed ratio, the pen down onto
the paper, the path's vertices, and the pen up. Its last command is the pen-up: once the arm's
queue index has passed it, the stroke is drawn. The program ends with the travel ratio, a move
to the park point and a zero wait, whose index marks the end of the last move.

The plan is checked against the arm's workspace (:func:`devices.arm.check_plan`) when the
program is made, before any port is opened. :class:`devices.adapter.DobotAdapter` streams it
(:mod:`devices.dobot_run`).
"""

from __future__ import annotations

import math

import numpy as np

from devices.arm import ArmSpec, check_plan
from devices.dobot_protocol import (
    MOVL_XYZ,
    Frame,
    set_end_effector_params,
    set_ptp_cmd,
    set_ptp_common_params,
    set_ptp_coordinate_params,
    set_wait_cmd,
)
from devices.gcode import Move, Program, fmt
from devices.one_pen import emit_draw_steps
from devices.plan import Plan
from devices.profiles import Profile, ProfileError

PARSE = 0.002  # s, the arm's time to take one frame
FRAME_BYTES = 6  # header, length, id, ctrl, checksum: a frame's bytes besides its params


def arm_of(profile: Profile) -> ArmSpec:
    if profile.arm is None:
        raise ProfileError(f"{profile.source}: a dobot profile needs an [arm] table")
    return profile.arm


def speeds(profile: Profile) -> tuple[float, float, float]:
    """PTP speed at 100 % (mm/s) and the travel and drawing ratios (percent)."""
    v = max(profile.feed_travel, profile.feed_draw) / 60.0
    return v, 100.0 * profile.feed_travel / 60.0 / v, 100.0 * profile.feed_draw / 60.0 / v


def move_seconds(length: float, v: float, a: float) -> float:
    """A MOVL move of ``length`` mm from rest to rest at most ``v`` mm/s, ``a`` mm/s²."""
    if length <= 0:
        return 0.0
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


def header_lines(profile: Profile) -> list[str]:
    arm = arm_of(profile)
    v, _, _ = speeds(profile)
    return [
        f"SetEndEffectorParams,{fmt(arm.x_bias)},0,{fmt(arm.z_bias)}",
        f"SetPTPCoordinateParams,{fmt(v)},{fmt(profile.acceleration)}",
    ]


def frame_of(line: str) -> Frame:
    """The frame a program line stands for."""
    name, *args = line.split(",")
    v = [float(a) for a in args]
    if name == "SetPTPCmd":
        return set_ptp_cmd(v[1], v[2], v[3], v[4], mode=int(v[0]))
    if name == "SetPTPCommonParams":
        return set_ptp_common_params(v[0], v[1])
    if name == "SetWAITCmd":
        return set_wait_cmd(int(v[0]))
    if name == "SetEndEffectorParams":
        return set_end_effector_params(*v)
    if name == "SetPTPCoordinateParams":
        return set_ptp_coordinate_params(*v)
    raise ValueError(f"not a Dobot program line: {line!r}")


class _Emitter:
    def __init__(self, profile: Profile):
        self.p = profile
        self.arm = arm_of(profile)
        self.v, self.travel_ratio, self.draw_ratio = speeds(profile)
        self.lines: list[str] = []
        self.moves: list[Move] = []
        self.here = np.array([0.0, 0.0, profile.z_up])  # bed x, y and height above paper
        self.ratio = None

    def command(self, text: str, kind="none", target=None, seconds=0.0, feed=0.0) -> None:
        if target is not None:
            self.here = np.asarray(target, float)
        self.moves.append(Move(len(self.lines), kind, tuple(self.here), feed, seconds))
        self.lines.append(text)

    def speed(self, ratio: float) -> None:
        self.command(f"SetPTPCommonParams,{fmt(ratio)},100")
        self.ratio = ratio

    def move_to(self, bed_xy, height: float, kind: str) -> None:
        axy = self.arm.to_arm(bed_xy)[0]
        z = float(self.arm.paper_z(axy)[0]) + height
        target = np.array([bed_xy[0], bed_xy[1], height], float)
        # the move is straight in the arm's frame, which is a rotation and shift of the bed's
        # and keeps lengths; the paper plane's tilt adds the z change along it
        here_arm = self.arm.to_arm(self.here[:2])[0]
        here_z = float(self.arm.paper_z(here_arm)[0]) + self.here[2]
        length = float(np.linalg.norm([*(axy - here_arm), z - here_z]))
        v = self.v * self.ratio / 100.0
        seconds = move_seconds(length, v, self.p.acceleration)
        x, y = (fmt(c) for c in axy)
        self.command(f"SetPTPCmd,{MOVL_XYZ},{x},{y},{fmt(z)},0", kind, target, seconds, v * 60)


def to_dobot(plan: Plan) -> Program:
    """The plan as Dobot commands, checked against the arm's workspace. See the module
    docstring."""
    p = plan.profile
    arm = arm_of(p)
    check_plan(arm, p.z_up, plan)
    em = _Emitter(p)
    for text in header_lines(p):
        em.command(text)
    header = len(em.lines)

    def draw(xy: np.ndarray) -> None:
        em.speed(em.travel_ratio)
        em.move_to(xy[0], p.z_up, "rapid")
        em.speed(em.draw_ratio)
        for point in xy:
            em.move_to(point, 0.0, "feed")
        em.move_to(xy[-1], p.z_up, "rapid")

    step_lines = emit_draw_steps(plan, em.lines, draw, "Dobot")
    em.speed(em.travel_ratio)
    em.move_to(arm.to_bed(arm.park)[0], p.z_up, "rapid")
    em.command("SetWAITCmd,0")
    return Program(em.lines, em.moves, step_lines, header, [])


def link_times(
    program: Program, profile: Profile, parse: float = PARSE
) -> tuple[np.ndarray, float]:
    """When each program command is answered (s, at the host) and when motion ends, sending
    one frame at a time and keeping at most ``queue_ahead`` queued commands unexecuted (the
    host learns an index has moved one poll's round trip late)."""
    arm = arm_of(profile)
    bt = 10.0 / profile.baud
    out_latency = 0.001

    def rtt(params_out: int, params_back: int) -> float:
        return (
            (2 * FRAME_BYTES + params_out + params_back) * bt
            + out_latency
            + parse
            + (profile.latency)
        )

    poll = rtt(0, 8)
    t = 2 * rtt(0, 3) + 2 * rtt(0, 8)  # version, queue start, drain marker, pose
    n = len(program.lines)
    recv = np.zeros(n)
    start = np.zeros(n)  # when each queued command begins to execute
    motion_end = t
    queued = []  # program lines that went into the arm's queue, in order
    for j, (line, mv) in enumerate(zip(program.lines, program.moves, strict=True)):
        params = len(frame_of(line).params)
        if j < program.header_lines:
            t += rtt(params, 0)
            recv[j] = t
            continue
        if len(queued) >= arm.queue_ahead:
            # room once the command queue_ahead back has begun (seen one poll later)
            t = max(t, start[queued[-arm.queue_ahead]] + poll)
        arrive = t + (FRAME_BYTES + params) * bt + out_latency + parse
        t += rtt(params, 8)
        recv[j] = t
        start[j] = max(arrive, motion_end)
        motion_end = start[j] + mv.seconds
        queued.append(j)
    return recv, motion_end


def estimate_dobot(program: Program, profile: Profile) -> float:
    """Estimated run time (s) of a Dobot program, link and queue included."""
    return link_times(program, profile)[1]
