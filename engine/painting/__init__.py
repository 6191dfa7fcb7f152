"""Automatic painting with few brush strokes (the painting thesis, chapters 3-7).

image -> luminance segments (or contour-graph regions) -> smoothed masks -> distance transform
-> ridge set -> thinning -> tokens -> grouped strokes (B-splines) -> Filbert brush rendering.

The public API is the names of ``__all__``, loaded on first use (PEP 562, through
scientific-python's ``lazy_loader``, as scikit-image does), so that reading a stroke list
(``engine.painting.strokes``, as the plotter's commands do) does not load the whole pipeline
and its compiled kernels. ``render`` is the function of :mod:`.rendering`, which draws
the strokes with Filbert brushes.

The modules, in pipeline order: :mod:`engine.painting.config` (every setting),
:mod:`engine.painting.pipeline` (``paint``, ``enhance``), :mod:`engine.painting.segmentation`
(segments to paint), :mod:`engine.painting.axes` (medial axes of all segments) with
:mod:`engine.painting.thinning` (ridge set and thinning), :mod:`engine.painting.tokens`
(ridge points as tokens), :mod:`engine.painting.grouping` (tokens into strokes),
:mod:`engine.painting.curves` and :mod:`engine.painting.build` (stroke centre lines and
widths), :mod:`engine.painting.flat` (strokes as flat arrays meanwhile),
:mod:`engine.painting.economy` (colours, and strokes that do not pay dropped) with
:mod:`engine.painting.gaps` (bare canvas covered), :mod:`engine.painting.strokes` (the stroke
list and its JSON), :mod:`engine.painting.rendering` (Filbert brushes) and
:mod:`engine.painting.timelapse` (the painting growing, as an animated image).

The pixel and graph loops that whole-array numpy cannot express cheaply are numba kernels
(``cache=True``: compiled once per machine, then loaded from numba's disk cache). A module's
kernels live beside it, ``segmentation.py``'s in ``_segmentation_kernels.py`` and so on, and
nowhere else: numba keys that cache on the source file, so an edit to the Python of a stage
does not make its kernels compile again.
"""

from __future__ import annotations

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={  # submodule -> the public names it defines
        "config": ["PaintConfig"],
        "pipeline": ["enhance", "paint"],
        "rendering": ["make_underpainting", "render", "strokes_svg"],
        "strokes": ["Stroke", "StrokeList", "stroke_list_hash"],
        "timelapse": ["save_timelapse"],
    },
)
