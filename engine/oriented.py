"""What every edge detector returns: an edge map with its orientation, at the working scale
the detectors share. Kept apart from :mod:`engine.edges` (which chooses a detector) so that
each detector's module can build on it without importing that choice."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Longest side (px) the detectors work at; larger images shrink, and their maps are
#: interpolated back up.
ANALYSIS_SIDE = 512


@dataclass(frozen=True)
class OrientedEdges:
    """An edge map with its orientation, all float32 (H, W) at the image's size.

    ``strength`` in [0, 1]; ``normal``: the boundary normal's angle in [0, π); ``minor``: for
    the built-in detector, the smaller eigenvalue of its quadratic form over the larger, in
    [−1, 1] (0: the histograms differ only across ``normal``; 1: as much along it), so its
    response across any direction at angle Δ from the normal is
    strength · (cos²Δ + minor · sin²Δ)^γ, ``gamma`` the map's exponent
    (:func:`engine.edges.oriented_strength`); None for Structured Edges, which has no such form.
    ``crest``: the share of the crest map the hierarchy's frontier means should take for this
    map (None: the hierarchy's own default); a map already peaked on its boundaries gains
    nothing from crests.
    """

    strength: np.ndarray
    normal: np.ndarray
    minor: np.ndarray | None
    gamma: float
    crest: float | None = None
