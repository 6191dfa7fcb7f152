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


@dataclass
class Segment:
    """A straight piece of tool motion. ``touch``: the tool was on the paper throughout."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    t0: float
    t1: float
    touch: bool
    line: int
