"""The ultrametric contour map as an image: each boundary pixel's strength, 0 elsewhere."""

from __future__ import annotations

import numpy as np

from engine.contour_graph import lookup_pair_strength
from engine.hierarchy import Hierarchy


def ucm_image(h: Hierarchy) -> np.ndarray:
    """(H, W) float32 in [0, 1]: the strength of the boundary on a pixel's right or lower side.

    Each crack between two leaf regions is given to the pixel above or to the left of it, so
    boundaries are one pixel wide and a threshold at any λ draws closed contours.
    """
    labels = h.labels
    out = np.zeros(labels.shape, dtype=np.float32)
    for axis in (0, 1):
        a = labels[:-1, :] if axis == 0 else labels[:, :-1]
        b = labels[1:, :] if axis == 0 else labels[:, 1:]
        where = np.nonzero(a != b)
        lo = np.minimum(a[where], b[where])
        hi = np.maximum(a[where], b[where])
        s = lookup_pair_strength(np.stack([lo, hi], axis=1), h.pair_a, h.pair_b, h.pair_strength)
        target = out[:-1, :] if axis == 0 else out[:, :-1]
        np.maximum.at(target, where, s)
    return out


def to_uint16(strength: np.ndarray) -> np.ndarray:
    """Scale a [0, 1] map to uint16 for a 16-bit PNG."""
    return np.clip(np.rint(strength * 65535.0), 0, 65535).astype(np.uint16)
