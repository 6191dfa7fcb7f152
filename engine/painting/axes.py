"""Medial axes of all segments at once (thesis chapters 4-5): packed cut-outs, smoothing,
distance transform, ridge set, thinning, tracing, and the colour at each axis point."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi

from engine.painting import _axes_kernels, segmentation, thinning, tokens

Progress = Callable[[float, str], None]
_PAD = 3  # room for expand/shrink twice and a background ring for the distance transform


def _pack(sizes: np.ndarray, width: int) -> tuple[np.ndarray, int]:
    """Shelf-pack rectangles (n, 2) of (height, width) into rows of at most ``width`` px; returns
    top-left corners (n, 2) and the total height. Tallest first, so shelves waste little."""
    order = np.lexsort((np.arange(len(sizes)), -sizes[:, 0]))
    corners = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = 0
    for k in order:
        hh, ww = sizes[k]
        if x + ww > width and x > 0:
            y, x, shelf = y + shelf, 0, 0
        corners[k] = (y, x)
        x += ww
        shelf = max(shelf, hh)
    return corners, y + shelf


def segment_axes(
    labels: np.ndarray,
    image: np.ndarray | None = None,
    progress: Progress | None = None,
    cover_scale: float | None = None,
    min_residual: int = 25,
) -> Axes:
    """Smooth every segment and extract its thinned ridge set as point chains (thesis 4-5).

    Every segment is cut out with a margin of empty pixels and the cut-outs are packed side by
    side into one canvas, so hole filling, expand/shrink, the distance transform, the ridge test
    and thinning each run once over all segments (they only look a few pixels around a pixel,
    and the hole filling is told each pixel's own box).

    labels: (H, W) int segment ids, 0 = not painted; image: (H, W, 3) uint8 for the colour at
    each point (else zeros). Returns the points of every chain, chains ordered by segment.
    """
    h, w = labels.shape
    top = int(labels.max()) if labels.size else 0
    if 0 <= labels.min() and top <= 4 * labels.size:  # ids present, by counting (no sort)
        ids = np.flatnonzero(np.bincount(labels.ravel(), minlength=top + 1))
    else:
        ids = np.unique(labels)
    ids = ids[ids > 0]
    if len(ids) == 0:
        e = np.zeros(0, np.int64)
        return Axes(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 3)), e, e)
    dense = np.zeros(int(ids.max()) + 1, np.int64)
    dense[ids] = np.arange(1, len(ids) + 1)
    packed_labels = dense[np.where(labels > 0, labels, 0)]
    boxes = ndi.find_objects(packed_labels)
    src = np.array([(b[0].start, b[0].stop, b[1].start, b[1].stop) for b in boxes], np.int64)
    sizes = np.stack([src[:, 1] - src[:, 0], src[:, 3] - src[:, 2]], 1) + 2 * _PAD
    width = int(max(sizes[:, 1].max(), 2 * w))
    corners, height = _pack(sizes, width)
    canvas, owner, rgb = _axes_kernels.pack(
        packed_labels, image if image is not None else np.zeros((h, w, 3), np.uint8),
        src, corners, _PAD, height, width,
    )  # fmt: skip
    if image is None:
        rgb = None
    dest = np.concatenate([corners, corners + sizes], 1)[:, [0, 2, 1, 3]]  # row0 row1 col0 col1
    if progress:
        progress(0.15, f"smoothing {len(ids)} segments")
    mask = segmentation.expand_shrink(segmentation.fill_holes(canvas, dest), 2)
    dist = thinning.distance_transform(mask)
    if progress:
        progress(0.3, "thinning ridge sets")
    if cover_scale is not None:
        axis, _ = thinning.rosenfeld_thin(thinning.ridge_set(dist))
        axis, dist = _cover_residuals(mask, axis, dist, cover_scale, min_residual)
        pts = np.argwhere(axis)
    else:
        pts, _ = thinning.thin_points(thinning.ridge_set(dist))
    if progress:
        progress(0.45, "tracing ridge points")
    pts, chain = tokens.trace_points(pts, mask.shape[0])
    rows, cols = pts[:, 0], pts[:, 1]
    k = owner[rows, cols].astype(np.int64)
    width_px = np.maximum(2 * dist[rows, cols] - 1, 1.0).astype(np.float64)
    xy = np.stack(
        [
            cols - corners[k, 1] + src[k, 2] - _PAD + 0.5,
            rows - corners[k, 0] + src[k, 0] - _PAD + 0.5,
        ],
        1,
    ).astype(np.float64)
    if rgb is not None:
        colours = _segment_box_colours(canvas, rgb, rows, cols, width_px / 2)
        bare = np.isnan(colours[:, 0])
        if bare.any():  # rare: the segment's mean colour instead
            flat = packed_labels.ravel()
            count = np.maximum(np.bincount(flat, minlength=len(ids) + 1), 1)
            for c in range(3):
                mean = np.bincount(flat, image[..., c].ravel(), len(ids) + 1) / count
                colours[bare, c] = mean[1:][k[bare]]
    else:
        colours = np.zeros((len(rows), 3))
    # Smoothing may push an axis point just past the image edge: keep it on the canvas.
    xy[:, 0] = np.clip(xy[:, 0], 0.5, w - 0.5)
    xy[:, 1] = np.clip(xy[:, 1], 0.5, h - 0.5)
    # Renumber chains by segment (stable: chains keep their raster order inside a segment).
    n_chain = int(chain.max()) + 1 if len(chain) else 0
    chain_seg = np.zeros(n_chain, np.int64)
    chain_seg[chain] = k
    new_id = np.empty(n_chain, np.int64)
    new_id[np.lexsort((np.arange(n_chain), chain_seg))] = np.arange(n_chain)
    chain = new_id[chain]
    order = np.lexsort((np.arange(len(chain)), chain))
    seg_of_chain = np.empty(n_chain, np.int64)
    seg_of_chain[new_id] = ids[chain_seg]
    return Axes(xy[order], width_px[order], colours[order], chain[order], seg_of_chain)


def _segment_box_colours(
    inside: np.ndarray,
    rgb: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    radius: np.ndarray,
) -> np.ndarray:
    """Mean colour of the segment's own pixels in a box around each point (thesis 6.2).

    The box is the square inscribed in the point's disc (half side radius / sqrt 2); only pixels
    of the point's segment count (hole filling may have made the disc cover other segments, a
    helmet inside a dark background, say); a box with none of them gets NaN (the caller takes
    the segment's mean). inside (Hc, Wc) bool and rgb (Hc, Wc, 3) are the packed canvas;
    returns (n, 3) float64.
    """
    hc, wc = inside.shape
    half = np.floor(radius / np.sqrt(2.0)).astype(np.int64)
    r0, r1 = np.clip(rows - half, 0, hc - 1), np.clip(rows + half, 0, hc - 1) + 1
    c0, c1 = np.clip(cols - half, 0, wc - 1), np.clip(cols + half, 0, wc - 1) + 1
    # Summed directly per box (a compiled loop): the boxes cover far less than the packed
    # canvas a summed-area table would span.
    count, out = _axes_kernels.box_sums(inside, rgb, r0, r1, c0, c1)
    ok = count > 0
    out[ok] /= count[ok][:, None]
    out[~ok] = np.nan
    return out


def _cover_residuals(
    mask: np.ndarray, axis: np.ndarray, dist: np.ndarray, scale: float, min_area: int
) -> tuple[np.ndarray, np.ndarray]:
    """Add axes for the parts of each segment its brushes would miss.

    The strict ridge test keeps few branches toward a segment's corners, so brushes of radius
    ``scale`` x (distance - 0.5) along the axis leave parts of a big, irregular segment bare
    (on paper, unlike on a blurred under painting, the canvas would show). Such leftovers of at
    least ``min_area`` px get their own distance transform, ridge set and thinned axis, with
    their own distances as widths. One pass: what a second pass would find is small.
    """
    if not axis.any():
        return axis, dist
    # Union of the brush discs, by radius class: a pixel is covered when it is within r of an
    # axis point of its class, r the largest radius in the class (classes 20 % apart, so a disc
    # is at most that much over-estimated: only clearly bare parts get strokes).
    ay, ax_ = np.nonzero(axis)
    radius = scale * np.maximum(dist[ay, ax_] - 0.5, 0.5)
    edges = 0.75 * 1.2 ** np.arange(int(np.ceil(np.log(radius.max() / 0.75) / np.log(1.2))) + 1)
    cls = np.clip(np.searchsorted(edges, radius, side="right") - 1, 0, len(edges) - 1)
    # Each point's disc at its class's radius (stamped in one compiled loop).
    r_cls = np.zeros(len(edges))
    np.maximum.at(r_cls, cls, radius)
    covered = _axes_kernels.stamp_discs(mask.shape[0], mask.shape[1], ay, ax_, r_cls[cls])
    bare = mask & ~covered
    n, lab, stats, _ = cv2.connectedComponentsWithStats(bare.astype(np.uint8), connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= min_area
    big[0] = False
    if not big.any():
        return axis, dist
    rest = big[lab]
    d2 = thinning.distance_transform(rest)
    extra, _ = thinning.rosenfeld_thin(thinning.ridge_set(d2))
    extra &= ~axis
    return axis | extra, np.where(extra, d2, dist)


@dataclass
class Axes:
    """Thinned ridge points of all segments: xy (N, 2) float pixel-centre (x, y), widths (N,)
    full width px, colours (N, 3) float, chain (N,) ascending chain ids, chain_segment (C,)
    segment id per chain."""

    xy: np.ndarray
    widths: np.ndarray
    colours: np.ndarray
    chain: np.ndarray
    chain_segment: np.ndarray
