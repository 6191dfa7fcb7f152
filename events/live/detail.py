"""The web editor's Detail slider as a table: the λ and the region count at each of its
positions, so that equal steps of the slider change the drawing by similar amounts.

λ itself is a contrast: most boundaries of a photo lie in a narrow band of it, so equal steps
of λ change the drawing very unequally. Position ``d`` in [0, 1] of the slider is instead the
detail level of :func:`engine.presets.detail_lambda`: the λ whose cut has about
``n_leaves ** d`` regions, so every equal step multiplies the number of regions by about the
same factor (the command line's ``--detail D`` names the same number of regions, merged by
fit). The table depends on the Base only (its hierarchy), so every client of a document shows
the same scale.
"""

from __future__ import annotations

import numpy as np

from engine.document import Base
from engine.presets import detail_lambda

#: Slider steps between detail 0 (one region) and 1 (every leaf region): the client's
#: ``step`` is ``1 / SLIDER_STEPS``.
SLIDER_STEPS = 200


def cut_regions(n_leaves: int, merge_altitudes: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The number of regions of the hierarchy's cut at each λ in ``lam`` (any shape):
    ``n_leaves`` minus the merges at or below λ (``merge_altitudes``, as
    :func:`engine.presets.regions_lambda` takes them)."""
    alt = np.sort(np.asarray(merge_altitudes, dtype=np.float64))
    alt = alt[np.isfinite(alt)]
    return n_leaves - np.searchsorted(alt, np.asarray(lam, dtype=np.float64), side="right")


def detail_scale(base: Base, steps: int = SLIDER_STEPS) -> dict:
    """The slider's table for ``base``: ``{"steps", "n_leaves", "lambda", "regions"}``, where
    ``lambda[i]`` is the λ at position ``i / steps`` (non-increasing in ``i``: position 0 is
    one region, ``steps`` every leaf) and ``regions[i]`` the regions of the Base's cut there
    (before any edit; the edges a brush marked keep their marks at any λ)."""
    h = base.hierarchy
    merges = h.altitudes[h.n_leaves :]
    lams = np.array([detail_lambda(h.n_leaves, merges, i / steps) for i in range(steps + 1)])
    regions = cut_regions(h.n_leaves, merges, lams)
    return {
        "steps": steps,
        "n_leaves": int(h.n_leaves),
        "lambda": [float(x) for x in lams],
        "regions": [int(r) for r in regions],
    }
