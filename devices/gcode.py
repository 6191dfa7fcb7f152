"""G-code for GRBL from a plan.

Pen by Z (``G0 Z<up>`` / ``G1 Z<down> F<z feed>``; stock GRBL keeps planning through Z moves)
or by servo (``M3 S<value>`` then ``G4 P<dwell>``; GRBL flushes its planner on every spindle
change, so each lift stops the machine). A brush paints with ``G1 X Y Z`` moves whose Z is the
depth for the brush width. Words are packed without spaces and feeds are written only when they
change, since every byte counts against the 127 usable bytes of GRBL's receive buffer.
A Z lift with a ``z_travel`` lifts only that far between two strokes on the paper; pen changes
and the end lift to ``z_up``. A brush's trip to a well or the rinse outside the canvas lifts to
``z_travel`` and rises to ``z_up`` while it travels over the canvas, reaching it where its way
leaves the canvas; the way back comes down to ``z_travel`` over the canvas likewise. So the
brush is at the full lift wherever it is off the canvas (over the wells' rims), never below
``z_travel`` over the paper, and the Z axis (slower than X and Y) climbs while they move.

Every draw step ends with a dwell after its pen-up (``G4P0``, or the servo's own dwell): GRBL
acknowledges a dwell only after the planner has drained, so that ``ok`` proves the stroke was
drawn, which is what resuming after a disconnect needs.

Besides the text, the program keeps, for every plan step, the range of its lines (so a resumed
job restarts at a step boundary) and a list of :class:`Move` records the estimator reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from devices.plan import DIP_DWELL_S, Plan, on_canvas
from devices.profiles import Profile


@dataclass(frozen=True)
class Move:
    """What one line makes the machine do. ``kind``: "rapid", "feed", "dwell" (``seconds``),
    "sync" (planner flush, e.g. M3) or "none"; ``target`` (x, y, z) mm; ``feed`` mm/min;
    ``tool``: on a pen change's pause (M0), the index of the pen put in, else -1."""

    line: int
    kind: str
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    feed: float = 0.0
    seconds: float = 0.0
    tool: int = -1


@dataclass
class Program:
    lines: list[str]
    moves: list[Move]
    step_lines: list[tuple[int, int]]  # per plan step: first and last line index (inclusive)
    header_lines: int
    modal: list[str] = field(default_factory=list)  # lines restoring modal state on resume


def fmt(v: float) -> str:
    """A coordinate with at most three decimals and no trailing zeros (``12.5``, ``-0.2``)."""
    s = f"{v:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


class _Emitter:
    def __init__(self, profile: Profile):
        self.p = profile
        self.lines: list[str] = []
        self.moves: list[Move] = []
        self.x = self.y = 0.0
        self.z = profile.z_up
        self.feed = None
        self.servo_up = False  # the servo's state is unknown at the start: lift it once

    def emit(self, text: str, kind: str = "none", target=None, feed=0.0, seconds=0.0, tool=-1):
        n = len(self.lines)
        self.lines.append(text)
        if target is not None:
            self.x, self.y, self.z = target
        self.moves.append(Move(n, kind, (self.x, self.y, self.z), feed, seconds, tool))

    def feed_word(self, f: float) -> str:
        if self.feed == f:
            return ""
        self.feed = f
        return f"F{fmt(f)}"

    def rapid(self, x=None, y=None, z=None):
        tx = self.x if x is None else x
        ty = self.y if y is None else y
        tz = self.z if z is None else z
        words = "G0"
        if x is not None:
            words += f"X{fmt(x)}"
        if y is not None:
            words += f"Y{fmt(y)}"
        if z is not None:
            words += f"Z{fmt(z)}"
        self.emit(words, "rapid", (tx, ty, tz), self.p.feed_travel)

    def linear(self, x, y, z, feed):
        words = "G1"
        if x is not None and fmt(x) != fmt(self.x):
            words += f"X{fmt(x)}"
        if y is not None and fmt(y) != fmt(self.y):
            words += f"Y{fmt(y)}"
        if z is not None and fmt(z) != fmt(self.z):
            words += f"Z{fmt(z)}"
        if words == "G1":
            return  # a zero-length move: GRBL would ignore it; keep the stream short
        tx = self.x if x is None else x
        ty = self.y if y is None else y
        tz = self.z if z is None else z
        self.emit(words + self.feed_word(feed), "feed", (tx, ty, tz), feed)

    def pen_up(self, z: float | None = None):
        """Lift to ``z`` (a Z lift's clearance height; default: ``z_up``)."""
        p = self.p
        if p.lift == "servo":
            if self.servo_up:
                return  # already up: a second lift would only cost its dwell
            self.servo_up = True
            self.emit(f"M3S{p.servo_up}", "sync")
            if p.dwell > 0:
                self.emit(f"G4P{fmt(p.dwell)}", "dwell", seconds=p.dwell)
        elif self.z != (p.z_up if z is None else z):
            self.rapid(z=p.z_up if z is None else z)

    def pen_down(self, z=None):
        p = self.p
        if p.lift == "servo":
            self.servo_up = False
            self.emit(f"M3S{p.servo_down}", "sync")
            if p.dwell > 0:
                self.emit(f"G4P{fmt(p.dwell)}", "dwell", seconds=p.dwell)
        else:
            self.linear(None, None, p.z_down if z is None else z, p.feed_z)


def modal_lines(profile: Profile) -> list[str]:
    """Lines that put GRBL in our modal state: mm, absolute, units per minute, plane XY."""
    return ["G21G90G94G17"]


def _clearance(plan: Plan, k: int) -> float | None:
    """The height to lift to after draw step ``k``: the profile's ``z_travel`` when the next
    step is another stroke on the paper, or a dip or rinse whose way off the canvas rises as it
    goes (:func:`_climb_point`), else ``None`` (full ``z_up``: pen changes and the end need the
    whole lift)."""
    z_travel = plan.profile.z_travel
    nxt = plan.steps[k + 1] if k + 1 < len(plan.steps) else None
    if nxt is None or z_travel is None:
        return None
    if nxt.kind == "draw":
        return z_travel
    if nxt.kind in ("reload", "rinse"):
        end = plan.paths[plan.steps[k].index].xy[-1]
        station = _station(plan.profile, nxt)
        return z_travel if _climb_point(plan.profile, end, station[:2]) is not None else None
    return None


def _station(profile: Profile, step) -> tuple[float, float, float]:
    """Where a reload or rinse step dips: (x, y, depth) mm."""
    if step.kind == "reload":
        w = profile.wells[step.index]
        return (w.x, w.y, profile.dip_z)
    return tuple(profile.rinse)


def _climb_point(profile: Profile, inside, outside) -> tuple[float, float] | None:
    """Where the straight way from ``inside`` (x, y mm, on the canvas) to ``outside`` (off it)
    leaves the canvas: the brush must be at ``z_up`` from there on. None when ``inside`` is not
    on the canvas or ``outside`` is (no part of the way is known to be over the paper only)."""
    (x0, y0), (x1, y1) = (float(v) for v in inside), (float(v) for v in outside)
    if not on_canvas(profile, x0, y0) or on_canvas(profile, x1, y1):
        return None
    cx, cy, cw, ch = profile.canvas
    t = 1.0  # the largest share of the way still on the canvas (Liang-Barsky exit)
    for d, lo, hi, v in ((x1 - x0, cx, cx + cw, x0), (y1 - y0, cy, cy + ch, y0)):
        if d > 0:
            t = min(t, (hi - v) / d)
        elif d < 0:
            t = min(t, (lo - v) / d)
    t = max(t, 0.0)
    return (x0 + t * (x1 - x0), y0 + t * (y1 - y0))


def _travel_off(em: _Emitter, x: float, y: float) -> None:
    """Travel from the canvas to a station at (``x``, ``y``) off it: rising to ``z_up`` on the
    way, reached where the way leaves the canvas (a full lift first when the tool is not on the
    canvas at ``z_travel`` or more)."""
    p = em.p
    at = _climb_point(p, (em.x, em.y), (x, y)) if p.z_travel is not None else None
    if at is None or em.z < p.z_travel - 1e-9:
        em.pen_up()
    elif em.z < p.z_up:
        em.rapid(at[0], at[1], p.z_up)
    em.rapid(x, y)


def _travel_on(em: _Emitter, x: float, y: float) -> None:
    """Travel to a stroke's start (``x``, ``y``): from a station off the canvas at ``z_up``, at
    that height until the way comes onto the canvas, then down to ``z_travel`` on the way."""
    p = em.p
    if p.z_travel is None or em.z != p.z_up:
        em.rapid(x, y)
        return
    at = _climb_point(p, (x, y), (em.x, em.y))
    if at is None:
        em.rapid(x, y)
        return
    if fmt(at[0]) != fmt(em.x) or fmt(at[1]) != fmt(em.y):
        em.rapid(at[0], at[1])
    em.rapid(x, y, p.z_travel)


def to_gcode(plan: Plan) -> Program:
    """Emit the plan as GRBL G-code. See the module docstring for the dialect."""
    p = plan.profile
    em = _Emitter(p)
    if p.homing:
        # GRBL leaves the tool $27 short of the +X +Y +Z switches, machine space's top corner
        homed = tuple(-p.homing_pulloff - o for o in p.work_offset)
        em.emit("$H", "sync", homed)
    for line in modal_lines(p):
        em.emit(line)
    # Pen up first, whatever state the machine woke in.
    if p.lift == "servo":
        em.pen_up()
    else:
        em.rapid(z=p.z_up)
    header = len(em.lines)
    step_lines: list[tuple[int, int]] = []
    for k, step in enumerate(plan.steps):
        first = len(em.lines)
        if step.kind == "draw":
            path = plan.paths[step.index]
            x0, y0 = path.xy[0]
            if path.z is None:
                em.rapid(x0, y0)
                em.pen_down()
                for x, y in path.xy[1:]:
                    em.linear(x, y, None, p.feed_draw)
                if len(path.xy) == 1:
                    em.emit(f"G4P{fmt(0.1)}", "dwell", seconds=0.1)  # a dot
            else:
                _travel_on(em, float(x0), float(y0))
                em.pen_down(float(path.z[0]))
                for (x, y), z in zip(path.xy[1:], path.z[1:], strict=True):
                    em.linear(x, y, float(z), p.feed_draw)
            em.pen_up(_clearance(plan, k))
            if p.lift != "servo":
                # GRBL answers a dwell only once the planner has drained, so this ``ok`` says
                # the stroke is finished, not just received: resume relies on it. (A servo's
                # pen-up already ends in a dwell.)
                em.emit("G4P0", "dwell", seconds=0.0)
        elif step.kind == "pen":
            # the operator changes pens at the origin; M0 holds the machine until cycle start
            pen = p.pens[step.index]
            r, g, b = pen.colour
            em.pen_up()
            em.rapid(0.0, 0.0)
            em.emit(f"(pen {step.index + 1} {pen.width:g}mm ink {r} {g} {b})")
            em.emit("M0", "sync", tool=step.index)
        else:
            wx, wy, wz = _station(p, step)
            _travel_off(em, wx, wy)  # at the wells at full height, clear of their rims
            em.linear(None, None, wz, p.feed_z)
            em.emit(f"G4P{fmt(DIP_DWELL_S)}", "dwell", seconds=DIP_DWELL_S)  # take up paint
            em.rapid(z=p.z_up)
        step_lines.append((first, len(em.lines) - 1))
    em.pen_up()
    em.rapid(0.0, 0.0)
    em.emit("G4P0", "dwell", seconds=0.0)  # its ok means the machine is back and idle
    return Program(em.lines, em.moves, step_lines, header, modal_lines(p))


def resume_program(plan: Plan, program: Program, step: int) -> list[str]:
    """The lines to send to resume at plan step ``step`` on a freshly reset board: home (where
    the profile homes), restore modal state, lift the pen, then every line from that step on.
    The step's first line is its pen-up travel, so the tool goes there with the pen up."""
    p = plan.profile
    lines = ["$H"] if p.homing else []
    lines += list(program.modal)
    lines.append(f"M3S{p.servo_up}" if p.lift == "servo" else f"G0Z{fmt(p.z_up)}")
    # The first feed move after a restart must name its feed again: GRBL forgot it on reset.
    first = program.step_lines[step][0]
    out = []
    fed = False
    for k in range(first, len(program.lines)):
        line = program.lines[k]
        if not fed and line.startswith("G1"):
            if "F" not in line:
                line = line + f"F{fmt(program.moves[k].feed)}"
            fed = True
        out.append(line)
    return lines + out
