"""The Dobot Magician's arm, as :mod:`simulators.dobot_sim` models it: the geometry from joint
angles to the tool tip and back, the joint limits, and how long a move from rest to rest takes.

Joint angles are degrees (J1 the base, J2 the rear arm from the vertical, J3 the forearm from
the horizontal); the tip is in the arm's frame, mm; ``bias`` is the end effector's offset
(``SetEndEffectorParams``: out along the arm, sideways, up), mm.
"""

from __future__ import annotations

import math

REAR_ARM = 135.0  # mm
FOREARM = 147.0  # mm
LIMITS = ((-90.0, 90.0), (0.0, 85.0), (-10.0, 90.0))  # J1, J2, J3 degrees
HOME_JOINTS = (0.0, 45.0, 45.0)

Joints = tuple[float, float, float]
Point = tuple[float, float, float]


def tip(joints: Joints, bias: Point) -> Point:
    """The tool tip (arm frame, mm) for ``joints`` (degrees)."""
    j1, j2, j3 = (math.radians(a) for a in joints)
    r = REAR_ARM * math.sin(j2) + FOREARM * math.cos(j3) + bias[0]
    z = REAR_ARM * math.cos(j2) - FOREARM * math.sin(j3) + bias[2]
    return (r * math.cos(j1), r * math.sin(j1), z)


def solve(x: float, y: float, z: float, bias: Point) -> Joints | None:
    """Joint angles (degrees) putting the tip at (x, y, z), or None (no solution)."""
    rad = math.hypot(x, y) - bias[0]
    h = z - bias[2]
    d = math.hypot(rad, h)
    if d == 0:
        return None
    c = (REAR_ARM**2 + d * d - FOREARM**2) / (2 * REAR_ARM * d)
    if not -1.0 <= c <= 1.0:
        return None
    up = math.atan2(h, rad) + math.acos(c)  # the rear arm above the horizontal
    fx, fz = rad - REAR_ARM * math.cos(up), h - REAR_ARM * math.sin(up)
    return (
        math.degrees(math.atan2(y, x)),
        90.0 - math.degrees(up),
        -math.degrees(math.atan2(fz, fx)),
    )


def within_limits(joints: Joints) -> bool:
    """Whether every joint is within its limit (with 1e-4 degrees to spare)."""
    return all(lo - 1e-4 <= a <= hi + 1e-4 for a, (lo, hi) in zip(joints, LIMITS, strict=True))


def path_within_limits(a: Joints, b: Joints, linear: bool, bias: Point) -> bool:
    """Whether a move from joints ``a`` to ``b`` stays within the limits: its end, and for a
    straight (``linear``) move a point every 5 mm of the tip's way, each reachable."""
    if not within_limits(b):
        return False
    if not linear:
        return True
    p, q = tip(a, bias), tip(b, bias)
    n = max(1, int(math.dist(p, q) / 5.0))
    for k in range(1, n):
        t = k / n
        j = solve(*(u + t * (w - u) for u, w in zip(p, q, strict=True)), bias)
        if j is None or not within_limits(j):
            return False
    return True


def trapezoid(dist: float, v: float, a: float) -> float:
    """Seconds to go ``dist`` from rest to rest at most ``v``, accelerating at ``a``."""
    if dist <= 0:
        return 0.0
    if dist >= v * v / a:
        return dist / v + v / a
    return 2.0 * math.sqrt(dist / a)


def trapezoid_share(f: float) -> float:
    """The share of the way covered at the share ``f`` of a move's time (a symmetric profile
    read as a smooth step; used only to place a stopped move)."""
    return f * f * (3.0 - 2.0 * f)
