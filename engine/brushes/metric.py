"""The seed's error metric between two line drawings (seed 000, User Study).

From each outline pixel of one drawing, the distance to the nearest outline pixel of the
other, clamped at 20 px; the mean over all outline pixels of both drawings.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

CLAMP = 20.0


def outline_distance(a: np.ndarray, b: np.ndarray, clamp: float = CLAMP) -> float:
    """Mean clamped nearest distance (px) between outline masks ``a`` and ``b`` (H, W) bool.

    Two empty drawings are 0 apart; every pixel of a drawing facing an empty one counts
    ``clamp``.
    """
    a = np.asarray(a, dtype=bool)
    b = np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"outline masks differ in shape: {a.shape} vs {b.shape}")
    n = int(a.sum()) + int(b.sum())
    if n == 0:
        return 0.0
    total = 0.0
    for src, dst in ((a, b), (b, a)):
        if not src.any():
            continue
        if dst.any():
            d = distance_transform_edt(~dst)[src]
            total += float(np.minimum(d, clamp).sum())
        else:
            total += clamp * float(src.sum())
    return total / n


def outline_mask(graph, visible: np.ndarray, geometry: dict | None = None) -> np.ndarray:
    """(H, W) bool outline pixels of the visible non-frame edges of a contour graph.

    Each edge is drawn through the pixels its points (or its geometry override) pass:
    a point (x, y) in area coordinates marks pixel (floor(y), floor(x)) clipped to the image.
    """
    h, w = graph.shape
    out = np.zeros((h, w), dtype=bool)
    geometry = geometry or {}
    ids = np.flatnonzero(visible & ~graph.is_frame)
    for k in ids.tolist():
        g = geometry.get(k)
        if g is None:
            p = graph.points[graph.offsets[k] : graph.offsets[k + 1]].astype(np.float64)
        else:
            p = np.asarray(g, dtype=np.float64)
        if p.shape[0] > 1:
            seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
            n = max(int(np.ceil(seg.sum() * 2)), 1)
            s = np.r_[0.0, np.cumsum(seg)]
            t = np.linspace(0, s[-1], n + 1)
            p = np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=1)
        x = np.clip(np.floor(p[:, 0]).astype(int), 0, w - 1)
        y = np.clip(np.floor(p[:, 1]).astype(int), 0, h - 1)
        out[y, x] = True
    return out
