"""Covering the bare canvas the strokes leave inside their own segments (an economy step).

Painted alike on plain paper, the pixels no stroke reaches keep the ground colour, and they
cost more than their share: about 5 % of the pixels made 40-55 % of the squared error in the
painting benchmark before this step and the longer stroke ends (``build``). Most lie just past
a stroke's side or end. Rather than adding strokes, the stroke of the pixel's own segment whose
centre line is nearest gets wider there, by a bounded amount, so the count stays the same.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from engine.painting import build, curves, economy
from engine.painting.flat import Flat
from engine.painting.strokes import Stroke

# How much wider a point may get: its radius plus the larger of these (px, fraction of it).
_MAX_GROW_PX = 3.0
_MAX_GROW_FRACTION = 0.5
_MARGIN = 0.7  # past the pixel centre, so the anti-aliased edge covers the pixel


def coverage(strokes: list[Stroke] | Flat, shape: tuple[int, int], taper_off: float) -> np.ndarray:
    """(H, W) bool: pixels whose centre the strokes' Filbert outlines cover (the quads between
    the outline's samples: the renderer's shape, tips included)."""
    return economy.layers(strokes, shape, taper_off)[0] >= 0


def cover_gaps(strokes: list[Stroke] | Flat, labels: np.ndarray, taper_off: float):
    """Widen strokes where pixels of their own segment are left bare.

    labels: (H, W) int segment ids (the ids in ``Stroke.segment``; 0 = not painted). Each bare
    pixel of segment s goes to the nearest centre-line point of the strokes of s; that point's
    width becomes enough to reach the pixel, if it need not grow by more than
    max(3 px, half its radius). Returns new strokes (same points; widths rounded as stored),
    each still starting at its widest end, in painting order (``build.painting_order``); a
    list of Stroke for a list, a Flat for a Flat.
    """
    if not isinstance(strokes, Flat):
        return cover_gaps(Flat.from_strokes(strokes), labels, taper_off).to_strokes()
    if len(strokes) == 0:
        return strokes
    h, w = labels.shape
    bare = (labels > 0) & ~coverage(strokes, (h, w), taper_off)
    if not bare.any():
        return strokes
    n_pts = np.diff(strokes.offsets)
    pts, wid = strokes.points, strokes.widths
    seg = np.repeat(strokes.segment, n_pts)
    # Nearest point of the pixel's own segment: the segment id as a third coordinate far apart
    # from every other segment's.
    far = 4.0 * (h + w)
    tree = cKDTree(np.column_stack([pts, seg * far]))
    yy, xx = np.nonzero(bare)
    d, k = tree.query(np.column_stack([xx + 0.5, yy + 0.5, labels[yy, xx] * far]))
    r = wid[k] / 2
    need = d + _MARGIN
    ok = (d < far / 2) & (need > r) & (need <= r + np.maximum(_MAX_GROW_PX, _MAX_GROW_FRACTION * r))
    if not ok.any():
        return strokes
    grow = np.zeros(len(pts))
    np.maximum.at(grow, k[ok], need[ok])
    new_w = np.maximum(wid, np.round(2 * grow, 3))
    offs = strokes.offsets
    # Keep the widest end first (a stroke that did not widen already starts there).
    pts, new_w = curves.widest_first_all(pts, new_w, offs)
    out = Flat(pts, new_w, offs, strokes.colour, strokes.layer, strokes.segment)
    # Back in painting order (a widened stroke may now sort as a broader one).
    broad = np.array([round(v, 1) for v in np.maximum.reduceat(new_w, offs[:-1]).tolist()])
    return out.take(build.stroke_order(broad, strokes.segment, pts[offs[:-1]]))
