"""A plot plan: the stroke list turned into ordered machine paths, with paint reloads.

``build_plan(strokes, profile)`` places the strokes on the canvas (mm), simplifies them within the
profile's tolerance while keeping segments above its minimum length (GRBL parses about 400 lines
per second and its 15-block planner starves on tiny segments), groups them (brushes: by layer, then
by the paint well of their colour; pens: by layer), orders each group to minimise pen-up travel
(a brush with a ``reload_length``: splits each colour into runs of one dip each, least time to
and from the well first, :mod:`devices.dips`), optionally joins touching ends, and checks that
everything stays on the bed — all before any port is opened.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from devices.dips import dip_runs, move_seconds
from devices.geometry import (
    check_on_bed,
    enforce_min_segment,
    fit_placement,
    simplify_indices,
)
from devices.ordering import COMPILE_FROM, DEFAULT_EVALUATIONS, order_paths, search_compiled
from devices.profiles import Profile
from devices.strokes import StrokeList
from engine.jit_cache import compiling_notice


@dataclass(frozen=True)
class PlanPath:
    """One drawn path. ``xy``: (N, 2) float64 mm; ``z``: (N,) float64 mm (brush depth) or None
    (pen: the profile's pen-down); ``strokes``: indices of the source strokes it draws."""

    xy: np.ndarray
    z: np.ndarray | None
    colour: tuple[int, int, int]
    well: int  # index into profile.wells, -1 for pens
    strokes: tuple[int, ...]
    pen: int = 0  # index into profile.pens (pens only)

    @property
    def length(self) -> float:
        return float(np.hypot(*np.diff(self.xy, axis=0).T).sum()) if len(self.xy) > 1 else 0.0


@dataclass(frozen=True)
class Step:
    """One step of the plan: draw ``paths[index]``, dip into ``wells[index]``, rinse, or pause
    for the operator to put in ``pens[index]``."""

    kind: str  # "draw" | "reload" | "rinse" | "pen"
    index: int


@dataclass
class Plan:
    profile: Profile
    paths: list[PlanPath]
    steps: list[Step]
    placement: object
    stats: dict = field(default_factory=dict)

    def draw_steps(self) -> list[int]:
        """Indices into ``steps`` of the draw steps, in order."""
        return [i for i, s in enumerate(self.steps) if s.kind == "draw"]


def nearest_well(colour, profile: Profile) -> int:
    """Index of the profile's well whose paint colour is closest (RGB distance)."""
    wells = np.array([w.colour for w in profile.wells], float)
    return int(np.argmin(((wells - np.asarray(colour, float)) ** 2).sum(axis=1)))


def nearest_pen(colour, profile: Profile) -> int:
    """Index of the profile's pen whose ink colour is closest (RGB distance)."""
    inks = np.array([p.colour for p in profile.pens], float)
    return int(np.argmin(((inks - np.asarray(colour, float)) ** 2).sum(axis=1)))


#: How closely a brush path's simplified depth follows its stroke's, mm. The depth is the mark's
#: width (brush-z's table: two of width per one of depth), and a painted row's width against its
#: pitch is the tone it shows, so it is kept to this, finer than the profile's ``tolerance``.
DEPTH_TOLERANCE = 0.01


def _prepare_path(points_mm, z, profile: Profile):
    """``points_mm`` ((N, 2) mm) and brush depths ``z`` ((N,) mm or None) simplified within the
    profile's tolerance (the depth within ``DEPTH_TOLERANCE``), without segments shorter than
    its ``min_segment``."""
    z_scale = max(1.0, profile.tolerance / DEPTH_TOLERANCE)
    cols = points_mm if z is None else np.column_stack([points_mm, z * z_scale])
    keep = simplify_indices(cols, profile.tolerance)
    keep = keep[enforce_min_segment(cols[keep], profile.min_segment)]
    return points_mm[keep].copy(), (None if z is None else z[keep].copy())


def _placed_paths(strokes: StrokeList, profile: Profile, placement) -> list[PlanPath]:
    """Each stroke placed on the bed (mm), checked, simplified, with its brush depth and the
    well or pen of its colour, in stroke order."""
    brush = profile.kind == "brush"
    raw: list[PlanPath] = []
    for i, s in enumerate(strokes.strokes):
        xy = placement.apply(s.points)
        check_on_bed(xy, profile, f"stroke {i}")
        z = profile.depth_for_width(s.widths * placement.scale) if brush else None
        xy, z = _prepare_path(xy, z, profile)
        well = nearest_well(s.colour, profile) if brush else -1
        pen = nearest_pen(s.colour, profile) if len(profile.pens) > 1 else 0
        raw.append(PlanPath(xy, z, s.colour, well, (i,), pen))
    return raw


def _check_stations(profile: Profile) -> None:
    """The paint wells and the rinse well are on the bed."""
    for w in profile.wells:
        check_on_bed(np.array([[w.x, w.y]]), profile, "a paint well")
    if profile.rinse is not None:
        check_on_bed(np.array([profile.rinse[:2]]), profile, "the rinse well")


def _groups(
    raw: list[PlanPath], strokes: StrokeList, profile: Profile
) -> tuple[list[tuple[int, int]], list[list[int]]]:
    """The paths split into plotting groups, in plotting order: their keys and members.

    Groups keep the painter's layer order; brushes then go colour by colour (key: layer, well).
    Several pens plot pen by pen (one change each), each pen's strokes in layer order (key:
    pen, layer)."""
    pens = len(profile.pens) > 1

    def key_of(p: PlanPath) -> tuple[int, int]:
        layer = strokes.strokes[p.strokes[0]].layer
        return (p.pen, layer) if pens else (layer, p.well)

    keys = sorted({key_of(p) for p in raw})
    group_of = {k: g for g, k in enumerate(keys)}
    groups: list[list[int]] = [[] for _ in keys]
    for idx, p in enumerate(raw):
        groups[group_of[key_of(p)]].append(idx)
    return keys, groups


def _reversed(p: PlanPath) -> PlanPath:
    return PlanPath(
        p.xy[::-1].copy(),
        None if p.z is None else p.z[::-1].copy(),
        p.colour,
        p.well,
        p.strokes,
        p.pen,
    )


class _Machine:
    """The plan as it is written: its steps and paths, where the tool is, the pen-up travel so
    far, the pen and paint on it and the length painted since the last dip."""

    def __init__(self, profile: Profile):
        self.profile = profile
        self.paths: list[PlanPath] = []
        self.steps: list[Step] = []
        self.pos = np.zeros(2)
        self.travel = 0.0
        self.well: int | None = None
        self.pen: int | None = None
        self.painted_since_dip = 0.0

    def go(self, xy) -> None:
        """Travel pen-up to ``xy`` (mm)."""
        xy = np.asarray(xy, float)
        self.travel += float(np.hypot(*(xy - self.pos)))
        self.pos = xy

    def change_pen(self, pen: int) -> None:
        """Pause for the operator to put in ``pen``, at the origin."""
        self.steps.append(Step("pen", pen))
        self.go(np.zeros(2))
        self.pen = pen

    def change_well(self, well: int) -> None:
        """Rinse the brush (when it has paint and the profile has a rinse) and dip in ``well``."""
        rinse = self.profile.rinse
        if self.well is not None and rinse is not None:
            self.steps.append(Step("rinse", 0))
            self.go(rinse[:2])
        self.reload(well)
        self.well = well

    def reload(self, well: int) -> None:
        """Dip the brush in ``well``."""
        w = self.profile.wells[well]
        self.steps.append(Step("reload", well))
        self.go([w.x, w.y])
        self.painted_since_dip = 0.0

    def draw(self, p: PlanPath) -> None:
        """Travel to ``p``'s start and draw it."""
        self.go(p.xy[0])
        self.steps.append(Step("draw", len(self.paths)))
        self.paths.append(p)
        self.painted_since_dip += p.length
        self.pos = p.xy[-1]


def build_plan(
    strokes: StrokeList,
    profile: Profile,
    scale: float | None = None,
    offset: tuple[float, float] | None = None,
    max_evaluations: int | None = DEFAULT_EVALUATIONS,
    time_budget: float | None = None,
    notice: Callable[[str], None] | None = None,
) -> Plan:
    """Turn a stroke list into a checked, ordered plan for ``profile``.

    ``scale`` (mm/px) and ``offset`` (mm) place the drawing explicitly instead of fitting it to
    the canvas; a placement that leaves the bed raises :class:`~devices.geometry.OffBedError`.
    ``notice`` is told, once, when the ordering is about to compile its kernels (a machine's
    first large plan), so a long pause is not taken for a hang.
    """
    placement = fit_placement(strokes.width, strokes.height, profile, scale, offset)
    raw = _placed_paths(strokes, profile, placement)
    _check_stations(profile)
    keys, groups = _groups(raw, strokes, profile)
    brush = profile.kind == "brush"
    pens = len(profile.pens) > 1
    machine = _Machine(profile)
    evaluations = 0
    for g, (key, members) in enumerate(zip(keys, groups, strict=True)):
        if pens and key[0] != machine.pen:
            machine.change_pen(key[0])
        if brush and key[1] != machine.well:
            machine.change_well(key[1])
        group = [raw[m] for m in members]
        if brush and profile.reload_length > 0:
            _paint_runs(machine, group, _next_stop(profile, keys[g + 1 :]))
            continue
        if notice is not None and len(group) >= COMPILE_FROM:
            if not search_compiled(profile.reversible):
                notice(compiling_notice("ordering"))
            notice = None
        ordered, spent = _travel_order(group, profile, machine.pos, max_evaluations, time_budget)
        evaluations += spent
        if profile.join_distance > 0 and not brush:
            ordered = _join(ordered, profile.join_distance)
        for p in ordered:
            machine.draw(p)
    plan = Plan(profile, machine.paths, machine.steps, placement)
    plan.stats = _stats(strokes, machine, evaluations)
    return plan


def _travel_order(
    group: list[PlanPath],
    profile: Profile,
    origin: np.ndarray,
    max_evaluations: int | None,
    time_budget: float | None,
) -> tuple[list[PlanPath], int]:
    """``group`` in the order (and directions) of least pen-up travel from ``origin``, and the
    evaluations the search spent."""
    o = order_paths(
        np.array([p.xy[0] for p in group]),
        np.array([p.xy[-1] for p in group]),
        reversible=profile.reversible,
        origin=origin,
        max_evaluations=max_evaluations,
        time_budget=time_budget,
    )
    ordered = [
        _reversed(group[k]) if rev else group[k]
        for k, rev in zip(o.order.tolist(), o.reverse.tolist(), strict=True)
    ]
    return ordered, o.evaluations


def _next_stop(profile: Profile, later: list[tuple[int, int]]) -> np.ndarray:
    """Where a brush goes after painting a group, given the keys of the groups after it: the
    rinse (or the next well) at a change of colour, the origin after the last."""
    if not later:
        return np.zeros(2)
    if profile.rinse is not None:
        return np.asarray(profile.rinse[:2], float)
    w = profile.wells[later[0][1]]
    return np.array([w.x, w.y])


def _paint_runs(machine: _Machine, group: list[PlanPath], then: np.ndarray) -> None:
    """Paint one colour's paths in the runs of :func:`devices.dips.dip_runs`, a dip before each
    run but a first one that a fresh dip starts; last the run whose end is the shortest way
    on to ``then`` (mm, where the brush goes next) rather than back to the well."""
    p = machine.profile
    well = np.array([p.wells[group[0].well].x, p.wells[group[0].well].y])
    rate = p.feed_travel / 60.0
    ends = np.array([q.xy[-1] for q in group])
    runs = dip_runs(
        np.array([q.xy[0] for q in group]),
        ends,
        np.array([q.length for q in group]),
        well,
        p.reload_length,
        rate,
        p.acceleration,
        dip_seconds(p),
    )
    last = ends[[r[-1] for r in runs]]
    on = move_seconds(last, then, rate, p.acceleration) - move_seconds(
        last, well, rate, p.acceleration
    )
    runs.append(runs.pop(int(np.argmin(on))))
    for run in runs:
        if machine.painted_since_dip > 0:
            machine.reload(group[0].well)
        for k in run:
            machine.draw(group[k])


#: How long the brush rests in a well to take up paint (or in the rinse), s.
DIP_DWELL_S = 0.3


def dip_seconds(profile: Profile) -> float:
    """What a dip adds to a trip to the well, s: the Z strokes down to ``dip_z`` and back up,
    the rest in the paint, and, when a well is on the canvas, the full lift (``z_up``, not
    ``z_travel``) off the paper and back at the Z feed. (With every well off the canvas, the
    G-code climbs from ``z_travel`` to ``z_up`` while it travels: no extra.)"""
    rate, acc = profile.feed_z / 60.0, profile.z_acceleration
    lift = profile.z_travel if profile.z_travel is not None else profile.z_up
    down = profile.z_up - profile.dip_z
    extra = 0.0
    if any(on_canvas(profile, w.x, w.y) for w in profile.wells):
        extra = move_seconds(np.zeros(2), [profile.z_up, 0.0], rate, acc)
        extra -= move_seconds(np.zeros(2), [lift, 0.0], rate, acc)
    strokes = 2 * move_seconds(np.zeros(2), [down, 0.0], rate, acc)
    return float(strokes + 2 * extra + DIP_DWELL_S)


def on_canvas(profile: Profile, x: float, y: float) -> bool:
    """Whether the bed point (``x``, ``y``) mm lies on the profile's canvas (its margin in)."""
    cx, cy, cw, ch = profile.canvas
    return cx <= x <= cx + cw and cy <= y <= cy + ch


def _stats(strokes: StrokeList, machine: _Machine, evaluations: int) -> dict:
    paths, steps = machine.paths, machine.steps
    return {
        "strokes": len(strokes.strokes),
        "paths": len(paths),
        "segments": int(sum(max(len(p.xy) - 1, 0) for p in paths)),
        "drawn_mm": float(sum(p.length for p in paths)),
        "travel_mm": machine.travel,
        "reloads": sum(1 for s in steps if s.kind == "reload"),
        "pen_changes": sum(1 for s in steps if s.kind == "pen"),
        "evaluations": evaluations,
    }


def _join(paths: list[PlanPath], distance: float) -> list[PlanPath]:
    """Join consecutive pen paths whose exit and next entry are within ``distance`` mm."""
    out = [paths[0]] if paths else []
    for p in paths[1:]:
        last = out[-1]
        if float(np.hypot(*(p.xy[0] - last.xy[-1]))) <= distance:
            out[-1] = PlanPath(
                np.vstack([last.xy, p.xy[1:] if len(p.xy) > 1 else p.xy[:0]]),
                None,
                last.colour,
                last.well,
                last.strokes + p.strokes,
                last.pen,
            )
        else:
            out.append(p)
    return out
