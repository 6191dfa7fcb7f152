"""The AxiDraw / EiBotBoard program: a plan as EBB commands, and their time.

The program reuses :class:`devices.gcode.Program`'s shape: ``lines`` are EBB commands, ``moves``
say what each does (an ``SM`` is a "rapid" (pen up) or "feed" (pen down) move to its end in
carriage mm lasting ``seconds``; an ``SP`` is a "sync" holding ``seconds``), and ``step_lines``
give each plan step's commands, so ordering, previews, job logs and resume work unchanged.

A draw step is: the pen-up travel to the path's start, ``SP,0`` (pen down), the path's moves,
``SP,1`` (pen up). Its last command is the pen-up: once the board has taken it, the stroke will
be finished (the board keeps running what it has queued even if the link drops).
:class:`devices.adapter.EbbAdapter` streams it (:mod:`devices.ebb_run`).
"""

from __future__ import annotations

import math

import numpy as np

from devices.ebb_motion import MAX_STEP_RATE, carriage_mm, motor_steps, plan_polyline
from devices.ebb_protocol import MOTION, WINDOW
from devices.gcode import Move, Program
from devices.one_pen import emit_draw_steps
from devices.plan import Plan
from devices.profiles import Profile, ProfileError

USB_FRAME = 0.001  # s, host to board


def check_profile(profile: Profile) -> None:
    """Refuse feeds the board cannot step: the fastest motor turns at (|vx| + |vy|) steps/mm."""
    worst = max(profile.feed_travel, profile.feed_draw) / 60.0 * np.sqrt(2) * profile.steps_per_mm
    if worst > MAX_STEP_RATE:
        raise ProfileError(
            f"{profile.source}: feeds need {worst:.0f} steps/s on a diagonal; the EBB steps at "
            f"most {MAX_STEP_RATE:.0f} per motor (lower [feeds] travel/draw or steps_per_mm)"
        )


class _Emitter:
    def __init__(self, profile: Profile):
        self.p = profile
        self.lines: list[str] = []
        self.moves: list[Move] = []
        self.a = self.b = 0  # absolute motor position, steps
        self.per_step = 1.0 / (2 * profile.steps_per_mm)

    def command(self, text: str, kind: str = "none", seconds: float = 0.0, feed: float = 0.0):
        x, y = (self.a + self.b) * self.per_step, (self.a - self.b) * self.per_step
        self.moves.append(Move(len(self.lines), kind, (x, y, self.p.z_up), feed, seconds))
        self.lines.append(text)

    def pen(self, up: bool) -> None:
        ms = int(round(self.p.dwell * 1000))
        self.command(f"SP,{1 if up else 0},{ms}", "sync", ms / 1000.0)

    def path(self, xy: np.ndarray, up: bool) -> None:
        p = self.p
        feed = p.feed_travel if up else p.feed_draw
        start = carriage_mm(np.array([[self.a, self.b]]), p.steps_per_mm)
        xy = np.vstack([start, np.asarray(xy, float)])
        kind = "rapid" if up else "feed"
        for ms, da, db in plan_polyline(
            xy, feed / 60.0, p.acceleration, p.junction_deviation, p.steps_per_mm
        ):
            self.a += da
            self.b += db
            mm = math.hypot(da + db, da - db) * self.per_step
            self.command(f"SM,{ms},{da},{db}", kind, ms / 1000.0, mm / ms * 6e4)


def header_commands(profile: Profile) -> list[str]:
    """Motors on at 1/16 microstepping, the servo's up and down positions."""
    return ["EM,1,1", f"SC,4,{profile.servo_up}", f"SC,5,{profile.servo_down}"]


def to_ebb(plan: Plan) -> Program:
    """The plan as EBB commands. See the module docstring."""
    p = plan.profile
    check_profile(p)
    em = _Emitter(p)
    for text in header_commands(p):
        em.command(text)
    em.pen(up=True)
    header = len(em.lines)

    def draw(xy: np.ndarray) -> None:
        em.path(xy[:1], up=True)
        em.pen(up=False)
        if len(xy) > 1:
            em.path(xy[1:], up=False)
        em.pen(up=True)

    step_lines = emit_draw_steps(plan, em.lines, draw, "EBB")
    em.path(np.zeros((1, 2)), up=True)
    return Program(em.lines, em.moves, step_lines, header, [])


def link_times(
    program: Program, profile: Profile, window: int = WINDOW, parse: float | None = None
) -> tuple[np.ndarray, float]:
    """When each command is answered (s, at the host) and when motion ends, streaming with at
    most ``window`` commands in flight over the profile's link into the board's one-slot
    motion queue. Starts with the ``V`` handshake."""
    baud, latency = profile.baud, profile.latency
    parse = 1.0 / profile.max_lines_per_second if parse is None else parse
    bt = 10.0 / baud
    reply = 4 * bt  # "OK\r\n"
    t0 = 2 * USB_FRAME + latency + 50 * bt  # V and its version line
    n = len(program.lines)
    recv = np.zeros(n)
    tx_free = t0
    parser_free = 0.0
    slot_taken = 0.0  # when the last queued motion started (the slot frees then)
    motion_end = 0.0
    for j, (line, mv) in enumerate(zip(program.lines, program.moves, strict=True)):
        ready = recv[j - window] if j >= window else t0
        send = max(tx_free, ready)
        tx_free = send + (len(line) + 1) * bt
        arrive = tx_free + USB_FRAME
        done = max(arrive, parser_free) + parse
        if line[:2] in MOTION:
            ok = max(done, slot_taken)
            start = max(ok, motion_end)
            slot_taken, motion_end = start, start + mv.seconds
        else:
            ok = done
        parser_free = ok
        recv[j] = ok + reply + latency
    return recv, max(motion_end, recv[-1] if n else t0)


def estimate_ebb(program: Program, profile: Profile) -> float:
    """Estimated run time (s) of an EBB program, link and queue included."""
    return link_times(program, profile)[1]


def steps_after(program: Program, line: int, steps_per_mm: float) -> np.ndarray:
    """Motor position (2,) steps after program line ``line`` (-1: before the first)."""
    if line < 0:
        return np.zeros(2, np.int64)
    return motor_steps(np.array([program.moves[line].target[:2]]), steps_per_mm)[0]
