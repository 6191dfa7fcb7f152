"""Bounds on a brush's work, so that every valid payload finishes in bounded time.

A stroke is taken as at most ``max_stroke_length`` px of arc length (longer ones are refused),
resampled at a spacing tied to its radius and capped in points, so a brush's cost depends on
the image and the brush's own caps, not on how many points a client sent. The Freehand live
wire stays within ``LIVE_WIRE_MARGIN`` px of the stroke and snaps through at most
``LIVE_WIRE_PIXELS`` pixels of crops in all; a stroke that would need more is used as drawn.
These are the rules of engine version 9 (:mod:`engine.versions`); Bases of earlier versions
keep the unbounded rules, so their logs replay as they were made.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from engine.brushes.brush_stroke import BrushStroke, resample
from engine.errors import InputError

#: A stroke may trace at most this many times (H + W) px.
LENGTH_PER_SIDE = 4
#: Points a stroke is resampled to at most, per brush.
MAX_POINTS = {"split": 512, "merge": 512, "smooth": 160, "freehand": 1024}
#: Freehand snap: the live wire's margin around each segment and its waypoint snap radius (px).
LIVE_WIRE_MARGIN = 16.0
#: Freehand snap: the total area (px) of the live-wire crops of one stroke, and their number
#: (the waypoints spread out along a longer stroke).
LIVE_WIRE_PIXELS = 262_144
LIVE_WIRE_SEGMENTS = 64
#: Smooth: the spacing (px) its strokes are resampled at, whatever the brush size.
SMOOTH_SPACING = 2.0
#: Smooth: how far from the stroke a connecting path may run (px), whatever the brush size.
SMOOTH_REACH = 64.0


def max_stroke_length(shape: tuple[int, int]) -> float:
    """The longest stroke (px of arc length) on an (H, W) image."""
    return float(LENGTH_PER_SIDE * (shape[0] + shape[1]))


def arc_length(points: np.ndarray) -> float:
    """Arc length (px) of a polyline (n, 2)."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def spacing_for(radius: float) -> float:
    """The sample spacing (px) of a stroke of brush ``radius``: half the radius, 2..16 px."""
    return float(np.clip(radius / 2.0, 2.0, 16.0))


def bounded_stroke(stroke: BrushStroke, shape: tuple[int, int], kind: str) -> BrushStroke:
    """``stroke`` resampled at :func:`spacing_for` its radius (wider when it would exceed
    ``MAX_POINTS[kind]``), ends kept; raises InputError for a stroke longer than
    :func:`max_stroke_length`."""
    pts = stroke.points
    if pts.shape[0] < 2:
        return stroke
    length = arc_length(pts)
    cap = max_stroke_length(shape)
    if length > cap:
        h, w = shape
        raise InputError(
            f"{kind}.stroke: 'points' trace {length:.0f} px; a stroke may be at most "
            f"{cap:.0f} px long on this {w}x{h} image"
        )
    if length == 0:
        return replace(stroke, points=pts[:1].copy())
    # Smooth's K (eqs. 5-7) counts stroke points: its spacing stays fine at any radius
    fine = SMOOTH_SPACING if kind == "smooth" else spacing_for(stroke.radius)
    step = max(fine, length / (MAX_POINTS[kind] - 1))
    return replace(stroke, points=resample(pts, step))


def live_wire_area(nodes: list[np.ndarray], margin: float, shape: tuple[int, int]) -> int:
    """Total pixels of the live-wire crops joining consecutive ``nodes`` (area coords)."""
    h, w = shape
    m = max(int(np.ceil(margin)), 1)
    total = 0
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        lo = np.clip(np.floor(np.minimum(a, b)).astype(int) - m, 0, [w, h])
        hi = np.clip(np.floor(np.maximum(a, b)).astype(int) + m + 1, 0, [w, h])
        total += int(np.prod(hi - lo))
    return total
