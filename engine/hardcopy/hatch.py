"""Tone for a single pen by hatching: the darker a place, the more of it the pen covers.

A pen has one colour and one width, so it shows tone only by coverage: seen from a viewing
distance (the eye blurs the hatching), a place covered a fraction ``c`` by ink of luminance
``Yk`` on paper of luminance ``Yp`` reads as ``Yp - c (Yp - Yk)``. :func:`hatch_strokes`
computes the coverage each pixel needs and draws it in levels: each level is a family of
parallel lines at its own angle, ``pitch`` apart, covering at most ``pen / pitch`` of the paper;
the levels lie over one another (cross-hatching) and together cover
``1 - prod(1 - c_k)``, so level ``k`` is asked only for the darkness the lighter levels cannot
give. Along each level's lines the pen-down cells are placed by error diffusion, so the local
coverage follows the image continuously instead of in a few steps: most of a cell's error goes
to the neighbouring line, so a line runs on while its row is dark and tone it cannot hold is
taken up by the lines beside it, which keeps lines long and pen lifts few. Runs of neighbouring
lines whose ends meet are chained into serpentine paths.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from engine.errors import InputError
from engine.hardcopy._hatch_kernels import diffuse_rows, link_runs
from engine.painting.strokes import Stroke, StrokeList

# Rec. 709 luma weights, those of skimage.color.rgb2gray
LUMA = np.array([0.2125, 0.7154, 0.0721])
DEFAULT_ANGLES = (45.0, 135.0)  # degrees from image x towards image y, one per level
DEFAULT_PITCH_FACTOR = 1.2  # line pitch over pen width: each level covers 1 / 1.2 = 83 %
CELL_FACTOR = 0.5  # cell length along a line over pen width
FORWARD = 0.2  # share of a cell's error passed along its line (the rest to the next line)
HYSTERESIS = 0.3
DOWN_WEIGHTS = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
LINK_FACTOR = 5.0  # longest link between two runs, in pen widths
MIN_RUN_FACTOR = 3.0  # shortest run of cells, in pen widths (a shorter dash is a lift for a dot)
MIN_GAP_CELLS = 2
# A round-capped run of centre length l covers w l + pi w^2 / 4; its cells cover w (l + w):
# lengthening the centre line by (1 - pi / 4) w makes the two areas equal.
CAP_LOSS = 1.0 - math.pi / 4.0


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Luma of (..., 3) RGB in 0-255 as float64 in 0..1 (skimage's ``rgb2gray`` weights)."""
    return np.asarray(rgb, np.float64) @ LUMA / 255.0


def target_coverage(image: np.ndarray, pen_color=(0, 0, 0), paper=(255, 255, 255)) -> np.ndarray:
    """(H, W) float64 in 0..1: the share of each pixel the pen must cover so that, seen
    blurred, ink of ``pen_color`` on ``paper`` has the image's luminance there."""
    yp = float(luminance(paper))
    yk = float(luminance(pen_color))
    if yp - yk < 0.02:
        raise InputError(
            f"pen colour {tuple(pen_color)} is not darker than the paper {tuple(paper)}: "
            "hatching needs ink darker than its paper"
        )
    return np.clip((yp - luminance(image)) / (yp - yk), 0.0, 1.0)


def level_fractions(coverage: np.ndarray, level_cover: np.ndarray) -> list[np.ndarray]:
    """Split a coverage map among stacked levels.

    ``level_cover`` (K,): the most each level can cover (pen / pitch). Level ``k`` covers
    ``g_k`` with ``1 - prod(1 - g_k) = coverage`` filled lightest first: each takes what is
    left, up to its maximum. Returns K maps of ``g_k / level_cover[k]`` in 0..1 (the share of
    that level's line cells to draw).
    """
    transmit = 1.0 - coverage
    left = np.ones_like(coverage)
    out = []
    for c in level_cover:
        g = np.clip(1.0 - transmit / np.maximum(left, 1e-9), 0.0, c)
        left = left * (1.0 - g)
        out.append(g / c)
    return out


def _check(image: np.ndarray, mm_per_px: float, pen_width_mm: float) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"image must be an (H, W, 3) array, got shape {np.shape(image)}")
    if image.shape[0] < 1 or image.shape[1] < 1:
        raise InputError(f"image is empty: shape {image.shape}")
    for name, v in (("mm_per_px", mm_per_px), ("pen_width_mm", pen_width_mm)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")


def _level_runs(frac: np.ndarray, angle: float, pitch: float, cell: float, w: float):
    """One level's pen-down runs: (row (N,), a (N,), b (N,)) along-line ends in px, plus the
    line frame (u (2,) along the rows, n (2,) across them, t (R,) each row's offset on n)."""
    h, wd = frac.shape
    th = math.radians(angle)
    u = np.array([math.cos(th), math.sin(th)])
    n = np.array([-math.sin(th), math.cos(th)])
    corners = np.array([[0, 0], [wd, 0], [0, h], [wd, h]], np.float64)
    s_lo, s_hi = (corners @ u).min(), (corners @ u).max()
    t_lo, t_hi = (corners @ n).min(), (corners @ n).max()
    rows = max(int(math.ceil((t_hi - t_lo) / pitch)), 1)
    cols = max(int(math.ceil((s_hi - s_lo) / cell)), 1)
    t = t_lo + (np.arange(rows) + 0.5) * pitch
    s = s_lo + (np.arange(cols) + 0.5) * cell
    x = s[None, :] * u[0] + t[:, None] * n[0]
    y = s[None, :] * u[1] + t[:, None] * n[1]
    inside = (x >= 0) & (x <= wd) & (y >= 0) & (y <= h)
    f = ndimage.map_coordinates(frac, [y - 0.5, x - 0.5], order=1, mode="nearest")
    f = np.where(inside, f, 0.0)
    min_on = max(int(math.ceil(MIN_RUN_FACTOR * w / cell - 1e-9)), int(math.ceil(w / cell)) + 1)
    on = diffuse_rows(f, inside, FORWARD, HYSTERESIS, DOWN_WEIGHTS, min_on, MIN_GAP_CELLS)
    edges = np.diff(np.pad(on, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    r0, j0 = np.nonzero(edges == 1)
    _, j1 = np.nonzero(edges == -1)
    shrink = 0.5 * w - 0.5 * CAP_LOSS * w
    a = s_lo + j0 * cell + shrink
    b = np.maximum(s_lo + j1 * cell - shrink, a)
    return r0.astype(np.int64), a, b, (u, n, t)


def _paths(row, a, b, frame, pitch: float, link: float) -> list[np.ndarray]:
    """Chain runs into (M, 2) polylines in image px."""
    if len(row) == 0:
        return []
    u, n, t = frame
    prev, flip = link_runs(row, a, b, pitch, int(link // pitch), link)
    nxt = np.full(len(row), -1, np.int64)
    linked = prev >= 0
    nxt[prev[linked]] = np.nonzero(linked)[0]
    out = []
    for head in np.nonzero(~linked)[0].tolist():
        chain = []
        i = head
        while i >= 0:
            chain.append(i)
            i = int(nxt[i])
        idx = np.asarray(chain)
        first = np.where(flip[idx], b[idx], a[idx])
        last = np.where(flip[idx], a[idx], b[idx])
        s = np.column_stack([first, last]).reshape(-1)
        tt = np.repeat(t[row[idx]], 2)
        out.append(s[:, None] * u[None, :] + tt[:, None] * n[None, :])
    return out


def hatch_strokes(
    image: np.ndarray,
    mm_per_px: float,
    pen_width_mm: float,
    pen_color=(0, 0, 0),
    paper=(255, 255, 255),
    *,
    angles: tuple[float, ...] = DEFAULT_ANGLES,
    pitch_mm: float | None = None,
) -> StrokeList:
    """Hatch an image for one pen.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB.
    mm_per_px : size of an image pixel on paper, mm.
    pen_width_mm : the width of the pen's line, mm.
    pen_color, paper : RGB 0-255 of the ink and of the paper.
    angles : one line direction per level, degrees from image x towards image y (down); the
        first level draws the light tones, each further one darkens what is still too light.
    pitch_mm : distance between neighbouring lines of a level, mm (>= the pen width); default
        ``1.2 * pen_width_mm``.

    Returns
    -------
    StrokeList on the image's W x H px canvas, background ``paper``: each stroke a polyline
    (x right, y down, px) of widths ``pen_width_mm / mm_per_px`` in ``pen_color``; its
    ``segment`` is the level's index. Level after level, paths in line order.
    """
    _check(image, mm_per_px, pen_width_mm)
    if not angles:
        raise InputError("angles must list at least one hatch direction")
    pitch_mm = DEFAULT_PITCH_FACTOR * pen_width_mm if pitch_mm is None else pitch_mm
    if not (math.isfinite(pitch_mm) and pitch_mm >= pen_width_mm):
        raise InputError(f"pitch_mm must be at least the pen width {pen_width_mm}, got {pitch_mm}")
    h, wd = image.shape[:2]
    w = pen_width_mm / mm_per_px
    pitch = pitch_mm / mm_per_px
    cell = CELL_FACTOR * w
    cover = target_coverage(image, pen_color, paper)
    if pitch > 1.5:
        cover = ndimage.gaussian_filter(cover, 0.35 * pitch, mode="nearest")
    fracs = level_fractions(cover, np.full(len(angles), pen_width_mm / pitch_mm))
    color = tuple(int(c) for c in pen_color)
    strokes = []
    for k, (angle, frac) in enumerate(zip(angles, fracs, strict=True)):
        row, a, b, frame = _level_runs(frac, float(angle), pitch, cell, w)
        for xy in _paths(row, a, b, frame, pitch, LINK_FACTOR * w):
            xy = np.clip(np.round(xy, 3), [0.0, 0.0], [float(wd), float(h)]) + 0.0
            strokes.append(Stroke.trusted(xy, np.full(len(xy), round(w, 3)), color, 0, k))
    return StrokeList(wd, h, tuple(int(c) for c in paper), tuple(strokes))
