"""Automatic painting with few brush strokes (the painting thesis, chapters 3-7).

image -> luminance segments (or contour-graph regions) -> smoothed masks -> distance transform
-> ridge set -> thinning -> tokens -> grouped strokes (B-splines) -> Filbert brush rendering.

The names below are loaded on first use (PEP 562), so that reading a stroke list
(``engine.painting.strokes``, as the plotter's commands do) does not load the whole pipeline
and its compiled kernels.
"""

from __future__ import annotations

import importlib
import sys
import types

# public name -> the submodule that defines it
_EXPORTS = {
    "PaintConfig": "config",
    "Stroke": "strokes",
    "StrokeList": "strokes",
    "stroke_list_hash": "strokes",
    "enhance": "pipeline",
    "paint": "pipeline",
    "make_underpainting": "render",
    "render": "render",
    "render_svg": "render",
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


class _Package(types.ModuleType):
    """The import system binds a loaded submodule to its package's attribute of that name;
    for ``render`` the exported function must win over the submodule, as it did when this
    file imported everything at once."""

    def __setattr__(self, name: str, value) -> None:
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
