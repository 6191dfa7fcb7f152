"""The painting pipeline: image -> segments -> ridge sets -> tokens -> strokes (thesis ch. 3).

``paint`` and ``enhance`` are pure and deterministic: the same inputs give the same StrokeList.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.errors import InputError
from engine.image import check_rgb_image
from engine.painting import economy, gaps, grouping, segmentation, tokens
from engine.painting.axes import Progress, segment_axes
from engine.painting.build import build_flat
from engine.painting.config import PaintConfig
from engine.painting.flat import Flat
from engine.painting.rendering import outlines
from engine.painting.strokes import Stroke, StrokeList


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


def _residual_labels(left: np.ndarray, labels: np.ndarray, min_area: int):
    """Pieces of segments left bare: 8-connected parts of ``left`` (H, W) bool within one
    segment of ``labels``, at least ``min_area`` px. Returns (H, W) int32 piece ids 1..R (0
    elsewhere) and (R + 1,) the segment id of each piece (index 0 unused)."""
    n, comp = cv2.connectedComponents(left.astype(np.uint8), connectivity=8)
    yy, xx = np.nonzero(left)
    key = comp[yy, xx].astype(np.int64) * (int(labels.max()) + 1) + labels[yy, xx]
    uniq, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    big = count >= min_area
    ids = np.zeros(len(uniq), np.int64)
    ids[big] = np.arange(1, int(big.sum()) + 1)
    pieces = np.zeros(labels.shape, np.int32)
    pieces[yy, xx] = ids[inv]
    parent = np.zeros(int(big.sum()) + 1, np.int64)
    parent[ids[big]] = (uniq[big] % (int(labels.max()) + 1)).astype(np.int64)
    return pieces, parent


def strokes_from_labels(
    image: np.ndarray,
    labels: np.ndarray,
    config: PaintConfig,
    layer: int = 0,
    progress: Progress | None = None,
    background: tuple[int, int, int] | None = None,
) -> list[Stroke]:
    """Paint the segments of a label image (ids > 0); strokes in painting order. With a
    ``background`` (the ground colour, painting from scratch) strokes may be pruned
    (``config.prune``)."""
    made = _strokes(image, labels, config, layer, progress)
    if config.cover_gaps:
        if progress:
            progress(0.95, "covering gaps")
        made = gaps.cover_gaps(made, labels, config.taper_off)  # in painting order
    stamped = outl = None
    if config.cover_residuals:
        # What stays bare is painted last, a touch-up over the finished layer.
        outl = outlines(made, 1.0, config.taper_off)
        stamped = economy.stamp(outl, labels.shape)
        left = (labels > 0) & (stamped[0] < 0)
        if left.any():
            pieces, parent = _residual_labels(left, labels, config.min_region)
            if len(parent) > 1:
                extra = _strokes(image, pieces, config, layer, None)
                extra.segment = parent[extra.segment]
                outl = economy.join_outlines(outl, outlines(extra, 1.0, config.taper_off))
                economy.stamp(
                    outl, labels.shape, np.arange(len(made), len(made) + len(extra)), stamped
                )
                made = made.then(extra)
    if config.colour_sampling == "visible" or (config.prune and background is not None):
        if progress:
            progress(0.97, "colouring strokes")
        made = economy.refine(
            made, image, config.taper_off,
            background if config.prune else None, config.min_gain,
            recolour=config.colour_sampling == "visible", stamped=stamped, outl=outl,
        )  # fmt: skip
    return made.to_strokes()


def _strokes(
    image: np.ndarray,
    labels: np.ndarray,
    config: PaintConfig,
    layer: int,
    progress: Progress | None,
) -> Flat:
    """Segments -> axes -> tokens -> groups -> strokes, in painting order (thesis 4-7)."""
    # The axes' own estimate of what the brushes miss (discs along the axis) is only needed
    # without the leftover pass, which looks at the strokes' real shapes instead (both give
    # the same painting for more time: BENCHMARKS.md, Painting, appendix).
    scale = None if config.cover_residuals else config.width_scale
    ax = segment_axes(labels, image, progress, cover_scale=scale, min_residual=config.min_region)
    if config.grouping == "cones":
        piece = ax.chain
    else:
        piece = _pieces(ax.chain, config.token_points)
    n_piece = int(piece.max()) + 1 if len(piece) else 0
    seg = np.zeros(n_piece, np.int64)
    seg[piece] = ax.chain_segment[ax.chain]
    if progress:
        progress(0.6, f"grouping {n_piece} tokens")
    tok = tokens.make_tokens(ax.xy, ax.widths, piece, seg, ax.colours)
    if config.grouping == "moments":
        groups = grouping.group_moments(tok, config)
    elif config.grouping == "cones":
        groups = grouping.group_cones(tok, config)
    else:
        groups = grouping.group_none(tok)
    if progress:
        progress(0.9, f"building {len(groups)} strokes")
    return build_flat(tok, groups, config, layer, labels.shape)  # in painting order


def _background(image: np.ndarray, config: PaintConfig) -> tuple[int, int, int]:
    if config.ground is not None:
        return config.ground
    # The channel sums are whole numbers, exact in float64, so this is the mean to the last bit
    # (in one SIMD pass instead of numpy's strided reduction).
    total = cv2.sumElems(np.ascontiguousarray(image))
    n = image.shape[0] * image.shape[1]
    mean = [total[0] / n, total[1] / n, total[2] / n]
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
    image = check_rgb_image(image, "painting")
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
    ground = _background(image, config)
    made = strokes_from_labels(image, labels, config, 0, progress, ground)
    if config.source == "regions":  # report the caller's own region ids
        made = [
            Stroke.make(s.points, s.widths, s.colour, s.layer, int(values[s.segment - 1]))
            for s in made
        ]
    if progress:
        progress(1.0, f"{len(made)} strokes")
    return StrokeList(w, h, ground, tuple(made))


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
    image = check_rgb_image(image, "painting")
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
