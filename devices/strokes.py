"""Reading and validating stroke lists (``brushgraph-strokes`` version 1, see docs/strokes.md).

A stroke list is the painting engine's output: centre lines in image pixels (x right, y down),
a full brush width per point, an sRGB colour, a layer and the segment it came from. Each stroke
starts at its widest end; brush plotters keep that start, pens may reverse.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import InputError


class StrokeFileError(InputError):
    """A stroke list that does not follow the ``brushgraph-strokes`` format."""


@dataclass(frozen=True)
class Stroke:
    """One stroke. ``points``: (N, 2) float64 px; ``widths``: (N,) float64 px."""

    points: np.ndarray
    widths: np.ndarray
    color: tuple[int, int, int]
    layer: int = 0
    segment: int = -1


@dataclass(frozen=True)
class StrokeList:
    width: int
    height: int
    background: tuple[int, int, int]
    strokes: tuple[Stroke, ...]


def _color(value, where: str) -> tuple[int, int, int]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or any(isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255 for c in value)
    ):
        raise StrokeFileError(f"{where} must be three integers 0-255, got {value!r}")
    return (int(value[0]), int(value[1]), int(value[2]))


def parse_strokes(data) -> StrokeList:
    """Validate a decoded stroke-list document; errors name the stroke and field."""
    if not isinstance(data, dict):
        raise StrokeFileError("stroke list must be a JSON object")
    if data.get("format") != "brushgraph-strokes":
        raise StrokeFileError(f"format must be 'brushgraph-strokes', got {data.get('format')!r}")
    if data.get("version") != 1:
        raise StrokeFileError(f"unsupported stroke list version {data.get('version')!r} (know 1)")
    w, h = data.get("width"), data.get("height")
    for key, v in (("width", w), ("height", h)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise StrokeFileError(f"{key} must be a positive number of pixels, got {v!r}")
    background = _color(data.get("background", [255, 255, 255]), "background")
    raw = data.get("strokes")
    if not isinstance(raw, list):
        raise StrokeFileError("strokes must be a list")
    strokes = []
    for i, s in enumerate(raw):
        where = f"strokes[{i}]"
        if not isinstance(s, dict):
            raise StrokeFileError(f"{where} must be an object")
        try:
            pts = np.asarray(s.get("points"), dtype=np.float64)
        except (TypeError, ValueError):
            raise StrokeFileError(f"{where}.points must be a list of [x, y] numbers") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1:
            raise StrokeFileError(f"{where}.points must be a non-empty list of [x, y] pairs")
        if not np.isfinite(pts).all():
            raise StrokeFileError(f"{where}.points holds a non-finite number")
        try:
            widths = np.asarray(s.get("widths", [1.0] * len(pts)), dtype=np.float64)
        except (TypeError, ValueError):
            raise StrokeFileError(f"{where}.widths must be a list of numbers") from None
        if widths.shape != (len(pts),):
            raise StrokeFileError(
                f"{where}.widths must have one number per point ({len(pts)}), got shape "
                f"{widths.shape}"
            )
        if not np.isfinite(widths).all() or (widths < 0).any():
            raise StrokeFileError(f"{where}.widths must be finite and non-negative")
        color = _color(s.get("color"), f"{where}.color")
        layer = s.get("layer", 0)
        segment = s.get("segment", -1)
        if isinstance(layer, bool) or not isinstance(layer, int):
            raise StrokeFileError(f"{where}.layer must be an integer, got {layer!r}")
        if isinstance(segment, bool) or not isinstance(segment, int):
            raise StrokeFileError(f"{where}.segment must be an integer, got {segment!r}")
        strokes.append(Stroke(pts, widths, color, layer, segment))
    return StrokeList(int(round(w)), int(round(h)), background, tuple(strokes))


def load_strokes(path: str | Path) -> StrokeList:
    """Read and validate a stroke-list JSON file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StrokeFileError(f"stroke file {path} does not exist") from None
    except UnicodeDecodeError:
        raise StrokeFileError(f"{path.name}: not UTF-8 text") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StrokeFileError(f"{path.name}: not valid JSON: {exc}") from None
    try:
        return parse_strokes(data)
    except StrokeFileError as exc:
        raise StrokeFileError(f"{path.name}: {exc}") from None


def strokes_to_json(sl: StrokeList) -> dict:
    """The inverse of :func:`parse_strokes` (used by tests and stand-ins)."""
    return {
        "format": "brushgraph-strokes",
        "version": 1,
        "width": sl.width,
        "height": sl.height,
        "background": list(sl.background),
        "strokes": [
            {
                "points": s.points.tolist(),
                "widths": s.widths.tolist(),
                "color": list(s.color),
                "layer": s.layer,
                "segment": s.segment,
            }
            for s in sl.strokes
        ],
    }
