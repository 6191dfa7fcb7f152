"""The tool's path as every simulated board records it: straight segments in the paper's frame,
each marked with whether the tool touched the paper, and the rule for when it touches."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Contact:
    """When the tool touches the paper: Z at or below ``paper_z`` (pens on Z, brushes), or the
    spindle on with S equal to ``servo_down`` (servo pens), if given."""

    paper_z: float = 0.0
    servo_down: int | None = None

    def touches(self, z: float, spindle_s: int | None) -> bool:
        """Whether the tool touches the paper at height ``z`` (mm) with the spindle at S
        ``spindle_s`` (None: off)."""
        if self.servo_down is not None:
            return spindle_s is not None and spindle_s == self.servo_down
        return z <= self.paper_z + 1e-6

    def segments(self, a, b, t0: float, t1: float, line: int, spindle_s) -> list[Segment]:
        """The straight move from ``a`` to ``b`` (mm, from ``t0`` to ``t1`` s) as segments, cut
        where it crosses the paper's height."""
        ta, tb = self.touches(a[2], spindle_s), self.touches(b[2], spindle_s)
        if ta == tb or self.servo_down is not None:
            return [Segment(a, b, t0, t1, ta, line)]
        f = (self.paper_z - a[2]) / (b[2] - a[2])
        m = tuple(a[i] + f * (b[i] - a[i]) for i in range(3))
        tm = t0 + f * (t1 - t0)
        return [Segment(a, m, t0, tm, ta, line), Segment(m, b, tm, t1, tb, line)]


@dataclass
class Segment:
    """A straight piece of tool motion. ``touch``: the tool was on the paper throughout."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    t0: float
    t1: float
    touch: bool
    line: int
