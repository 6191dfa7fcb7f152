"""Texture blobs: small flat shapes stacked over a drawing's fills where the photo departs
from them.

A drawing's regions are unions of the Base's leaves, so texture finer than a leaf (gravel, the
grain of stone, foliage) is drawn as the leaf's mean and reads as flat. :func:`texture_blobs`
finds the connected patches where the photo is lighter or darker than the fills by more than
:data:`THRESHOLD` levels (the luma of the difference, smoothed over :data:`SIGMA` px so a
patch is a shape, not single noisy pixels), and keeps the ``count`` whose own mean colour
removes the most squared error: the path budget goes where the drawing is furthest from the
photo. :func:`blob_paths` writes them as polygon paths drawn on top of the fills, as a
tracer stacks its shapes.

The fills are modelled exactly as SVG paints them (:func:`fill_raster`): a region's mean
colour, or its linear gradient's colour ramp held at its ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit
from scipy import ndimage as ndi

from engine.gradients import (
    COMPACT_MIN_GAIN,
    COMPACT_MIN_SHARE,
    LinearFills,
    fit_linear_fills,
    gradient_defs,
    offset_along,
)

THRESHOLD = 4.0  # levels of luma the photo must differ from the fills by, after smoothing
SIGMA = 0.5  # px: Gaussian smoothing of that difference before thresholding
MIN_PIXELS = 8  # a blob smaller than this is left out (noise, not texture)
TOLERANCE = 0.35  # px: how far a blob's polygon may stray from its pixel outline
BLOB_GRADIENT_RULE = (COMPACT_MIN_GAIN, COMPACT_MIN_SHARE)
_EIGHT = np.ones((3, 3), bool)  # blobs are 8-connected, so two of a kind never meet


@dataclass(frozen=True)
class TextureBlobs:
    """Blobs to draw over the fills, in drawing order.

    Attributes
    ----------
    labels : (H, W) int32, 0 where no blob, k + 1 on blob k.
    colours : (B, 3) uint8 each blob's mean colour of the photo.
    darker : (B,) bool, the photo is darker than the fills there (else lighter). Blobs of one
        kind never share a pixel edge; a lighter and a darker one may.
    """

    labels: np.ndarray
    colours: np.ndarray
    darker: np.ndarray

    @property
    def n_blobs(self) -> int:
        return int(self.colours.shape[0])


def fill_raster(labels: np.ndarray, colours: np.ndarray, fills: LinearFills | None) -> np.ndarray:
    """(H, W, 3) float64: the colour every pixel gets from the fills of regions ``labels``
    (H, W) int 0..R-1, ``colours`` (R, 3) their flat colours, ``fills`` the regions drawn with
    a linear gradient instead (evaluated at pixel centres, linear between its evenly spaced
    stops, as many as each has, held at the gradient's ends)."""
    n = colours.shape[0]
    if fills is None:
        paint = np.full(n, -1, np.int64)
        ends = np.zeros((1, 4))
        stops = np.zeros((1, 2, 3))
        last = np.ones(1, np.int64)
    else:
        paint = fills.paint_index(n)
        ends = np.c_[fills.start, fills.end].astype(np.float64).reshape(-1, 4)
        stops = fills.stop_rgb().astype(np.float64)
        last = fills.stop_counts - 1
    return _fill_raster(
        np.ascontiguousarray(labels, dtype=np.int64),
        np.asarray(colours, dtype=np.float64),
        paint,
        ends,
        np.ascontiguousarray(stops),
        np.ascontiguousarray(last),
    )


@njit(cache=True)
def _fill_raster(labels, colours, paint, ends, stops, last):  # pragma: no cover - compiled
    # gradient k has last[k] + 1 stops, evenly spaced from its start to its end
    h, w = labels.shape
    out = np.empty((h, w, 3))
    for i in range(h):
        for j in range(w):
            r = labels[i, j]
            k = paint[r]
            if k < 0:
                for c in range(3):
                    out[i, j, c] = colours[r, c]
                continue
            u = offset_along(ends, k, j + 0.5, i + 0.5) * last[k]
            a = min(int(u), last[k] - 1)
            f = u - a
            for c in range(3):
                out[i, j, c] = stops[k, a, c] + (stops[k, a + 1, c] - stops[k, a, c]) * f
    return out


def _smoothed(luma: np.ndarray, sigma: float) -> np.ndarray:
    """``luma`` (H, W) float64 blurred by a Gaussian of ``sigma`` px: scipy.ndimage's kernel
    (truncated at 4 sigma, mirrored at the border), applied by OpenCV, which is faster."""
    radius = int(4.0 * sigma + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 / (sigma * sigma) * x * x)
    kernel /= kernel.sum()
    return cv2.sepFilter2D(luma, -1, kernel, kernel, borderType=cv2.BORDER_REFLECT)


@njit(cache=True)
def _blob_sums(lab, n, image, drawn):  # pragma: no cover - compiled
    # per component 1..n of lab: pixels, Σ colour (3), squared error of ``drawn`` and Σc²
    # (channels summed), added in raster order
    cnt = np.zeros(n + 1)
    sums = np.zeros((n + 1, 3))
    before = np.zeros(n + 1)
    sq = np.zeros(n + 1)
    h, w = lab.shape
    for i in range(h):
        for j in range(w):
            k = lab[i, j]
            if k == 0:
                continue
            p0, p1, p2 = float(image[i, j, 0]), float(image[i, j, 1]), float(image[i, j, 2])
            d0, d1, d2 = p0 - drawn[i, j, 0], p1 - drawn[i, j, 1], p2 - drawn[i, j, 2]
            cnt[k] += 1.0
            sums[k, 0] += p0
            sums[k, 1] += p1
            sums[k, 2] += p2
            before[k] += d0 * d0 + d1 * d1 + d2 * d2
            sq[k] += p0 * p0 + p1 * p1 + p2 * p2
    return cnt[1:], sums[1:], before[1:], sq[1:]


def texture_blobs(
    image: np.ndarray,
    drawn: np.ndarray,
    count: int,
    threshold: float = THRESHOLD,
    sigma: float = SIGMA,
    min_pixels: int = MIN_PIXELS,
) -> TextureBlobs:
    """At most ``count`` blobs that bring ``drawn`` (H, W, 3) float closest to ``image``
    (H, W, 3) uint8 RGB, best first (see the module docstring)."""
    h, w = image.shape[:2]
    image = np.ascontiguousarray(image, dtype=np.uint8)
    drawn = np.ascontiguousarray(drawn, dtype=np.float64)
    luma = (image - drawn) @ np.array([0.299, 0.587, 0.114])
    if sigma > 0:
        luma = _smoothed(luma, sigma)
    labels = np.zeros((h, w), np.int32)
    gains, means, picks = [], [], []
    for sign in (1.0, -1.0):
        lab, n = ndi.label(sign * luma > threshold, structure=_EIGHT)
        cnt, sums, before, sq = _blob_sums(lab, n, image, drawn)
        # squared error the drawing has on the blob, less the blob's own mean colour's
        after = sq - (sums * sums).sum(1) / np.maximum(cnt, 1)
        ok = cnt >= min_pixels
        gains.append((before - after)[ok])
        means.append(sums[ok] / cnt[ok, None])
        picks.append((lab, np.flatnonzero(ok) + 1))
    gain = np.concatenate(gains)
    order = np.argsort(-gain, kind="stable")[: max(int(count), 0)]
    order = order[gain[order] > 0]
    n_pos = gains[0].shape[0]
    darker = order >= n_pos
    for kind, (lab, ids) in enumerate(picks):
        mine = np.flatnonzero(darker == bool(kind))
        rank = np.zeros(int(lab.max()) + 1, np.int32)
        rank[ids[order[mine] - kind * n_pos]] = mine + 1
        hit = rank[lab]
        labels = np.where(hit > 0, hit, labels)
    mean = np.concatenate(means)[order]
    colours = np.clip(np.rint(mean), 0, 255).astype(np.uint8).reshape(-1, 3)
    return TextureBlobs(labels=labels, colours=colours, darker=darker)


def blob_paths(
    blobs: TextureBlobs,
    units_per_px: int,
    tolerance: float = TOLERANCE,
    fills: LinearFills | None = None,
) -> str:
    """One ``<path>`` per blob, in the blobs' order: drawn over the fills.

    Each blob's outline and holes run through the centres of its boundary pixels (OpenCV's
    border following), filled even-odd and stroked 1 px wide in the same colour, so the
    drawn shape reaches the pixel edges: half a pixel either side of those centres.
    Coordinates in 1 / ``units_per_px`` px; pixel (i, j)'s centre is (j + 0.5, i + 0.5) px.
    ``fills``: blobs (region k + 1 for blob k) painted with a linear gradient of their own,
    written as ``<defs>`` ids ``t<n>`` before them.
    """
    if blobs.n_blobs == 0:
        return ""
    kind = np.r_[False, blobs.darker][blobs.labels]
    rings: list[list[str]] = [[] for _ in range(blobs.n_blobs)]
    for darker in (False, True):
        # one kind at a time: blobs of a kind never touch (not even at a corner), so every
        # border is one blob's, and its pixels are that blob's
        mask = ((blobs.labels > 0) & (kind == darker)).astype(np.uint8)
        borders, _ = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
        for ring in borders:
            x, y = ring[0, 0]
            rings[blobs.labels[y, x] - 1].append(_ring_d(ring, units_per_px, tolerance))
    paint = (
        np.full(blobs.n_blobs + 1, -1) if fills is None else fills.paint_index(blobs.n_blobs + 1)
    )
    out = [] if fills is None else [gradient_defs(fills, units_per_px, "t")]
    out.append(f'<g fill-rule="evenodd" stroke-width="{units_per_px}">\n')
    for k, parts in enumerate(rings):
        if parts:
            c = (
                f"url(#t{paint[k + 1]})"
                if paint[k + 1] >= 0
                else f"#{bytes(blobs.colours[k]).hex()}"
            )
            out.append(f'<path d="{"".join(parts)}" fill="{c}" stroke="{c}"/>\n')
    out.append("</g>\n")
    return "".join(out)


def _ring_d(ring: np.ndarray, units_per_px: int, tolerance: float) -> str:
    """A closed subpath through a border's pixel centres (``ring`` (n, 1, 2) int32 x, y)."""
    if ring.shape[0] > 2:
        ring = cv2.approxPolyDP(ring, tolerance, True)
    pts = ((ring.reshape(-1, 2).astype(np.int64) * 2 + 1) * (units_per_px // 2)).tolist()
    return f"M{pts[0][0]} {pts[0][1]}" + "".join(f"L{x} {y}" for x, y in pts[1:]) + "Z"


def texture_overlay(
    image: np.ndarray,
    labels: np.ndarray,
    colours: np.ndarray,
    fills: LinearFills | None,
    count: int,
    units_per_px: int,
    threshold: float = THRESHOLD,
    min_pixels: int = MIN_PIXELS,
) -> str:
    """The SVG of at most ``count`` texture blobs over the fills of regions ``labels`` (H, W)
    with flat ``colours`` (R, 3) and gradient ``fills`` (:func:`fill_raster`) of ``image``
    (``threshold``, ``min_pixels`` as :func:`texture_blobs`)."""
    if count <= 0:
        return ""
    drawn = fill_raster(labels, colours, fills)
    blobs = texture_blobs(image, drawn, count, threshold, min_pixels=min_pixels)
    shading = None
    if fills is not None and blobs.n_blobs:
        # a blob shaded like a region, by the compact drawing's gradient rule
        shading = fit_linear_fills(image, blobs.labels, blobs.n_blobs + 1, *BLOB_GRADIENT_RULE)
        shading = _without_background(shading)
    return blob_paths(blobs, units_per_px, fills=shading)


def _without_background(fills: LinearFills) -> LinearFills:
    """``fills`` less region 0 (the pixels under no blob)."""
    return fills.subset(fills.region > 0)
