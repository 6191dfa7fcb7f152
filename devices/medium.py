"""The medium model: what a program's moves leave on the paper.

:func:`program_marks` reads a :class:`~devices.gcode.Program`'s moves, the record every adapter
keeps of what each line makes the machine do, and turns them into physical marks, so a preview
drawn from them checks the emitted program and not the plan it came from.

- A **pen** marks while it is down: a Z pen at or below ``z_down``, a servo pen after its
  ``M3 S<servo_down>``. The line is the pen's width in its ink; a pen change (``M0`` with
  ``Move.tool``) puts in another of the profile's pens. Touching down leaves a dot.
- A **brush** marks while below the paper (z < 0), as wide as the profile's depth table says for
  its depth (``Profile.width_for_depth``), in the colour of the last well it dipped in (a feed
  down to ``dip_z`` at a well's position). A rinse leaves it clean: a clean brush leaves
  nothing. Its marks are opaque unless the profile sets ``opacity`` below 1, and lose ``fade``
  of it over ``reload_length`` mm of painting since the last dip.

Marks are in machine mm (x right, y away from the operator) in the order the machine made them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.gcode import Program
from devices.profiles import Profile

_AT = 0.05  # mm: how near a well's position a dip must be


@dataclass(frozen=True)
class Marks:
    """N marks, each a round-capped line of linearly varying width.

    start, end: (N, 2) float64 mm; width: (N, 2) float64 mm at start and end; colour: (N, 3)
    uint8; alpha: (N,) float64 in (0, 1]; run: (N,) int64, marks of one touch-down share it.
    """

    start: np.ndarray
    end: np.ndarray
    width: np.ndarray
    colour: np.ndarray
    alpha: np.ndarray
    run: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    def length_mm(self) -> float:
        """Total length of the marks' centre lines (mm)."""
        return float(np.hypot(*(self.end - self.start).T).sum())


class _Collector:
    def __init__(self):
        self.rows: list[tuple] = []
        self.run = 0

    def add(self, a, b, w0, w1, colour, alpha):
        self.rows.append((a[0], a[1], b[0], b[1], w0, w1, *colour, alpha, self.run))

    def marks(self) -> Marks:
        r = np.array(self.rows, np.float64).reshape(-1, 11)
        return Marks(
            r[:, 0:2].copy(),
            r[:, 2:4].copy(),
            r[:, 4:6].copy(),
            r[:, 6:9].astype(np.uint8),
            r[:, 9].copy(),
            r[:, 10].astype(np.int64),
        )


def program_marks(program: Program, profile: Profile) -> Marks:
    """The marks ``program`` leaves on the paper of the machine of ``profile``."""
    if profile.kind == "brush":
        return _brush_marks(program, profile)
    return _pen_marks(program, profile)


def _pen_marks(program: Program, profile: Profile) -> Marks:
    out = _Collector()
    servo = profile.lift == "servo"
    pen = profile.pens[0]
    down = False
    pos = np.array([0.0, 0.0, profile.z_up])
    for mv in program.moves:
        if mv.tool >= 0:
            pen = profile.pens[mv.tool]
        if servo and mv.kind == "sync":
            line = program.lines[mv.line]
            if line.startswith(("M3S", "SP,")):
                # GRBL's M3 S<servo value>, or the EBB's SP,<0 down | 1 up>,<ms>
                now = (
                    int(float(line[3:])) == profile.servo_down
                    if line[0] == "M"
                    else line.split(",")[1] == "0"
                )
                if now and not down:
                    out.run += 1
                    out.add(pos, pos, pen.width, pen.width, pen.colour, 1.0)
                down = now
            continue
        if mv.kind not in ("rapid", "feed"):
            continue
        target = np.asarray(mv.target, float)
        if servo:
            if down:
                out.add(pos, target, pen.width, pen.width, pen.colour, 1.0)
        else:
            was, now = pos[2] <= profile.z_down + 1e-9, target[2] <= profile.z_down + 1e-9
            if now and not was:
                out.run += 1
                out.add(target, target, pen.width, pen.width, pen.colour, 1.0)
            elif now and was:
                out.add(pos, target, pen.width, pen.width, pen.colour, 1.0)
        pos = target
    return out.marks()


def _dip(profile: Profile, xy: np.ndarray):
    """("well", i), ("rinse", -1) or None for a dip at ``xy`` (mm)."""
    for i, w in enumerate(profile.wells):
        if abs(w.x - xy[0]) <= _AT and abs(w.y - xy[1]) <= _AT:
            return ("well", i)
    r = profile.rinse
    if r is not None and abs(r[0] - xy[0]) <= _AT and abs(r[1] - xy[1]) <= _AT:
        return ("rinse", -1)
    return None


def _brush_marks(program: Program, profile: Profile) -> Marks:
    out = _Collector()
    colour = None  # the paint on the brush; None: clean
    painted = 0.0  # mm painted since the last dip
    pos = np.array([0.0, 0.0, profile.z_up])
    fade_per_mm = profile.fade / profile.reload_length if profile.reload_length > 0 else 0.0
    for mv in program.moves:
        if mv.kind not in ("rapid", "feed"):
            continue
        b = np.asarray(mv.target, float)
        a = pos
        pos = b
        flat = abs(b[0] - a[0]) < 1e-9 and abs(b[1] - a[1]) < 1e-9
        if flat and b[2] <= profile.dip_z + 1e-6:
            dip = _dip(profile, b[:2])
            if dip is not None:
                colour = profile.wells[dip[1]].colour if dip[0] == "well" else None
                painted = 0.0
                continue
        if colour is None or min(a[2], b[2]) >= 0:
            continue
        if flat:
            if b[2] < a[2]:  # pressing down leaves the print of the brush at that depth
                out.run += 1 if a[2] >= 0 else 0
                w = float(profile.width_for_depth(b[2]))
                out.add(b, b, w, w, colour, _alpha(profile, painted, fade_per_mm))
            continue
        if a[2] >= 0 or b[2] >= 0:  # only the part below the paper marks
            t = a[2] / (a[2] - b[2])
            cut = a + t * (b - a)
            cut[2] = -1e-9
            if a[2] >= 0:
                out.run += 1
                a = cut
            else:
                b = cut
        w0, w1 = (float(v) for v in profile.width_for_depth([a[2], b[2]]))
        out.add(a, b, w0, w1, colour, _alpha(profile, painted, fade_per_mm))
        painted += float(np.hypot(b[0] - a[0], b[1] - a[1]))
    return out.marks()


def _alpha(profile: Profile, painted: float, fade_per_mm: float) -> float:
    return profile.opacity * max(1.0 - fade_per_mm * painted, 0.0)
