"""Time estimate for a program: GRBL-style motion planning from the profile's feeds and
accelerations.

Every move becomes a block with a nominal speed (its feed, or the rapid rate, capped per axis),
an acceleration (the profile's, capped per axis along the move), and a maximum entry speed from
GRBL's junction-deviation rule. Entry speeds are planned backwards and forwards over the whole
program, with two limits that the real machine adds: a look-ahead of 15 blocks (a block may exit
no faster than the tool could still stop within the 14 blocks after it), and a line rate (a block
takes at least the time GRBL needs to parse a line, the link needs to carry it, and character
counting needs to get its ``ok`` back through the link's latency). Each block
then runs a trapezoidal (or triangular) speed profile. Spindle commands (servo ``M3``) and homing
flush the planner, so the tool stops there; dwells add their time.
"""

from __future__ import annotations

import math

import numpy as np

from devices.gcode import Program
from devices.profiles import Profile

PLANNER_BLOCKS = 15
RX_USABLE = 127
USB_FRAME = 0.001  # s, host-to-board delay of a USB full-speed frame


def _axis_limits(profile: Profile):
    rate = np.array([profile.feed_travel, profile.feed_travel, profile.feed_z]) / 60.0
    acc = np.array([profile.acceleration, profile.acceleration, profile.z_acceleration])
    return rate, acc


def estimate_seconds(
    program: Program, profile: Profile, baud: int | None = None, latency: float | None = None
) -> float:
    """Estimated run time (s) of ``program`` on the machine of ``profile``.

    ``baud`` and ``latency`` (board-to-host, s) default to the profile's link.
    """
    rate_max, acc_max = _axis_limits(profile)
    baud = baud or profile.baud
    latency = profile.latency if latency is None else latency
    parse = 1.0 / profile.max_lines_per_second

    def floor(line: str) -> float:
        n = len(line) + 1
        wire = n * 10.0 / baud
        # Character counting keeps at most 127 bytes unacknowledged, and an ok comes back a
        # round trip after its line went out: that caps the line rate on a slow link.
        # (On average half a line of the window stays unused: a line waits until it fits.)
        rtt = wire + USB_FRAME + parse + 4 * 10.0 / baud + latency
        return max(parse, wire, n * rtt / (RX_USABLE - n / 2))

    line_floor = [floor(line) for line in program.lines]
    # Build blocks; a "sync" or "dwell" ends a run of blocks with a full stop.
    # Connecting: a soft reset, the banner, then a status reply before the first line.
    total = 2 * (latency + USB_FRAME)
    run: list[tuple[float, float, float, np.ndarray, float]] = []  # L, v_nom, a, unit, floor
    pos = np.zeros(3)  # where GRBL believes it is at power-up

    def flush():
        nonlocal total
        total += _run_time(run, profile.junction_deviation, acc_max)
        run.clear()

    for mv in program.moves:
        if mv.kind in ("rapid", "feed"):
            target = np.asarray(mv.target, float)
            d = target - pos
            L = float(np.linalg.norm(d))
            pos = target
            if L < 1e-9:
                total += line_floor[mv.line]
                continue
            u = d / L
            au = np.abs(u)
            with np.errstate(divide="ignore"):
                cap_v = float(np.min(np.where(au > 1e-12, rate_max / au, np.inf)))
                cap_a = float(np.min(np.where(au > 1e-12, acc_max / au, np.inf)))
            v_nom = cap_v if mv.kind == "rapid" else min(mv.feed / 60.0, cap_v)
            run.append((L, v_nom, cap_a, u, line_floor[mv.line]))
        elif mv.kind == "sync":
            flush()
            total += line_floor[mv.line]
            if program.lines[mv.line] == "$H":
                pos = np.asarray(mv.target, float)
        elif mv.kind == "dwell":
            flush()
            total += mv.seconds + line_floor[mv.line]
        else:
            total += line_floor[mv.line]
    flush()
    return total


def _junction_sqr(u_prev, u, v_prev, v_nom, a_lim_prev, a_lim, jd, acc_max) -> float:
    cos_t = -float(u_prev @ u)
    vmax2 = min(v_prev, v_nom) ** 2
    if cos_t > 0.999999:
        return 0.0  # a full reversal: stop
    if cos_t < -0.999999:
        return vmax2  # straight on
    ju = u - u_prev
    n = np.linalg.norm(ju)
    ju = ju / n
    aj = np.abs(ju)
    a = float(np.min(np.where(aj > 1e-12, acc_max / np.maximum(aj, 1e-12), np.inf)))
    sin_half = math.sqrt(0.5 * (1.0 - cos_t))
    return min(vmax2, a * jd * sin_half / (1.0 - sin_half))


def _run_time(run, jd, acc_max) -> float:
    """Time of a run of blocks that starts and ends at rest."""
    n = len(run)
    if n == 0:
        return 0.0
    L = np.array([b[0] for b in run])
    vn = np.array([b[1] for b in run])
    a = np.array([b[2] for b in run])
    floor = np.array([b[4] for b in run])
    # Max entry speed² of block i (junction with block i-1); block 0 enters at rest.
    entry_max = np.zeros(n)
    for i in range(1, n):
        entry_max[i] = _junction_sqr(
            run[i - 1][3], run[i][3], vn[i - 1], vn[i], a[i - 1], a[i], jd, acc_max
        )
    # Look-ahead: while block i-1 runs, the planner holds it and the 14 after it, the last
    # planned to stop; so block i may be entered no faster than a stop within blocks i..i+13.
    csum = np.concatenate([[0.0], np.cumsum(2 * a * L)])
    hi = np.minimum(np.arange(n) + PLANNER_BLOCKS - 1, n)
    entry_max = np.minimum(entry_max, csum[hi] - csum[np.arange(n)])
    # Backward pass (exit of last block is 0), then forward pass.
    v2 = entry_max.copy()
    nxt = 0.0
    for i in range(n - 1, -1, -1):
        v2[i] = min(entry_max[i], nxt + 2 * a[i] * L[i])
        nxt = v2[i]
    v2[0] = 0.0
    for i in range(1, n):
        v2[i] = min(v2[i], v2[i - 1] + 2 * a[i - 1] * L[i - 1])
    exit2 = np.append(v2[1:], 0.0)
    ve, vx, vn2 = np.sqrt(v2), np.sqrt(exit2), vn**2
    acc_d = (vn2 - v2) / (2 * a)
    dec_d = (vn2 - exit2) / (2 * a)
    cruise = L - acc_d - dec_d
    t_trap = (vn - ve) / a + (vn - vx) / a + np.maximum(cruise, 0) / vn
    vp = np.sqrt(np.maximum((2 * a * L + v2 + exit2) / 2, 0))
    t_tri = (vp - ve) / a + (vp - vx) / a
    t = np.where(cruise >= 0, t_trap, t_tri)
    return float(np.maximum(t, floor).sum())
