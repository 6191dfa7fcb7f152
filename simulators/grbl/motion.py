"""GRBL 1.1's motion planning and timing, without the machine: the planner's blocks, junction
speeds by the junction-deviation rule, trapezoidal speed profiles, feed-hold stops, and arcs cut
into chords as GRBL's ``mc_arc`` cuts them. Lengths in mm, speeds in mm/s, times in s."""

from __future__ import annotations

import math
from dataclasses import dataclass

PLANNER_BLOCKS = 15

Point = tuple[float, float, float]


@dataclass
class Block:
    """A straight move in the planner, machine mm. The profile fields are set when it starts."""

    start: Point
    end: Point
    length: float
    unit: Point
    v_nom: float
    accel: float
    entry_max_sqr: float
    line: int
    spindle_s: int | None
    # the trapezoid, set when the block starts
    v_entry: float = 0.0
    v_exit: float = 0.0
    t_start: float = 0.0
    t_end: float = 0.0
    t_acc: float = 0.0
    t_cruise: float = 0.0
    v_peak: float = 0.0

    def rest_from(self, start: Point, length: float, entry_max_sqr: float) -> Block:
        """The part of this block still to run from ``start``, ``length`` mm long."""
        return Block(
            start,
            self.end,
            length,
            self.unit,
            self.v_nom,
            self.accel,
            entry_max_sqr,
            self.line,
            self.spindle_s,
        )


def make_block(
    start: Point,
    end: Point,
    rapid: bool,
    feed: float | None,
    settings: dict[int, float],
    prev: Block | None,
    line: int,
    spindle_s: int | None,
) -> Block | None:
    """The planner block from ``start`` to ``end`` after ``prev`` (None: from a stop), at the
    axes' maximum rates (``rapid``) or the ``feed`` (mm/min), both capped per axis; None for a
    move under 1e-9 mm."""
    d = [end[i] - start[i] for i in range(3)]
    length = math.sqrt(sum(x * x for x in d))
    if length < 1e-9:
        return None
    u = tuple(x / length for x in d)
    rates = [settings[110 + i] / 60.0 for i in range(3)]
    accs = [settings[120 + i] for i in range(3)]
    cap_v = min(rates[i] / abs(u[i]) for i in range(3) if abs(u[i]) > 1e-12)
    cap_a = min(accs[i] / abs(u[i]) for i in range(3) if abs(u[i]) > 1e-12)
    v_nom = cap_v if rapid else min(feed / 60.0, cap_v)
    entry_max = 0.0 if prev is None else _junction_sqr(prev, u, v_nom, accs, settings[11])
    return Block(start, end, length, u, v_nom, cap_a, entry_max, line, spindle_s)


def _junction_sqr(prev: Block, u: Point, v_nom: float, accs: list[float], deviation: float):
    """The largest speed² through the corner from ``prev`` into direction ``u``."""
    cos_t = -sum(prev.unit[i] * u[i] for i in range(3))
    vmax2 = min(prev.v_nom, v_nom) ** 2
    if cos_t > 0.999999:
        return 0.0
    if cos_t < -0.999999:
        return vmax2
    ju = [u[i] - prev.unit[i] for i in range(3)]
    n = math.sqrt(sum(x * x for x in ju))
    ju = [x / n for x in ju]
    a_j = min(accs[i] / abs(ju[i]) for i in range(3) if abs(ju[i]) > 1e-12)
    sin_half = math.sqrt(0.5 * (1.0 - cos_t))
    return min(vmax2, a_j * deviation * sin_half / (1.0 - sin_half))


def exit_sqr(planned: list[Block], blk: Block, v_entry: float, length: float) -> float:
    """Exit speed² of ``blk`` entered at ``v_entry`` with ``length`` mm to go, planning the
    blocks queued behind it backwards from a stop at their end."""
    if not planned:
        return 0.0
    nxt = 0.0
    for b in reversed(planned):
        nxt = min(b.entry_max_sqr, nxt + 2 * b.accel * b.length)
    return min(nxt, v_entry**2 + 2 * blk.accel * length)


def schedule(blk: Block, v_entry: float, exit_speed_sqr: float, t_start: float) -> None:
    """Set ``blk``'s trapezoid: entered at ``v_entry`` at ``t_start``, left at the exit speed
    allowed (and reachable within the block)."""
    v_e = v_entry
    v_x = math.sqrt(max(exit_speed_sqr, 0.0))
    a, length, vn = blk.accel, blk.length, blk.v_nom
    v_x = min(v_x, math.sqrt(v_e**2 + 2 * a * length))
    # entry may exceed what a stop allows only by planning error; clamp
    v_e = min(v_e, math.sqrt(v_x**2 + 2 * a * length))
    d_acc = max(vn * vn - v_e * v_e, 0) / (2 * a)
    d_dec = max(vn * vn - v_x * v_x, 0) / (2 * a)
    if d_acc + d_dec <= length:
        vp = vn
        t_acc = (vn - v_e) / a
        t_cruise = (length - d_acc - d_dec) / vn
        t_dec = (vn - v_x) / a
    else:
        vp = math.sqrt(max((2 * a * length + v_e * v_e + v_x * v_x) / 2, 0))
        t_acc = (vp - v_e) / a
        t_cruise = 0.0
        t_dec = (vp - v_x) / a
    blk.v_entry, blk.v_exit, blk.v_peak = v_e, v_x, vp
    blk.t_start = t_start
    blk.t_acc, blk.t_cruise = t_acc, t_cruise
    blk.t_end = t_start + t_acc + t_cruise + t_dec


def distance_at(blk: Block, t: float) -> tuple[float, float]:
    """Distance along the scheduled block (mm) and speed (mm/s) at time ``t``."""
    tau = min(max(t - blk.t_start, 0.0), blk.t_end - blk.t_start)
    a = blk.accel
    if tau <= blk.t_acc:
        return blk.v_entry * tau + 0.5 * a * tau * tau, blk.v_entry + a * tau
    s_acc = blk.v_entry * blk.t_acc + 0.5 * a * blk.t_acc**2
    tau2 = tau - blk.t_acc
    if tau2 <= blk.t_cruise:
        return s_acc + blk.v_peak * tau2, blk.v_peak
    s_cr = s_acc + blk.v_peak * blk.t_cruise
    tau3 = tau2 - blk.t_cruise
    return min(s_cr + blk.v_peak * tau3 - 0.5 * a * tau3 * tau3, blk.length), max(
        blk.v_peak - a * tau3, 0.0
    )


def point_at(blk: Block, s: float) -> Point:
    """The point ``s`` mm along the block."""
    return tuple(blk.start[i] + blk.unit[i] * s for i in range(3))


def hold_stop(blk: Block, s: float, v: float) -> tuple[float, float]:
    """A feed hold at ``s`` mm along the block at ``v`` mm/s: the time to stop (s) and where
    along the block it stops (mm), braking at the block's acceleration, or at its end at the
    latest."""
    remaining = blk.length - s
    d = v * v / (2 * blk.accel)
    if d <= remaining:
        return v / blk.accel, s + d
    return 2 * remaining / max(v, 1e-9), blk.length


def arc_points(
    base: Point, target: Point, words: dict[str, float], clockwise: bool, scale: float, tol: float
) -> list[Point] | int:
    """G2/G3 in the XY plane as GRBL's mc_arc cuts it: chords within ``tol`` mm of the arc, Z
    moving linearly (a helix). ``words``: the line's R or I, J (in ``scale`` mm a unit). Returns
    the chord ends, or GRBL's error code."""
    dx, dy = target[0] - base[0], target[1] - base[1]
    if "R" in words:
        r = words["R"] * scale
        h2 = 4.0 * r * r - dx * dx - dy * dy
        # GRBL 1.1: a radius arc needs a target other than where it starts
        if h2 < 0 or dx == dy == 0:
            return 33
        h = -math.sqrt(h2) / math.hypot(dx, dy)
        if not clockwise:
            h = -h
        if r < 0:
            h, r = -h, -r
        ci, cj = 0.5 * (dx - dy * h), 0.5 * (dy + dx * h)
    else:
        if "I" not in words and "J" not in words:
            return 35
        ci, cj = words.get("I", 0.0) * scale, words.get("J", 0.0) * scale
        r = math.hypot(ci, cj)
        r_end = math.hypot(dx - ci, dy - cj)
        if abs(r_end - r) > 0.005 and abs(r_end - r) > 0.001 * r:
            return 33
    cx, cy = base[0] + ci, base[1] + cj
    a0x, a0y = base[0] - cx, base[1] - cy
    a1x, a1y = target[0] - cx, target[1] - cy
    travel = math.atan2(a0x * a1y - a0y * a1x, a0x * a1x + a0y * a1y)
    if clockwise and travel >= -5e-7:
        travel -= 2 * math.pi
    elif not clockwise and travel <= 5e-7:
        travel += 2 * math.pi
    if 2 * r <= tol:  # a circle smaller than the tolerance: one chord to the end
        n = 1
    else:
        n = max(1, int(abs(0.5 * travel * r) / math.sqrt(tol * (2 * r - tol))))
    start_angle = math.atan2(a0y, a0x)
    points = []
    for k in range(1, n):
        f = k / n
        a = start_angle + travel * f
        z = base[2] + (target[2] - base[2]) * f
        points.append((cx + r * math.cos(a), cy + r * math.sin(a), z))
    points.append(tuple(target))
    return points
