"""Automatic painting with few brush strokes (the painting thesis, chapters 3-7).

image -> luminance segments (or contour-graph regions) -> smoothed masks -> distance transform
-> ridge set -> thinning -> tokens -> grouped strokes (B-splines) -> Filbert brush rendering.
"""

from engine.painting.config import PaintConfig
from engine.painting.pipeline import enhance, paint
from engine.painting.render import make_underpainting, render, render_svg
from engine.painting.strokes import Stroke, StrokeList, stroke_list_hash
from engine.painting.timelapse import save_timelapse

__all__ = [
    "PaintConfig",
    "Stroke",
    "StrokeList",
    "enhance",
    "make_underpainting",
    "paint",
    "render",
    "render_svg",
    "save_timelapse",
    "stroke_list_hash",
]
