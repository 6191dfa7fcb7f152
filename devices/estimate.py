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


def homing_seconds(profile: Profile, start, home) -> float:
    """Seconds of GRBL's homing cycle from ``start`` to ``home`` (x, y, z mm): Z, then X and
    Y together, each group seeking at ``homing_seek`` to its switches (``homing_pulloff``
    past home), then pulling off, touching and pulling off again at ``homing_feed``."""
    seek, feed, pulloff = profile.homing_seek / 60, profile.homing_feed / 60, profile.homing_pulloff
    dz = abs(home[2] - start[2])
    dxy = max(abs(home[0] - start[0]), abs(home[1] - start[1]))
    return sum((d + pulloff) / seek + 3 * pulloff / feed for d in (dz, dxy))


def estimate_seconds(
    program: Program, profile: Profile, baud: int | None = None, latency: float | None = None
) -> float:
    """Estimated run time (s) of ``program`` on the machine of ``profile``.

    ``baud`` and ``latency`` (board-to-host, s) default to the profile's link. Whole-program
    array arithmetic: a plot has tens of thousands of lines; only the planner's two passes
    run block by block.
    """
    start, per_move = move_seconds(program, profile, baud, latency)
    return start + float(per_move.sum())


def move_seconds(
    program: Program, profile: Profile, baud: int | None = None, latency: float | None = None
) -> tuple[float, np.ndarray]:
    """What :func:`estimate_seconds` adds up: the seconds of connecting, and the seconds of
    each of ``program.moves`` ((M,) float: a motion block's trapezoid or its line's floor, a
    dwell's time, homing's cycle, another line's floor), so a plan's time can be told apart
    by what the moves do."""
    rate_max, acc_max = _axis_limits(profile)
    baud = baud or profile.baud
    latency = profile.latency if latency is None else latency
    parse = 1.0 / profile.max_lines_per_second
    n = np.array([len(line) + 1 for line in program.lines], float)
    wire = n * 10.0 / baud
    # Character counting keeps at most 127 bytes unacknowledged, and an ok comes back a round
    # trip after its line went out: that caps the line rate on a slow link. (On average half
    # a line of the window stays unused: a line waits until it fits.)
    rtt = wire + USB_FRAME + parse + 4 * 10.0 / baud + latency
    line_floor = np.maximum(np.maximum(parse, wire), n * rtt / (RX_USABLE - n / 2))
    # Connecting: a soft reset, the banner, then a status reply before the first line.
    start = 2 * (latency + USB_FRAME)
    moves = program.moves
    if not moves:
        return start, np.zeros(0)
    kind = np.array([mv.kind for mv in moves])
    line = np.array([mv.line for mv in moves], np.int64)
    target = np.array([mv.target for mv in moves], float).reshape(-1, 3)
    motion = (kind == "rapid") | (kind == "feed")
    homing = (kind == "sync") & np.array([program.lines[k] == "$H" for k in line])
    # where GRBL believes the tool is before each move: at the origin at power-up, then at
    # the last motion's (or homing's) target
    sets = np.where(motion | homing, np.arange(len(moves)), -1)
    last = np.maximum.accumulate(sets)
    after = np.where((last >= 0)[:, None], target[np.maximum(last, 0)], 0.0)
    before = np.vstack([np.zeros((1, 3)), after[:-1]])
    d = target - before
    length = np.linalg.norm(d, axis=1)
    block = motion & (length >= 1e-9)
    # a sync (planner flush) or a dwell ends a run of blocks with a full stop
    stops = (kind == "sync") | (kind == "dwell")
    run_id = np.cumsum(stops)[block]
    seconds = np.where(block, 0.0, line_floor[line])
    for k in np.flatnonzero(homing):
        seconds[k] += homing_seconds(profile, before[k], target[k])
    seconds += np.array([mv.seconds if mv.kind == "dwell" else 0.0 for mv in moves])
    if not block.any():
        return start, seconds
    L = length[block]
    u = d[block] / L[:, None]
    au = np.abs(u)
    with np.errstate(divide="ignore"):
        cap_v = np.min(np.where(au > 1e-12, rate_max / au, np.inf), axis=1)
        cap_a = np.min(np.where(au > 1e-12, acc_max / au, np.inf), axis=1)
    feed = np.array([mv.feed for mv in moves], float)[block] / 60.0
    v_nom = np.where(kind[block] == "rapid", cap_v, np.minimum(feed, cap_v))
    first = np.ones(len(L), bool)
    first[1:] = run_id[1:] != run_id[:-1]
    seconds[block] = _blocks_seconds(
        L, v_nom, cap_a, u, line_floor[line[block]], first, profile.junction_deviation, acc_max
    )
    return start, seconds


def _junction_sqr(u_prev, u, v_prev, v_nom, jd, acc_max) -> np.ndarray:
    """GRBL's junction deviation: the largest entry speed² into blocks of directions ``u``
    ((N, 3) unit) after blocks of directions ``u_prev``, at nominal speeds ``v_prev`` and
    ``v_nom`` (mm/s)."""
    cos_t = -np.einsum("ij,ij->i", u_prev, u)
    vmax2 = np.minimum(v_prev, v_nom) ** 2
    ju = u - u_prev
    norm = np.linalg.norm(ju, axis=1)
    ju = ju / np.where(norm > 0, norm, 1.0)[:, None]
    aj = np.abs(ju)
    with np.errstate(divide="ignore"):
        a = np.min(np.where(aj > 1e-12, acc_max / np.maximum(aj, 1e-12), np.inf), axis=1)
    sin_half = np.sqrt(np.maximum(0.5 * (1.0 - cos_t), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = np.minimum(vmax2, a * jd * sin_half / (1.0 - sin_half))
    # a full reversal stops; straight on keeps the speed
    return np.where(cos_t > 0.999999, 0.0, np.where(cos_t < -0.999999, vmax2, turn))


def _blocks_seconds(L, vn, a, u, floor, first, jd, acc_max) -> np.ndarray:
    """Seconds of each block (N,) of runs of blocks, each run starting and ending at rest.
    Per block (N,): length
    ``L`` mm, nominal speed ``vn`` mm/s, acceleration ``a`` mm/s², direction ``u`` (N, 3),
    least time ``floor`` s; ``first`` marks the first block of each run."""
    n = len(L)
    idx = np.arange(n)
    # Max entry speed² of block i (junction with block i-1); a run's first block enters at rest.
    entry_max = np.zeros(n)
    if n > 1:
        entry_max[1:] = _junction_sqr(u[:-1], u[1:], vn[:-1], vn[1:], jd, acc_max)
    entry_max[first] = 0.0
    # Look-ahead: while block i-1 runs, the planner holds it and the 14 after it, the last
    # planned to stop; so block i may be entered no faster than a stop within blocks i..i+13
    # (and within its run).
    starts = np.flatnonzero(first)
    run_end = np.append(starts[1:], n)[np.cumsum(first) - 1]  # one past each block's run
    csum = np.concatenate([[0.0], np.cumsum(2 * a * L)])
    hi = np.minimum(idx + PLANNER_BLOCKS - 1, run_end)
    entry_max = np.minimum(entry_max, csum[hi] - csum[idx])
    # Backward pass (a run's last block exits at rest), then forward pass.
    room = (2 * a * L).tolist()
    cap = entry_max.tolist()
    last = np.append(first[1:], True).tolist()
    v2 = [0.0] * n
    nxt = 0.0
    for i in range(n - 1, -1, -1):
        if last[i]:
            nxt = 0.0
        nxt = v2[i] = min(cap[i], nxt + room[i])
    starts_at_rest = first.tolist()
    for i in range(n):
        if starts_at_rest[i]:
            v2[i] = 0.0
        else:
            v2[i] = min(v2[i], v2[i - 1] + room[i - 1])
    v2 = np.array(v2)
    exit2 = np.append(v2[1:], 0.0)  # a run's last block exits into the next run's rest
    ve, vx, vn2 = np.sqrt(v2), np.sqrt(exit2), vn**2
    acc_d = (vn2 - v2) / (2 * a)
    dec_d = (vn2 - exit2) / (2 * a)
    cruise = L - acc_d - dec_d
    t_trap = (vn - ve) / a + (vn - vx) / a + np.maximum(cruise, 0) / vn
    vp = np.sqrt(np.maximum((2 * a * L + v2 + exit2) / 2, 0))
    t_tri = (vp - ve) / a + (vp - vx) / a
    t = np.where(cruise >= 0, t_trap, t_tri)
    return np.maximum(t, floor)
