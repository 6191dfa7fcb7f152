"""Presets of the vector drawing: named sets of options, as a tracer's presets are.

A preset fixes the global detail level λ and how the regions are drawn; nothing else. Each is
documented by its ``summary`` (what the command line's help and the API show) so the words a
user reads are the options applied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import InputError


@dataclass(frozen=True)
class Preset:
    """One named set of drawing options.

    Attributes
    ----------
    name : the preset's name.
    lam : the global detail level λ in [0, 1] it starts at.
    outline : draw the visible edges only, no fills.
    gradients : a region's fill may be a linear gradient fitted to its pixels.
    palette : "mean" (each region its mean colour) or "ink" (black or white by lightness).
    summary : one sentence on what it draws.
    """

    name: str
    lam: float
    outline: bool = False
    gradients: bool = False
    palette: str = "mean"
    summary: str = ""


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "photo",
            0.1,
            gradients=True,
            summary="fine detail (λ 0.1): many regions, shaded ones filled with fitted "
            "linear gradients",
        ),
        Preset(
            "poster",
            0.5,
            summary="λ 0.5: a few hundred flat regions at most, each its mean colour",
        ),
        Preset(
            "outline",
            0.5,
            outline=True,
            summary="the edges of the λ 0.5 drawing as black lines, no fills",
        ),
        Preset(
            "lineart",
            0.3,
            palette="ink",
            summary="λ 0.3 regions filled black or white by their lightness",
        ),
    )
}
DEFAULT_PRESET = "photo"


def preset(name: str) -> Preset:
    """The preset called ``name``; an :class:`InputError` naming the choices otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}") from None


def svg_options(p: Preset) -> dict:
    """The keyword options of :func:`engine.document.render_svg` that draw preset ``p``."""
    return {"outline": p.outline, "gradients": p.gradients, "palette": p.palette}


def ink_colours(colours: np.ndarray) -> np.ndarray:
    """(R, 3) uint8: black for regions darker than mid-grey (Rec. 601 luma), else white."""
    luma = np.asarray(colours, dtype=np.float64) @ np.array([0.299, 0.587, 0.114])
    return np.where((luma < 128.0)[:, None], 0, 255).astype(np.uint8) * np.ones((1, 3), np.uint8)
