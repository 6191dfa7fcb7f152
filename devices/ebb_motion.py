"""Host-side motion planning for the EiBotBoard, which has no planner of its own.

The board runs one ``SM,<ms>,<steps 1>,<steps 2>`` move at a time, each at a constant step rate.
So acceleration is made here: a polyline gets GRBL-style junction speeds (junction deviation),
a backward and a forward pass so every segment can reach its exit speed, and then each
segment's trapezoid (or triangle) is cut into constant-speed slices of about ``SLICE`` seconds.

Kinematics: the AxiDraw's belts are corexy-like: motor 1 turns by ``x + y`` and motor 2 by
``x - y``, both times the profile's ``steps_per_mm``. Steps and milliseconds are rounded on the
cumulative position and clock, so rounding never accumulates along a path.
"""

from __future__ import annotations

import numpy as np

SLICE = 0.025  # s, the length of one constant-speed piece while speeding up or slowing down
MAX_STEP_RATE = 25000.0  # steps/s, the EBB's highest step rate per motor


def motor_steps(xy: np.ndarray, steps_per_mm: float) -> np.ndarray:
    """Absolute motor positions (N, 2) int64 in steps for carriage positions ``xy`` (N, 2) mm."""
    xy = np.asarray(xy, float)
    a = (xy[:, 0] + xy[:, 1]) * steps_per_mm
    b = (xy[:, 0] - xy[:, 1]) * steps_per_mm
    return np.rint(np.column_stack([a, b])).astype(np.int64)


def carriage_mm(steps: np.ndarray, steps_per_mm: float) -> np.ndarray:
    """Carriage positions (N, 2) mm for motor positions ``steps`` (N, 2) in steps."""
    s = np.asarray(steps, float).reshape(-1, 2)
    x = (s[:, 0] + s[:, 1]) / (2 * steps_per_mm)
    y = (s[:, 0] - s[:, 1]) / (2 * steps_per_mm)
    return np.column_stack([x, y])


def _junction_speed2(u_in: np.ndarray, u_out: np.ndarray, v: float, a: float, jd: float):
    """Largest speed² (mm²/s²) through corners from directions ``u_in`` to ``u_out`` (K, 2)."""
    cos_t = -np.einsum("ij,ij->i", u_in, u_out)
    sin_half = np.sqrt(np.clip(0.5 * (1.0 - cos_t), 0.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = a * jd * sin_half / (1.0 - sin_half)
    turn = np.where(cos_t < -0.999999, v * v, np.where(cos_t > 0.999999, 0.0, turn))
    return np.minimum(turn, v * v)


def plan_speeds(xy: np.ndarray, v: float, a: float, jd: float) -> np.ndarray:
    """Speed (mm/s) at every vertex of the polyline ``xy`` (N, 2) mm, starting and ending at
    rest, at most ``v`` mm/s, accelerating at most ``a`` mm/s², cornering by junction
    deviation ``jd`` mm."""
    d = np.diff(xy, axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    n = len(xy)
    v2 = np.zeros(n)
    if n > 2:
        u = d / np.maximum(L, 1e-12)[:, None]
        v2[1:-1] = _junction_speed2(u[:-1], u[1:], v, a, jd)
    room = 2 * a * L
    cap = v2.tolist()
    out = [0.0] * n
    for i in range(n - 2, 0, -1):
        cap[i] = min(cap[i], cap[i + 1] + room[i])
    for i in range(1, n):
        out[i] = min(cap[i], out[i - 1] + room[i - 1]) if i < n - 1 else 0.0
    return np.sqrt(np.array(out))


def _segment_pieces(length: float, v0: float, v1: float, v: float, a: float):
    """(distance, time) boundaries (s along the segment in mm, t in s) of the constant-speed
    pieces of one segment entered at ``v0`` and left at ``v1``."""
    peak = min(v, np.sqrt(max((2 * a * length + v0 * v0 + v1 * v1) / 2, 0.0)))
    peak = max(peak, v0, v1)
    d_acc = max((peak * peak - v0 * v0) / (2 * a), 0.0)
    d_dec = max((peak * peak - v1 * v1) / (2 * a), 0.0)
    d_cru = max(length - d_acc - d_dec, 0.0)
    t_acc, t_dec = (peak - v0) / a, (peak - v1) / a
    t_cru = d_cru / peak if peak > 0 else 0.0
    pts = [(0.0, 0.0)]
    k = max(int(np.ceil(t_acc / SLICE)), 0)
    for i in range(1, k + 1):
        t = t_acc * i / k
        pts.append((v0 * t + 0.5 * a * t * t, t))
    if d_cru > 1e-9:
        pts.append((d_acc + d_cru, t_acc + t_cru))
    k = max(int(np.ceil(t_dec / SLICE)), 0)
    for i in range(1, k + 1):
        t = t_dec * i / k
        pts.append((d_acc + d_cru + peak * t - 0.5 * a * t * t, t_acc + t_cru + t))
    return pts


def plan_polyline(
    xy: np.ndarray, v: float, a: float, jd: float, steps_per_mm: float
) -> list[tuple[int, int, int]]:
    """Timed motor moves ``(ms, steps 1, steps 2)`` that carry the pen along ``xy`` (N, 2) mm
    from rest to rest. Consecutive equal points are skipped; a move shorter than a millisecond
    is merged into the next one."""
    xy = np.asarray(xy, float)
    if len(xy) < 2:
        return []
    keep = np.ones(len(xy), bool)
    keep[1:] = np.hypot(*np.diff(xy, axis=0).T) > 1e-9
    xy = xy[keep]
    if len(xy) < 2:
        return []
    speeds = plan_speeds(xy, v, a, jd)
    pos, times = [xy[0]], [0.0]
    t0 = 0.0
    for i in range(len(xy) - 1):
        seg = xy[i + 1] - xy[i]
        length = float(np.hypot(*seg))
        u = seg / length
        for s, t in _segment_pieces(length, speeds[i], speeds[i + 1], v, a)[1:]:
            pos.append(xy[i] + u * min(s, length))
            times.append(t0 + t)
        pos[-1] = xy[i + 1]
        t0 = times[-1]
    steps = motor_steps(np.array(pos), steps_per_mm)
    ms = np.rint(np.array(times) * 1000.0).astype(np.int64)
    out = []
    last = 0
    for i in range(1, len(ms)):
        if ms[i] - ms[last] < 1 and i < len(ms) - 1:
            continue  # too short for the board's clock: folded into the next move
        da, db = (int(x) for x in steps[i] - steps[last])
        # rounding the clock may shorten a move by up to a millisecond: never past the board's
        # step rate
        least = int(np.ceil(max(abs(da), abs(db)) * 1000.0 / MAX_STEP_RATE - 1e-9))
        dt = int(max(ms[i] - ms[last], 1, least))
        if da or db:
            out.append((dt, da, db))
        last = i
    return out
