"""Drawings made for a machine's real tool: what a plotter can put on paper.

Public API (the drawings are :class:`engine.painting.strokes.StrokeList`, points in image px):

- :func:`hatch_strokes` (``hatch``): tone for a single pen by hatching, held to a plot time
  by a :class:`PlotPace` and to a drawn length (``max_length_mm``);
- :func:`ink_coverage` (``tone``), the share of each pixel strokes ink, and
  :func:`drawn_length_mm`, the pen-down length of strokes; ``tone`` also holds the coverage a
  pixel needs and the error of a copy seen from a metre;
- :func:`hatch_pens` (``hatch_pens``): the same for several pens plotted one over another;
  ``hatch_budget`` fits a hatching to a drawn-length budget;
- :func:`outline_strokes`, :func:`outline_strokes_from_svg` (``outlines``): the vector
  drawing's visible edges as pen paths;
- :func:`palette_strokes` (``palette``): painting in a brush plotter's paint colours, its
  rows turned along the image's dominant structure by ``rows_frame`` and its painted cells
  made into brush marks by ``palette_marks``.

Names are loaded on first use (PEP 562), so importing one does not load the others' kernels.
"""

from __future__ import annotations

import importlib

# public name -> the submodule that defines it
_EXPORTS = {
    "PlotPace": "hatch",
    "drawn_length_mm": "tone",
    "hatch_pens": "hatch_pens",
    "hatch_strokes": "hatch",
    "ink_coverage": "tone",
    "outline_strokes": "outlines",
    "outline_strokes_from_svg": "outlines",
    "palette_strokes": "palette",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"engine.hardcopy.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
