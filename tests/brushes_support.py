"""Scenes and checks shared by the brush tests.

``bear_on_snow``: a sky band over a stair-stepped horizon, snow of faint bands below, and a bear in
the snow clear of the frame. ``assert_map_consistent``: a Freehand map agrees with its leaf labels.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from engine.brushes.retrace import crack_set_keys
from engine.brushes.synthetic import base_from_labels
from engine.contour_graph import OUTSIDE, trace_contours

SKY, BEAR = 0, 1
H, W = 120, 160


def horizon(x: np.ndarray) -> np.ndarray:
    """Row of the first snow pixel in column x: stairs 8 px wide, 1 px high."""
    return 40 + (x // 8) % 2


def bear_on_snow():
    yy, xx = np.mgrid[0:H, 0:W]
    labels = np.where(yy < horizon(xx), SKY, 2 + (yy - 40) // 15).astype(np.int32)
    bear = (((xx - 90) / 30.0) ** 2 + ((yy - 88) / 16.0) ** 2) <= 1.0
    labels[bear] = BEAR
    image = np.zeros((H, W, 3), np.uint8)
    image[labels == SKY] = (90, 110, 140)
    image[labels >= 2] = (225, 228, 235)
    image[labels == BEAR] = (200, 190, 150)
    strengths = {}
    for a in range(2, int(labels.max()) + 1):
        strengths[(SKY, a)] = strengths[(BEAR, a)] = 0.9
        for b in range(a + 1, int(labels.max()) + 1):
            strengths[(a, b)] = 0.1
    return base_from_labels(image, labels, strengths), labels


def assert_map_consistent(content) -> None:
    """The live edges of a Freehand map are exactly the boundaries of its leaf labels."""
    t = content.topology
    if t is None:
        return
    g = t.graph
    h, w = g.shape
    fresh = trace_contours(t.labels, np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
    live = np.flatnonzero(~t.retired)
    k_live, n_live = crack_set_keys(g.points, g.offsets, w)
    k_new, n_new = crack_set_keys(fresh.points, fresh.offsets, w)
    ours = {(int(k_live[i]), int(n_live[i]), *map(int, g.edge_regions[i])) for i in live}
    truth = {
        (int(k), int(n), *map(int, r))
        for k, n, r in zip(k_new, n_new, fresh.edge_regions, strict=True)
    }
    assert ours == truth
    assert (g.edge_regions[t.retired] == OUTSIDE).all()
    assert np.array_equal(np.bincount(t.labels.ravel(), minlength=t.n_leaves), t.leaf_count)
    boxes = ndimage.find_objects(t.labels + 1, max_label=t.n_leaves)
    want = np.array([[b[0].start, b[0].stop, b[1].start, b[1].stop] for b in boxes])
    assert np.array_equal(t.leaf_bbox, want)
