"""Reading and validating stroke lists (``brushgraph-strokes`` version 1, see docs/strokes.md).

A stroke list is the painting engine's output: centre lines in image pixels (x right, y down),
a full brush width per point, an sRGB colour, a layer and the segment it came from. Each stroke
starts at its widest end; brush plotters keep that start, pens may reverse.

The format has one definition, the painting engine's (:class:`engine.painting.StrokeList`): this
module reads files through it and only adds what a device needs (file errors naming the file).
"""

from __future__ import annotations

import json
from pathlib import Path

from engine.errors import InputError
from engine.painting.strokes import Stroke, StrokeList

__all__ = ["Stroke", "StrokeFileError", "StrokeList", "load_strokes", "parse_strokes"]


class StrokeFileError(InputError):
    """A stroke list that does not follow the ``brushgraph-strokes`` format."""


def parse_strokes(data) -> StrokeList:
    """Validate a decoded stroke-list document; errors name the stroke and field."""
    try:
        return StrokeList.from_json(data)
    except StrokeFileError:
        raise
    except InputError as exc:
        raise StrokeFileError(str(exc)) from None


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
    return sl.to_json()
