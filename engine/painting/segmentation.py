"""Segments to paint (thesis chapter 4): luminance thresholds, flood fill, hole filling, smoothing.

All functions take and return numpy arrays; masks are (H, W) bool, label images (H, W) int32
with 0 meaning "no segment".
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.painting import _segmentation_kernels

# Rec. 709 weights on linear light: the thesis segments on luminance and its levels are
# perceptually spaced (geometric) in intensity, so intensity must be linear.
_LUMA = np.array([0.2126, 0.7152, 0.0722])
_C = np.arange(256) / 255.0
_LINEAR = np.where(_C <= 0.04045, _C / 12.92, ((_C + 0.055) / 1.055) ** 2.4)  # sRGB -> linear


def luminance(image: np.ndarray) -> np.ndarray:
    """Linear relative luminance in [0, 1], (H, W) float64, of an sRGB (H, W, 3) uint8 image."""
    return _LINEAR[image] @ _LUMA


def thresholds(levels: int, min_intensity: float) -> np.ndarray:
    """The thesis's grey levels: I_j = I_0 r^j with r = (1 / I_0)^(1/n) (eq. of section 4.2).

    Returns the ``levels - 1`` inner thresholds I_1 .. I_{n-1} in descending order; the bands
    are (I_{n-1}, 1], ..., (I_1, I_2] and [0, I_1]. Consecutive thresholds have a constant
    ratio, which is what makes the levels roughly perceptually uniform.
    """
    r = (1.0 / min_intensity) ** (1.0 / levels)
    j = np.arange(levels - 1, 0, -1)
    return min_intensity * r**j


def segment_luminance(
    image: np.ndarray,
    levels: int,
    min_intensity: float = 0.01,
    min_region: int = 25,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Segment by flood fill from the brightest pixels (thesis 4.2).

    The thesis pops the brightest unsegmented pixel, lowers the grey-level pointer to its band and
    flood-fills the 8-connected unsegmented pixels brighter than that level; regions under
    ``min_region`` px are recycled (left unsegmented so a later, darker region can take them).
    Done level by level this is: at each threshold, the connected components of unsegmented
    pixels above it that contain a pixel of the current band become regions. Pixels still
    unsegmented at the end (pockets smaller than ``min_region``) join the nearest region.

    image: (H, W, 3) uint8. mask: optional (H, W) bool, only these pixels are segmented.
    Returns (H, W) int32 labels 1..K in order of creation (brightest first), 0 outside ``mask``.
    """
    y = luminance(image)
    allowed = np.ones(y.shape, bool) if mask is None else mask.astype(bool)
    h, w = y.shape
    # Band of every pixel: 0 = brightest. A pixel of band k can only be taken at level k or
    # later (earlier regions hold only brighter pixels), so each level adds its band's pixels
    # to the candidates.
    band = np.searchsorted(-thresholds(levels, min_intensity), -y, side="right")
    band = np.where(allowed, band, levels).ravel()
    order = np.argsort(band.astype(np.int16), kind="stable")  # levels <= 1024: a radix sort
    starts = np.searchsorted(band[order], np.arange(levels + 1))
    # The flood fill itself: a compiled walk from each band's pixels over the candidates, so
    # each level only touches the components it can take (no labelling of the whole image).
    labels = _segmentation_kernels.flood_levels(band, starts, order, h, w, min_region)
    next_id = int(labels.max()) + 1 if labels.size else 1
    labels = labels.reshape(h, w)
    unassigned = allowed & (labels == 0)
    if unassigned.any():
        if next_id == 1:  # nothing reached min_region: the whole area is one segment
            labels[unassigned] = 1
        else:  # small pockets join the nearest region
            labels = fill_from_nearest(labels, unassigned)
    return labels


def fill_from_nearest(labels: np.ndarray, where: np.ndarray) -> np.ndarray:
    """``labels`` (H, W) int with each pixel of ``where`` (H, W) bool, pixels labelled 0, given
    the label of the nearest pixel labelled > 0 (Euclidean, between pixel centres; among
    equally near ones the lowest column, then row, as scipy's Euclidean feature transform
    picks). Returns a new array; those pixels get 0 when no pixel has a label.

    Each pixel searches square rings around itself, so this suits small pockets (the pixels
    :func:`segment_luminance` leaves unsegmented), not large areas.
    """
    out = labels.copy()
    yy, xx = np.nonzero(where)
    out[yy, xx] = _segmentation_kernels.nearest_labels(labels, yy, xx)
    return out


def fill_holes(mask: np.ndarray, boxes: np.ndarray | None = None) -> np.ndarray:
    """The thesis's hole filling (4.1) on a (H, W) bool mask; returns a new mask.

    1. A false pixel with more than five true 8-neighbours becomes true.
    2. A false pixel with true pixels somewhere above, below, left and right of it becomes true
       when every pixel of its vertical false run has true pixels to its left and right, and
       every pixel of its horizontal false run has true pixels above and below.

    boxes: optional (K, 4) int of disjoint (row0, row1, col0, col1), for masks of many segments
    packed side by side in one array: "somewhere above" then means inside the pixel's own box,
    so segments never fill each other's holes (pixels outside every box are never filled).
    Default: the whole array is one box.
    """
    m = mask.astype(bool)
    k = np.ones((3, 3), np.float32)
    k[1, 1] = 0
    count = cv2.filter2D(m.astype(np.uint8), cv2.CV_16S, k, borderType=cv2.BORDER_CONSTANT)
    m = m | (count > 5)
    h, w = m.shape
    if boxes is None:
        boxes = np.array([[0, h, 0, w]], np.int64)
    return _segmentation_kernels.fill_enclosed(m, np.ascontiguousarray(boxes, dtype=np.int64))


_K3 = np.ones((3, 3), np.uint8)


def expand_shrink(mask: np.ndarray, times: int = 2) -> np.ndarray:
    """Expand (false -> true if any 8-neighbour is true) then shrink (true -> false if any
    8-neighbour is false), ``times`` times (the thesis found two good, 4.3). Outside the array
    counts as false, so leave a border of ``times`` px around the mask."""
    u8 = mask.astype(np.uint8)
    for _ in range(times):
        u8 = cv2.dilate(u8, _K3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        u8 = cv2.erode(u8, _K3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return u8.astype(bool)
