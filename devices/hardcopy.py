"""A drawing made for the machine's tool, and the whole hard copy: plan, program, estimate.

:func:`tool_drawing` turns an image into the strokes that suit a profile's tool, at the canvas's
real scale (``fit_placement``'s mm per px): a brush paints in its wells' colours only
(``engine.hardcopy.palette_strokes``, widths within the depth table's range, strokes within
``reload_length``, a painted-length budget from the plot time asked for); a pen hatches the
tone (``engine.hardcopy.hatch_strokes`` with the profile's first pen) and draws the vector
drawing's edges over it when given them. :func:`hard_copy` plans, emits and estimates any stroke
list for a profile and renders what the machine would put on paper.
"""

from __future__ import annotations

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

#: Plot time the brush painting's painted length is budgeted for, minutes.
PLOT_MINUTES = 60.0
#: Share of the plot time a brush spends painting (the rest: lifts, travel, dips).
PAINTING_SHARE = 0.5


def mm_per_px(width: int, height: int, profile: Profile, scale: float | None = None) -> float:
    """The scale (mm per image px) a ``width`` x ``height`` px drawing is plotted at: fitted to
    the canvas, or ``scale`` when given."""
    return fit_placement(width, height, profile, scale).scale


def tool_drawing(
    image: np.ndarray,
    profile: Profile,
    outlines: StrokeList | None = None,
    plot_minutes: float = PLOT_MINUTES,
    scale: float | None = None,
) -> StrokeList:
    """The strokes that draw ``image`` ((H, W, 3) uint8) with the tool of ``profile``.

    Brush: palette painting in the wells' colours, painted length at most
    ``PAINTING_SHARE * plot_minutes`` at the draw feed. Pen: hatching with the first pen, then
    ``outlines`` (a stroke list on the same W x H px canvas, drawn last as layer 1) if given.
    ``scale``: mm per px when the drawing is not fitted to the canvas.
    """
    from engine import hardcopy  # noqa: PLC0415 (loads the kernels only when drawing)

    h, w = image.shape[:2]
    scale = mm_per_px(w, h, profile, scale)
    if profile.kind == "brush":
        return hardcopy.palette_strokes(
            image,
            scale,
            np.array([well.color for well in profile.wells], np.uint8),
            paper=profile.paper,
            width_range_mm=profile.brush_range,
            reload_length_mm=profile.reload_length or float("inf"),
            max_drawn_mm=PAINTING_SHARE * plot_minutes * profile.feed_draw,
        )
    pen = profile.pens[0]
    hatch = hardcopy.hatch_strokes(image, scale, pen.width, pen.color, profile.paper)
    if outlines is None:
        return hatch
    return merge_layers(hatch, outlines)


def merge_layers(first: StrokeList, *more: StrokeList) -> StrokeList:
    """One stroke list of ``first``'s canvas: its strokes, then each further list's on the
    next layers (so a plan draws them after)."""
    strokes = list(first.strokes)
    top = max((s.layer for s in strokes), default=-1)
    for sl in more:
        base = top + 1
        for s in sl.strokes:
            strokes.append(type(s).make(s.points, s.widths, s.color, base + s.layer, s.segment))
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
