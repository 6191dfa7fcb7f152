"""Automatic painting with few brush strokes (the painting thesis, chapters 3-7).

image -> luminance segments (or contour-graph regions) -> smoothed masks -> distance transform
-> ridge set -> thinning -> tokens -> grouped strokes (B-splines) -> Filbert brush rendering.

The public API is the names of ``__all__``, loaded on first use (PEP 562), so that reading a
stroke list (``engine.painting.strokes``, as the plotter's commands do) does not load the whole
pipeline and its compiled kernels. ``render`` is the function of :mod:`.rendering`, which draws
the strokes with Filbert brushes.

The pixel and graph loops that whole-array numpy cannot express cheaply are numba kernels
(``cache=True``: compiled once per machine, then loaded from numba's disk cache). A module's
kernels live beside it, ``segmentation.py``'s in ``_segmentation_kernels.py`` and so on, and
nowhere else: numba keys that cache on the source file, so an edit to the Python of a stage
does not make its kernels compile again.
"""

from __future__ import annotations

import importlib

# public name -> the submodule that defines it
_EXPORTS = {
    "PaintConfig": "config",
    "Stroke": "strokes",
    "StrokeList": "strokes",
    "stroke_list_hash": "strokes",
    "enhance": "pipeline",
    "paint": "pipeline",
    "make_underpainting": "rendering",
    "render": "rendering",
    "strokes_svg": "rendering",
    "save_timelapse": "timelapse",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:  # not ours: submodules are then imported as usual
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"engine.painting.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
