"""The web editor's Detail slider as a table: the λ and the region count at each of its
positions, so that equal steps of the slider change the drawing by similar amounts.

λ itself is a contrast: most boundaries of a photo lie in a narrow band of it, so equal steps
of λ change the drawing very unequally. Position ``d`` in [0, 1] of the slider is instead the
detail level of :func:`engine.presets.detail_lambda`: the λ whose cut has about
``n_leaves ** d`` regions, so every equal step multiplies the number of regions by about the
same factor. The command line's ``--detail D`` names the same level: the compact drawing
(:mod:`events.live.exports`) keeps ``engine.presets.detail_keep(n_leaves, D)`` of the leaves,
merged by fit, at the slider position that shows the State's λ (:func:`slider_position`). The
table depends on the Base only (its hierarchy), so every client of a document shows the same
scale.
"""

from __future__ import annotations

import numpy as np

from engine.cache import cache_of
from engine.core import Base
from engine.presets import PRESETS, detail_lambdas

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


def scale_lambdas(base: Base, steps: int = SLIDER_STEPS) -> np.ndarray:
    """(steps + 1,) float64, read-only: the λ at each slider position ``i / steps``
    (non-increasing in ``i``), :func:`engine.presets.detail_lambdas`; kept in the
    Base's cache."""
    key = ("detail_scale_lambdas", base.base_id, int(steps))
    return cache_of(base).get_or_make(key, lambda: _scale_lambdas(base, steps))


def _scale_lambdas(base: Base, steps: int) -> np.ndarray:
    n = int(base.hierarchy.n_leaves)
    levels = [i / steps for i in range(steps + 1)]
    lams = detail_lambdas(n, base.hierarchy.altitudes[n:], levels)
    lams.setflags(write=False)
    return lams


def position_index(lambdas: np.ndarray, lam: float) -> int:
    """The slider step that shows λ ``lam``: the coarsest whose λ is at most ``lam`` (so its
    cut has at least the regions of ``lam``'s). ``lambdas`` non-increasing, the last 0; the
    browser's ``DetailScale.positionOf`` is the same rule."""
    at_or_below = np.flatnonzero(np.asarray(lambdas) <= float(lam))
    return int(at_or_below[0]) if at_or_below.shape[0] else len(lambdas) - 1


def slider_position(base: Base, lam: float, steps: int = SLIDER_STEPS) -> float:
    """The detail level in [0, 1] the slider shows at λ ``lam`` (a multiple of ``1 / steps``):
    the ``--detail`` of the command line that draws the same compact drawing."""
    return position_index(scale_lambdas(base, steps), lam) / steps


def detail_scale(base: Base, steps: int = SLIDER_STEPS) -> dict:
    """The slider's table for ``base``: ``{"steps", "n_leaves", "lambda", "regions",
    "paths", "compact"}``, where ``lambda[i]`` is the λ at position ``i / steps`` (non-increasing in
    ``i``: position 0 is one region, ``steps`` every leaf), ``regions[i]`` the regions of the
    Base's cut there (before any edit; the edges a brush marked keep their marks at any λ) and
    ``paths[i]`` the paths the compact drawing is allowed there (``n_leaves ** (i / steps)``
    rounded: its regions merged by fit plus its texture blobs; a few more at the coarse end,
    where no merge may join neighbours as unlike as :data:`engine.fit_merge.CEILING`) of the
    presets named in ``compact``."""
    h = base.hierarchy
    merges = h.altitudes[h.n_leaves :]
    lams = scale_lambdas(base, steps)
    regions = cut_regions(h.n_leaves, merges, lams)
    paths = [max(1, round(h.n_leaves ** (i / steps))) for i in range(steps + 1)]
    return {
        "steps": steps,
        "n_leaves": int(h.n_leaves),
        "lambda": [float(x) for x in lams],
        "regions": [int(r) for r in regions],
        "paths": [min(int(h.n_leaves), p) for p in paths],
        "compact": [p.name for p in PRESETS.values() if p.keep < 1.0],
    }
