"""A drawing made for the machine's tool, and the whole hard copy: plan, program, estimate.

:func:`tool_drawing` turns an image into the strokes that suit a profile's tool, at the canvas's
real scale (``fit_placement``'s mm per px): a brush paints in its wells' colours only
(``engine.hardcopy.palette_strokes``, widths within the depth table's range, strokes within
``reload_length``, a painted-length budget from the plot time asked for); a pen hatches the
tone (``engine.hardcopy.hatch_strokes``; with several pens ``hatch_pens``) and draws the vector
drawing's edges over it when given them. :func:`hard_copy` plans, emits and estimates any stroke
list for a profile and renders what the machine would put on paper. :func:`tool_copy` fits the
copy to its plot time: a brush copy with time to spare gets finer rows, one over it fewer,
longer strokes or wider rows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from devices.adapter import adapter_for
from devices.gcode import Program
from devices.geometry import fit_placement
from devices.plan import Plan, build_plan
from devices.preview import PX_PER_MM, as_plotted
from devices.profiles import Profile
from devices.strokes import StrokeList
from engine.errors import InputError

#: Plot time the brush painting's painted length is budgeted for, minutes.
PLOT_MINUTES = 60.0
#: Share of the plot time a brush spends painting (the rest: lifts, travel, dips).
PAINTING_SHARE = 0.5
#: How many times the painter's vertical cost a brush copy over its plot time is painted again
#: with, in turn, before its painted length is cut: fewer, longer strokes (fewer lifts and dips)
#: keep the fine rows, whose detail SSIM sees more than it sees the wider rows' mixed colours.
REDRAW_VERTICAL = (4.0, 6.0)
#: A brush copy over its plot time by at most this share is painted again at the same vertical
#: cost one pitch step wider (its budget just under what it painted) before the vertical cost is
#: raised: a small overshoot costs less PSNR and no more SSIM that way than by fewer strokes.
STEP_OVERSHOOT = 0.02
#: How many times a copy still over its plot time is drawn again on a budget cut by the overshoot
#: (the estimate is not linear in the budget, so one cut can land just over).
BUDGET_TRIES = 3
#: A brush copy within its plot time is painted again with finer top rows, down a ladder of
#: pitches this far apart, mm, from the painter's own pitch to FINEST_PITCH_SHARE of it (and no
#: finer than twice the narrowest mark, so a light tone's thinnest mark still leaves most of its
#: band showing): finer rows show more detail and a finer row pattern, at more painted length.
PITCH_STEP_MM = 0.1
FINEST_PITCH_SHARE = 0.7
#: How many finer paintings a brush copy with time to spare may try (each one a plan).
FINER_TRIES = 2
#: Share of the plot time the hatching aims at (its pace is rougher than the estimate).
PACE_SHARE = 0.93


def mm_per_px(width: int, height: int, profile: Profile, scale: float | None = None) -> float:
    """The scale (mm per image px) a ``width`` x ``height`` px drawing is plotted at: fitted to
    the canvas, or ``scale`` when given."""
    return fit_placement(width, height, profile, scale).scale


def _pen_pace(profile: Profile, seconds: float):
    """The hatching's rough model of this pen machine's pace (``engine.hardcopy.PlotPace``):
    fitted to pen-z's estimate (0.97 of the draw feed, 0.5 s a path, 0.104 s a run of a
    line); a servo pen adds its two dwells and planner stops to every path."""
    from engine.hardcopy.hatch import PlotPace

    per_path = 0.5 + (2 * profile.dwell + 0.2 if profile.lift == "servo" else 0.0)
    return PlotPace(seconds, 0.97 * profile.feed_draw / 60.0, per_path, 0.104)


def tool_drawing(
    image: np.ndarray,
    profile: Profile,
    outlines: StrokeList | None = None,
    plot_minutes: float = PLOT_MINUTES,
    scale: float | None = None,
    budget: float = 1.0,
    max_length_mm: float | None = None,
    vertical_cost: float | None = None,
    pitch_mm: float | None = None,
) -> StrokeList:
    """The strokes that draw ``image`` ((H, W, 3) uint8) with the tool of ``profile``.

    Brush: palette painting in the wells' colours, painted length at most
    ``PAINTING_SHARE * plot_minutes`` at the draw feed. Pen: hatching with the pen (several
    pens: ``engine.hardcopy.hatch_pens``, the first ones the light tones, the last the darks),
    then ``outlines`` (a stroke list on the same W x H px canvas, drawn last as layer 1).
    ``scale``: mm per px when the drawing is not fitted to the canvas. ``budget`` scales the
    painted length (brush) or the time the hatching aims at (pen), for :func:`tool_copy`.
    ``max_length_mm``: the most a pen may draw, mm, outlines included (None: as the time
    allows); the hatching takes what the outlines leave. ``vertical_cost``, ``pitch_mm`` (its
    top rows' pitch): the brush painter's (``engine.hardcopy.palette_strokes``; None: its
    defaults).
    """
    from engine import hardcopy  # loads the kernels only when drawing

    h, w = image.shape[:2]
    scale = mm_per_px(w, h, profile, scale)
    if profile.kind == "brush":
        return hardcopy.palette_strokes(
            image,
            scale,
            np.array([well.colour for well in profile.wells], np.uint8),
            paper=profile.paper,
            width_range_mm=profile.brush_range,
            reload_length_mm=profile.reload_length or float("inf"),
            max_drawn_mm=budget * PAINTING_SHARE * plot_minutes * profile.feed_draw,
            vertical_cost=vertical_cost,
            pitch_mm=pitch_mm,
        )
    pen = profile.pens[0]
    seconds = budget * PACE_SHARE * plot_minutes * 60.0
    if outlines is not None:  # drawn on top of the hatching, in the same plot time
        paths = len(outlines.strokes)
        drawn = hardcopy.drawn_length_mm(outlines, scale)
        seconds = max(seconds - _pen_pace(profile, 0.0).estimate(drawn, paths, paths), 0.0)
    pace = _pen_pace(profile, seconds)
    if max_length_mm is not None and outlines is not None:
        max_length_mm -= hardcopy.drawn_length_mm(outlines, scale)
        if max_length_mm <= 0:
            raise InputError(
                f"the outlines alone draw {-max_length_mm / 1000:.2f} m more than the "
                "drawn-length budget"
            )
    if len(profile.pens) > 1:  # the pens in plotting order, each over the ones before
        pens = [(p.colour, p.width) for p in profile.pens]
        hatch = hardcopy.hatch_pens(
            image, scale, pens, profile.paper, pace=pace, max_length_mm=max_length_mm
        )
    else:
        hatch = hardcopy.hatch_strokes(
            image,
            scale,
            pen.width,
            pen.colour,
            profile.paper,
            pace=pace,
            max_length_mm=max_length_mm,
        )
    if outlines is None:
        return hatch
    return merge_layers(hatch, outlines)


def tool_copy(
    image: np.ndarray,
    profile: Profile,
    outlines: StrokeList | None = None,
    plot_minutes: float = PLOT_MINUTES,
    scale: float | None = None,
    notice: Callable[[str], None] | None = None,
    max_length_mm: float | None = None,
    **plan_options,
) -> HardCopy:
    """:func:`tool_drawing` planned as :func:`hard_copy`; a brush copy within ``plot_minutes``
    is painted again with finer top rows where the time allows (:func:`_finer_rows`). When the
    estimate is over ``plot_minutes``, drawn again: a brush paints again with the painter's
    vertical cost raised by each factor of ``REDRAW_VERTICAL`` in turn, each painting just over
    its time (by at most ``STEP_OVERSHOOT``) tried one pitch step wider first, and the first
    copy within the time wins; then (and for a pen) the budget is cut by the overshoot.
    ``max_length_mm`` bounds a pen hatching's drawn length (:func:`tool_drawing`)."""
    if max_length_mm is not None and profile.kind != "pen":
        raise InputError(
            f"a drawn-length budget is for a pen; {profile.name} paints with a brush "
            "(its painted length follows the plot time)"
        )
    limit = plot_minutes * 60.0

    def draw(
        budget: float = 1.0, vertical_cost: float | None = None, pitch_mm: float | None = None
    ) -> HardCopy:
        sl = tool_drawing(
            image,
            profile,
            outlines,
            plot_minutes,
            scale,
            budget,
            max_length_mm,
            vertical_cost,
            pitch_mm,
        )
        return hard_copy(sl, profile, notice=notice, scale=scale, **plan_options)

    copy = draw()
    if profile.kind == "brush" and copy.seconds <= limit:
        return _finer_rows(copy, profile, limit, lambda pitch: draw(pitch_mm=pitch))
    if copy.seconds > limit and notice is not None:
        notice(f"estimated {copy.seconds / 60:.0f} min: drawing again for {plot_minutes:g}")
    vertical_cost = None
    if profile.kind == "brush":
        from engine.hardcopy.palette import VERTICAL_COST

        full = PAINTING_SHARE * plot_minutes * profile.feed_draw
        for factor in (None, *REDRAW_VERTICAL):
            if factor is not None:
                if copy.seconds <= limit:
                    return copy
                vertical_cost = factor * VERTICAL_COST
                copy = draw(vertical_cost=vertical_cost)
            if limit < copy.seconds <= limit * (1 + STEP_OVERSHOOT):
                asked = _painted_mm(copy) * (1 - 1e-6)  # the painter's least step wider
                wider = draw(asked / full, vertical_cost)
                if wider.seconds <= limit:
                    return wider
    budget = 1.0
    if copy.seconds > limit and profile.kind == "brush":
        # the budget bounds the length painted, not asked for
        budget = copy.plan.stats["drawn_mm"] / (PAINTING_SHARE * plot_minutes * profile.feed_draw)
    for _ in range(BUDGET_TRIES):
        if copy.seconds <= limit:
            break
        budget *= 0.97 * limit / copy.seconds
        copy = draw(budget, vertical_cost)
    if copy.seconds > limit and notice is not None:
        notice(f"still estimated {copy.seconds / 60:.1f} min, over {plot_minutes:g}")
    return copy


def finer_pitches(profile: Profile) -> list[float]:
    """The top-row pitches, mm, finer than the palette painter's own for ``profile``'s brush,
    coarsest first: ``PITCH_STEP_MM`` apart, down to ``FINEST_PITCH_SHARE`` of its own pitch and
    no finer than twice its narrowest mark."""
    from engine.hardcopy.palette import top_pitch_mm

    own = top_pitch_mm(profile.brush_range)
    finest = max(FINEST_PITCH_SHARE * own, 2.0 * profile.brush_range[0])
    steps = int(math.floor((own - finest) / PITCH_STEP_MM + 1e-9))
    return [round(own - k * PITCH_STEP_MM, 6) for k in range(1, steps + 1)]


def _finer_rows(
    copy: HardCopy, profile: Profile, limit: float, draw: Callable[[float], HardCopy]
) -> HardCopy:
    """``copy`` (a brush painting at the painter's own pitch, estimated within ``limit`` s), or
    the one ``draw`` (a pitch, mm -> a copy) paints at the finest of :func:`finer_pitches`
    that stays within ``limit``.

    A plot's time goes as its number of rows (each a run of marks with its lifts and dips; the
    under-layer is a few wide rows), so a pitch is tried when the last painting's time per row
    says it fits: at most ``FINER_TRIES`` paintings, each over-time one teaching the next.
    """
    from engine.hardcopy.palette import top_pitch_mm

    ladder = finer_pitches(profile)
    seconds, pitch = copy.seconds, top_pitch_mm(profile.brush_range)  # of the last painting
    for _ in range(FINER_TRIES):
        fitting = [p for p in ladder if seconds * pitch / p <= limit]
        if not fitting:
            break
        finer = draw(fitting[-1])
        if finer.seconds <= limit:
            return finer
        seconds, pitch = finer.seconds, fitting[-1]
        ladder = [p for p in ladder if p > pitch]  # coarser than any tried over time
    return copy


def _painted_mm(copy: HardCopy) -> float:
    """The length ``copy``'s strokes ask to paint, mm, as the palette painter measures it."""
    from engine.hardcopy import drawn_length_mm

    return drawn_length_mm(copy.strokes, copy.plan.placement.scale)


def document_outlines(base, state, profile: Profile, scale: float | None = None):
    """A document's visible edges as strokes of the profile's last pen (the darkest, when the
    pens go light to dark); None for a brush."""
    if profile.kind != "pen":
        return None
    from engine.hardcopy import outline_strokes

    h, w = base.image.shape[:2]
    pen = profile.pens[-1]
    return outline_strokes(base, state, mm_per_px(w, h, profile, scale), pen.width, pen.colour)


def document_copy(
    base,
    state,
    profile: Profile,
    drawing: str = "tool",
    plot_minutes: float = PLOT_MINUTES,
    scale: float | None = None,
    notice: Callable[[str], None] | None = None,
    max_length_mm: float | None = None,
    **plan_options,
) -> HardCopy:
    """The hard copy of a document (its engine ``Base`` and ``State``): drawn for the tool from
    its image, with its contour graph's visible edges as a pen's outlines (``drawing="tool"``,
    :func:`tool_copy`, ``max_length_mm`` bounding the hatching), or its on-screen painting
    (``drawing="painting"``)."""
    if drawing == "painting":
        from engine.core import stroke_list

        sl = stroke_list(base, state)
        return hard_copy(sl, profile, notice=notice, scale=scale, **plan_options)
    if drawing != "tool":
        raise InputError(f"drawing must be tool or painting, got {drawing!r}")
    outlines = document_outlines(base, state, profile, scale)
    return tool_copy(
        base.image, profile, outlines, plot_minutes, scale, notice, max_length_mm, **plan_options
    )


def document_hard_copy(base, state, profile: Profile, drawing: str = "tool") -> HardCopy:
    """:func:`document_copy` with its defaults, kept in the Base's own engine cache (its owner's,
    e.g. the hub's) by document content (base id, state hash), profile and drawing, so a preview,
    its figures and the G-code download cost one plan."""
    from engine.cache import cache_of
    from engine.core import state_hash

    key = ("hard_copy", base.base_id, state_hash(state), profile.name, profile.source, drawing)
    return cache_of(base).get_or_make(key, lambda: document_copy(base, state, profile, drawing))


def merge_layers(first: StrokeList, *more: StrokeList) -> StrokeList:
    """One stroke list of ``first``'s canvas: its strokes, then each further list's on the
    next layers (so a plan draws them after)."""
    strokes = list(first.strokes)
    top = max((s.layer for s in strokes), default=-1)
    for sl in more:
        base = top + 1
        for s in sl.strokes:
            strokes.append(type(s).make(s.points, s.widths, s.colour, base + s.layer, s.segment))
            top = max(top, base + s.layer)
    return StrokeList(first.width, first.height, first.background, tuple(strokes))


@dataclass
class HardCopy:
    """A stroke list made ready for a machine: its plan, program, estimated seconds."""

    strokes: StrokeList
    plan: Plan
    program: Program
    seconds: float

    def preview(self, px_per_mm: float = PX_PER_MM) -> np.ndarray:
        """What the program puts on paper, in the image's orientation: (H, W, 3) uint8."""
        return as_plotted(self.plan, self.program, px_per_mm)

    def preview_png(self, px_per_mm: float = PX_PER_MM) -> bytes:
        """:meth:`preview` as PNG bytes."""
        import cv2

        ok, data = cv2.imencode(".png", self.preview(px_per_mm)[:, :, ::-1])
        return data.tobytes()

    def summary(self) -> dict:
        """The figures a user decides by: time, lengths, reloads, sizes."""
        st = self.plan.stats
        return {
            "profile": self.plan.profile.name,
            "strokes": st["strokes"],
            "paths": st["paths"],
            "lines": len(self.program.lines),
            "drawn_mm": round(st["drawn_mm"], 1),
            "travel_mm": round(st["travel_mm"], 1),
            "reloads": st["reloads"],
            "pen_changes": st.get("pen_changes", 0),
            "seconds": round(self.seconds, 1),
        }


def hard_copy(
    strokes: StrokeList,
    profile: Profile,
    notice: Callable[[str], None] | None = None,
    **plan_options,
) -> HardCopy:
    """Plan ``strokes`` for ``profile`` (``plan_options`` go to ``build_plan``), emit its
    program through the profile's adapter and estimate its run time."""
    plan = build_plan(strokes, profile, notice=notice, **plan_options)
    adapter = adapter_for(profile)
    program = adapter.emit(plan)
    return HardCopy(strokes, plan, program, adapter.estimate(program))
