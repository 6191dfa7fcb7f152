"""The painting pipeline: image -> segments -> ridge sets -> tokens -> strokes (thesis ch. 3).

``paint`` and ``enhance`` are pure and deterministic: the same inputs give the same StrokeList.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi

from engine.errors import InputError
from engine.painting import curves, grouping, segmentation, thinning, tokens
from engine.painting.config import PaintConfig
from engine.painting.strokes import Stroke, StrokeList

Progress = Callable[[float, str], None]
_PAD = 3  # room for expand/shrink twice and a background ring for the distance transform


def _check_image(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        shape = getattr(image, "shape", None)
        raise InputError(f"image must be an (H, W, 3) array, got shape {shape}")
    if image.dtype != np.uint8:
        raise InputError(f"image must be uint8, got {image.dtype}")
    if min(image.shape[:2]) < 2:
        raise InputError(f"image must be at least 2x2 px, got {image.shape[1]}x{image.shape[0]}")
    return image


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
    canvas = np.zeros((height, width), bool)
    owner = np.zeros((height, width), np.int32)
    rgb = np.zeros((height, width, 3), np.uint8) if image is not None else None
    for k in range(len(ids)):
        y, x = corners[k]
        r0, r1, c0, c1 = src[k]
        hh, ww = sizes[k]
        inside = packed_labels[r0:r1, c0:c1] == k + 1
        canvas[y + _PAD : y + hh - _PAD, x + _PAD : x + ww - _PAD] = inside
        owner[y : y + hh, x : x + ww] = k
        if rgb is not None:
            rgb[y + _PAD : y + hh - _PAD, x + _PAD : x + ww - _PAD][inside] = image[r0:r1, c0:c1][
                inside
            ]
    dest = np.concatenate([corners, corners + sizes], 1)[:, [0, 2, 1, 3]]  # row0 row1 col0 col1
    if progress:
        progress(0.15, f"smoothing {len(ids)} segments")
    mask = segmentation.expand_shrink(segmentation.fill_holes(canvas, owner, dest), 2)
    dist = thinning.distance_transform(mask)
    if progress:
        progress(0.3, "thinning ridge sets")
    axis, _ = thinning.thin(thinning.ridge_set(dist))
    if cover_scale is not None:
        axis, dist = _cover_residuals(mask, axis, dist, cover_scale, min_residual)
    if progress:
        progress(0.45, "tracing ridge points")
    pts, chain = tokens.trace_chains(axis)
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
        seg_mean = (
            np.stack(
                [
                    np.bincount(packed_labels.ravel(), image[..., c].ravel(), len(ids) + 1)
                    for c in range(3)
                ],
                1,
            )[1:]
            / np.maximum(np.bincount(packed_labels.ravel(), minlength=len(ids) + 1)[1:], 1)[:, None]
        )
        colors = _segment_box_colors(canvas, rgb, rows, cols, width_px / 2, seg_mean[k])
    else:
        colors = np.zeros((len(rows), 3))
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
    return Axes(xy[order], width_px[order], colors[order], chain[order], seg_of_chain)


def _segment_box_colors(
    inside: np.ndarray,
    rgb: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    radius: np.ndarray,
    fallback: np.ndarray,
) -> np.ndarray:
    """Mean colour of the segment's own pixels in a box around each point (thesis 6.2).

    The box is the square inscribed in the point's disc (half side radius / sqrt 2); only pixels
    of the point's segment count (hole filling may have made the disc cover other segments, a
    helmet inside a dark background, say), and a box with none of them takes the segment's mean.
    inside (Hc, Wc) bool and rgb (Hc, Wc, 3) are the packed canvas; returns (n, 3) float64.
    """
    hc, wc = inside.shape
    half = np.floor(radius / np.sqrt(2.0)).astype(np.int64)
    r0, r1 = np.clip(rows - half, 0, hc - 1), np.clip(rows + half, 0, hc - 1) + 1
    c0, c1 = np.clip(cols - half, 0, wc - 1), np.clip(cols + half, 0, wc - 1) + 1

    def box_sum(a: np.ndarray) -> np.ndarray:
        sat = np.zeros((hc + 1, wc + 1), np.float64)
        sat[1:, 1:] = a.cumsum(0, dtype=np.float64).cumsum(1)
        return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]

    count = box_sum(inside)
    out = np.stack([box_sum(rgb[..., c]) for c in range(3)], 1)
    ok = count > 0
    out[ok] /= count[ok][:, None]
    out[~ok] = fallback[~ok]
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
    covered = np.zeros(mask.shape, bool)
    for c in np.unique(cls):
        pts = np.ones(mask.shape, np.uint8)
        pts[ay[cls == c], ax_[cls == c]] = 0
        covered |= cv2.distanceTransform(pts, cv2.DIST_L2, 5) <= radius[cls == c].max()
    bare = mask & ~covered
    n, lab, stats, _ = cv2.connectedComponentsWithStats(bare.astype(np.uint8), connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= min_area
    big[0] = False
    if not big.any():
        return axis, dist
    rest = big[lab]
    d2 = thinning.distance_transform(rest)
    extra, _ = thinning.thin(thinning.ridge_set(d2))
    extra &= ~axis
    return axis | extra, np.where(extra, d2, dist)


@dataclass
class Axes:
    """Thinned ridge points of all segments: xy (N, 2) float pixel-centre (x, y), widths (N,)
    full width px, colors (N, 3) float, chain (N,) ascending chain ids, chain_segment (C,)
    segment id per chain."""

    xy: np.ndarray
    widths: np.ndarray
    colors: np.ndarray
    chain: np.ndarray
    chain_segment: np.ndarray


def _pieces(chain: np.ndarray, n: int) -> np.ndarray:
    """Cut chains into near-equal pieces of at most n points (a token per piece: a long curved
    chain would otherwise collapse to one centroid). chain: (N,) ascending ids; returns (N,)
    ascending piece ids."""
    if len(chain) == 0:
        return chain.copy()
    counts = np.bincount(chain)
    offs = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(len(chain)) - offs[chain]
    k = np.maximum(1, -(-counts // n))
    local = rank * k[chain] // counts[chain]
    base = np.concatenate([[0], np.cumsum(k)[:-1]])
    return base[chain] + local


def strokes_from_labels(
    image: np.ndarray,
    labels: np.ndarray,
    config: PaintConfig,
    layer: int = 0,
    progress: Progress | None = None,
) -> list[Stroke]:
    """Paint the segments of a label image (ids > 0); strokes in painting order."""
    ax = segment_axes(
        labels, image, progress, cover_scale=config.width_scale, min_residual=config.min_region
    )
    if config.grouping == "cones":
        piece = ax.chain
    else:
        piece = _pieces(ax.chain, config.token_points)
    n_piece = int(piece.max()) + 1 if len(piece) else 0
    seg = np.zeros(n_piece, np.int64)
    seg[piece] = ax.chain_segment[ax.chain]
    if progress:
        progress(0.6, f"grouping {n_piece} tokens")
    tok = tokens.make_tokens(ax.xy, ax.widths, piece, seg, ax.colors)
    if config.grouping == "moments":
        groups = grouping.group_moments(tok, config)
    elif config.grouping == "cones":
        groups = grouping.group_cones(tok, config)
    else:
        groups = grouping.group_none(tok)
    if progress:
        progress(0.9, f"building {len(groups)} strokes")
    made = _build_all(tok, groups, config, layer)
    # Painting order: broad strokes first, details over them (block in, then refine); ties
    # broken by segment and position so the order is total and deterministic.
    made.sort(key=lambda s: (-round(float(s.widths.max()), 1), s.segment, *s.points[0].tolist()))
    return made


def _build_all(
    tok: tokens.Tokens, groups: list[grouping.Stroke], cfg: PaintConfig, layer: int
) -> list[Stroke]:
    """Centre lines, widths and colours of all grouped strokes, computed on flat arrays.

    Moment strokes (thesis 7.1): token centroids are the control polygon of a B-spline, token
    widths its width coefficients, and the polygon is extended at both ends; a stroke of one
    token spans that token's major axis. Cone strokes (and ungrouped ones) use the ridge points
    directly. A stroke of a lone orphan point is a dab as long as it is wide.
    """
    n = len(groups)
    if n == 0:
        return []
    sizes = np.array([len(g) for g in groups], np.int64)
    flat = np.array([t for g in groups for t, _ in g], np.int64)
    rev = np.array([r for g in groups for _, r in g], bool)
    g_off, gid, _ = curves.ragged(sizes)
    wts = tok.weight[flat]
    color = np.stack([np.bincount(gid, wts * tok.color[flat, c], n) for c in range(3)], 1)
    color /= np.bincount(gid, wts, n)[:, None]
    first_tok = flat[g_off[:-1]]
    segment = tok.segment[first_tok]
    dab = (sizes == 1) & tok.orphan[first_tok]
    parts = []  # (stroke indices, points, widths, offsets)
    if cfg.grouping == "moments":
        spl = np.flatnonzero(~dab)
        parts.append((spl, *_moment_curves(tok, flat, g_off, sizes, spl, cfg)))
    else:
        counts = np.array([len(p) for p in tok.points], np.int64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        all_xy = np.concatenate(tok.points)
        all_w = np.concatenate(tok.point_widths)
        _, tid, j = curves.ragged(counts[flat])
        t = flat[tid]
        src = np.where(rev[tid], starts[t] + counts[t] - 1 - j, starts[t] + j)
        per = np.bincount(gid[tid], minlength=n)
        dab |= per == 1
        keep = ~dab
        sel = np.repeat(keep, per)
        off = np.concatenate([[0], np.cumsum(per[keep])])
        parts.append((np.flatnonzero(keep), all_xy[src][sel], all_w[src][sel], off))
    d = np.flatnonzero(dab)
    if len(d):
        c, w = tok.pos[first_tok[d]], tok.width[first_tok[d]]
        half = np.stack([w / 2, np.zeros_like(w)], 1)
        pts = np.stack([c - half, c + half], 1).reshape(-1, 2)
        parts.append((d, pts, np.repeat(w, 2), np.arange(0, 2 * len(d) + 1, 2)))
    out: list[Stroke | None] = [None] * n
    for which, pts, wid, off in parts:
        if len(which) == 0:
            continue
        pts, wid = curves.widest_first_all(pts, wid * cfg.width_scale, off)
        pts = np.round(pts, 3) + 0.0
        wid = np.round(wid, 3) + 0.0
        rgb = np.clip(np.round(color[which]), 0, 255).astype(int).tolist()
        for k, s in enumerate(which.tolist()):
            lo, hi = off[k], off[k + 1]
            out[s] = Stroke.trusted(pts[lo:hi], wid[lo:hi], tuple(rgb[k]), layer, int(segment[s]))
    return [s for s in out if s is not None]


def _moment_curves(tok, flat, g_off, sizes, which, cfg):
    """Control polygons of the moment strokes ``which`` (indices of groups), extended at both
    ends and sampled as B-splines. Returns points, widths, offsets in the order of ``which``."""
    sz = sizes[which]
    first = g_off[which]
    single = sz == 1
    # Control points per stroke: one token -> 5 (its major axis, extended); k tokens -> k + 2.
    n_ctrl = np.where(single, 5, sz + 2)
    _, cid, cj = curves.ragged(n_ctrl)
    # Multi-token strokes: centroids, with the extension points added after.
    inner = np.clip(cj - 1, 0, sz[cid] - 1)
    t = flat[first[cid] + inner]
    ctrl = tok.pos[t].copy()
    cw = tok.width[t].copy()
    t0 = flat[first]
    t1 = flat[first + sz - 1]
    t0b = flat[first + np.minimum(1, sz - 1)]
    t1b = flat[first + np.maximum(sz - 2, 0)]
    # Extension (thesis 7.1): direction of the end pair, out past the end token's reach plus
    # half its width (a ridge ends about half a width from the segment's end).
    d0 = tok.pos[t0] - tok.pos[t0b]
    d1 = tok.pos[t1] - tok.pos[t1b]
    d0 = np.where(single[:, None], -tok.axis[t0], d0)
    d1 = np.where(single[:, None], tok.axis[t1], d1)
    d0 /= np.maximum(np.hypot(d0[:, 0], d0[:, 1]), 1e-9)[:, None]
    d1 /= np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-9)[:, None]
    head = tok.pos[t0] + d0 * (tok.length[t0] / 2 + tok.width[t0] / 2)[:, None]
    tail = tok.pos[t1] + d1 * (tok.length[t1] / 2 + tok.width[t1] / 2)[:, None]
    is_head = cj == 0
    is_tail = cj == n_ctrl[cid] - 1
    ctrl[is_head] = head[cid[is_head]]
    ctrl[is_tail] = tail[cid[is_tail]]
    # One-token strokes: head, -L/2, centre, +L/2, tail along the major axis.
    s1 = single[cid] & ~is_head & ~is_tail
    frac = (cj[s1] - 2) / 2.0  # -0.5, 0, 0.5
    tt = t[s1]
    ctrl[s1] = tok.pos[tt] + tok.axis[tt] * (tok.length[tt] * frac)[:, None]
    return curves.bspline_strokes(ctrl, cw, n_ctrl, cfg.sample_step)


def _background(image: np.ndarray, config: PaintConfig) -> tuple[int, int, int]:
    if config.ground is not None:
        return config.ground
    mean = image.reshape(-1, 3).mean(0)
    return (int(round(mean[0])), int(round(mean[1])), int(round(mean[2])))


def paint(
    image: np.ndarray,
    config: PaintConfig,
    region_labels: np.ndarray | None = None,
    *,
    progress: Progress | None = None,
) -> StrokeList:
    """Paint an image: (H, W, 3) uint8 -> StrokeList (thesis chapters 3-6).

    With ``config.source == "luminance"`` the segments are the thesis's grey-level flood fill;
    with ``"regions"`` they are ``region_labels`` ((H, W) int, every distinct value a segment,
    e.g. the regions of the current contour graph). The ground colour is ``config.ground`` or the
    image's mean colour. ``progress(fraction, message)`` is called now and then.
    """
    image = _check_image(image)
    h, w = image.shape[:2]
    if config.source == "regions":
        if region_labels is None:
            raise InputError("source 'regions' needs region labels (the contour graph's regions)")
        labels, values = _check_labels(region_labels, (h, w))
    else:
        if progress:
            progress(0.0, f"segmenting at {config.levels} levels")
        labels = segmentation.segment_luminance(
            image, config.levels, config.min_intensity, config.min_region
        )
    made = strokes_from_labels(image, labels, config, 0, progress)
    if config.source == "regions":  # report the caller's own region ids
        made = [
            Stroke.make(s.points, s.widths, s.color, s.layer, int(values[s.segment - 1]))
            for s in made
        ]
    if progress:
        progress(1.0, f"{len(made)} strokes")
    return StrokeList(w, h, _background(image, config), tuple(made))


def _check_labels(
    region_labels: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    lab = np.asarray(region_labels)
    if lab.shape != shape:
        raise InputError(f"region labels must have shape {shape}, got {lab.shape}")
    if not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"region labels must be integers, got {lab.dtype}")
    # Renumber 1..K by value so any integer labelling (including 0 and negatives) works.
    # The sorted distinct values map back to the caller's ids.
    values, inverse = np.unique(lab, return_inverse=True)
    return inverse.reshape(shape).astype(np.int32) + 1, values


def enhance(
    image: np.ndarray,
    strokes: StrokeList,
    mask: np.ndarray,
    levels: int,
    config: PaintConfig,
) -> StrokeList:
    """User-directed enhancement (thesis 7.5): re-segment the masked area with ``levels`` grey
    levels and paint it over the existing strokes, on the next layer.

    mask: (H, W) bool. Returns a new StrokeList: the old strokes, then the new ones. New
    segment ids follow the largest id already used, so ids stay unique.
    """
    image = _check_image(image)
    h, w = image.shape[:2]
    mask = np.asarray(mask)
    if mask.shape != (h, w):
        raise InputError(f"enhancement mask must have shape {(h, w)}, got {mask.shape}")
    if strokes.width != w or strokes.height != h:
        raise InputError(
            f"strokes are for a {strokes.width}x{strokes.height} canvas, image is {w}x{h}"
        )
    cfg = config.replace(levels=levels)
    mask = mask.astype(bool)
    if not mask.any():
        return strokes
    labels = segmentation.segment_luminance(
        image, cfg.levels, cfg.min_intensity, cfg.min_region, mask=mask
    )
    layer = max((s.layer for s in strokes), default=-1) + 1
    offset = max((s.segment for s in strokes), default=0)
    labels = np.where(labels > 0, labels + offset, 0).astype(np.int32)
    made = strokes_from_labels(image, labels, cfg, layer)
    return StrokeList(w, h, strokes.background, strokes.strokes + tuple(made))
