"""Palette-constrained painting for a brush plotter: strokes in the machine's own paint colours.

A screen painting may use any RGB and sub-millimetre widths; a brush plotter has a few paint
wells, a brush whose width its Z depth sets, and a lift, a plunge and a dip in a well that cost
seconds each. :func:`palette_strokes` paints for that machine in two layers of parallel rows:

- an under-layer of the widest brush, one well colour (or bare paper) per block, chosen so that
  the layer above can reach the photo's colours over it;
- a top layer of rows one pitch apart whose marks cover a fraction of their row's band: the
  narrow mark and the under-colour beside it are mixed by the eye at a viewing distance
  (the pitch is below its blur), so each cell shows ``under + a * (paint - under)``, a colour
  between two wells. Each row's colours are chosen by dynamic programming over its cells with a
  cost for starting a new stroke (a lift and a plunge on the machine); what a row gets wrong is
  carried into the next (error diffusion across rows).

Opaque paint covers what is under it, so the under-layer is painted first (layer 0, then 1);
a mark meant to cover its whole band, and every under-layer row, overlaps its neighbour a
little, so no hairline of paper shows where the machine's width falls short. Runs of one colour
along a row become strokes whose width follows the coverage; runs whose ends meet in the next
row are joined back and forth into one stroke, up to the reload length (narrowing to the finest
mark along each turn), and a stroke takes the part of a further run that fits (it uses up its
dip). Rows are horizontal unless a direction is
asked for (:mod:`engine.hardcopy.rows_frame`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from engine.errors import InputError
from engine.hardcopy._palette_kernels import base_rows, top_rows
from engine.hardcopy.palette_marks import layer_strokes, polyline_length
from engine.hardcopy.rows_frame import RowsFrame, dominant_direction
from engine.painting.strokes import Stroke, StrokeList

#: Length of a top-layer cell along its row, mm: the step at which colour and width may change.
CELL_MM = 1.0
#: Top-layer row pitch, mm, when no drawn-length budget asks for a coarser one.
PITCH_MM = 2.0
#: Length of an under-layer cell along its row, mm, and the fine rows it is judged on.
BASE_CELL_MM = 2.0
BASE_SUBROWS = 4
#: Squared sRGB error a cell pays to start a new stroke (top layer, under-layer).
SWITCH_COST = 15000.0
BASE_SWITCH_COST = 100000.0
#: Squared sRGB error a cell pays for being painted (top layer, under-layer): painted length
#: is plot time, in drawing and in dips.
PAINT_COST = 0.0
BASE_PAINT_COST = 0.0
#: The viewer's blur, mm (the copy seen from about a metre), and how much the row pattern it
#: leaves counts against the colour error (SSIM sees a faint stripe on a flat area).
VIEW_SIGMA_MM = 1.0
STRIPE_WEIGHT = 0.0
#: Passes of 1/4-1/2-1/4 smoothing of the mark width along a run (a steadier Z).
SMOOTH_PASSES = 0
#: Squared sRGB error a painted cell pays for a colour other than the cell's above (top layer,
#: under-layer): colours that agree from row to row read as one area, not a patchwork.
VERTICAL_COST = 500.0
BASE_VERTICAL_COST = 5000.0
#: How far a top-layer mark that covers its whole band reaches into the next band, mm: the
#: G-code's tolerance on Z (the depth table turns 0.1 mm of Z into up to 0.2 mm of width) and
#: the end of a row's cells make a mark come out a little short of its band.
OVERLAP_MM = 0.3
#: Where across a top row's band (a share of its pitch from each edge) the under-colour it
#: shows is read: a band an under-layer boundary crosses shows both colours.
UNDER_EDGE = 0.15
#: Part of a row's error carried into the next row.
DIFFUSION = 0.0
#: A back-and-forth stroke narrows to the brush's narrowest mark along its turn into the next
#: row, over this length at each end of the turn, mm: at its full width the turn would paint
#: a bar across the gap between the rows at every run's end, outlining each area in its colour.
#: (Longer than the plan's shortest segment, 0.5 mm on brush-z, which would otherwise drop the
#: run's end point and taper the row's last part instead.)
TURN_TAPER_MM = 0.6
#: A top-layer mark's width step along its row of at least this, mm, is painted as a step (the
#: wide mark pulled back from the cells' boundary, the narrow one starting under its edge), not
#: a taper between the cells' centres, whose round brush would paint the narrow cell as if wide.
#: (Twice the plan's shortest segment on brush-z, so the step's points survive it.)
STEP_MM = 1.0


def palette_strokes(
    image: np.ndarray,
    mm_per_px: float,
    wells: np.ndarray,
    paper=(255, 255, 255),
    width_range_mm: tuple[float, float] = (0.5, 10.0),
    reload_length_mm: float = 250.0,
    max_drawn_mm: float | None = None,
    direction: float | None = 0.0,
    vertical_cost: float | None = None,
    pitch_mm: float | None = None,
) -> StrokeList:
    """Strokes that paint ``image`` with the colours of ``wells`` only, for a brush plotter.

    image: (H, W, 3) uint8 sRGB; mm_per_px: the canvas scale the plot will use; wells: (K, 3)
    uint8 paint colours; paper: the paper's colour (left bare, never painted); width_range_mm:
    the narrowest and widest brush mark; reload_length_mm: the longest stroke (the painted
    length a dip lasts); max_drawn_mm: a budget of total painted length (None: no budget; the
    top layer's pitch is widened until the strokes fit it, or reaches the widest brush);
    direction: the angle the rows run at, degrees counter-clockwise from the image's x axis
    (0: horizontal rows), None: along the image's dominant structure
    (:func:`engine.hardcopy.rows_frame.dominant_direction`). Horizontal is the default: as
    plotted and seen from a metre, turned rows score lower (BENCHMARKS.md, Hard copy, Brush).
    vertical_cost: what a top-layer cell pays for a colour other than the cell's above, squared
    sRGB error (None: ``VERTICAL_COST``); a higher one makes fewer, longer strokes, so fewer
    lifts and dips for the same rows. pitch_mm: the top layer's row pitch before any budget
    widens it, mm, held within ``width_range_mm`` (None: ``PITCH_MM``); finer rows take more
    painted length and plot time and leave a finer row pattern.

    Returns a StrokeList of the image's size in px, background ``paper``: strokes in painting
    order (under-layer as layer 0, top layer as layer 1, each well by well), colours exactly
    well colours, widths in px within ``width_range_mm`` at ``mm_per_px``, each no longer than
    ``reload_length_mm``. Deterministic: a pure function of its inputs.
    """
    image, wells, paper = _check(image, mm_per_px, wells, paper, width_range_mm, reload_length_mm)
    if direction is not None and not np.isfinite(direction):
        raise InputError(f"direction must be a finite angle in degrees, got {direction!r}")
    h, w = image.shape[:2]
    if pitch_mm is not None and not (np.isfinite(pitch_mm) and pitch_mm > 0):
        raise InputError(f"pitch_mm must be a positive number of mm, got {pitch_mm!r}")
    w_min, w_max = float(width_range_mm[0]), float(width_range_mm[1])
    pitch = top_pitch_mm(width_range_mm, pitch_mm)
    angle = dominant_direction(image) if direction is None else float(direction) % 180.0
    frame = RowsFrame.turn(image, angle) if angle % 180.0 != 0.0 else None
    source = image if frame is None else frame.image
    inside = None if frame is None else frame.inside
    if vertical_cost is None:
        vertical_cost = VERTICAL_COST
    elif not (np.isfinite(vertical_cost) and vertical_cost >= 0):
        raise InputError(f"vertical_cost must be finite and >= 0, got {vertical_cost!r}")
    args = (source, inside, mm_per_px, wells, paper, w_min, w_max, reload_length_mm)
    args += (float(vertical_cost),)
    strokes = _paint(pitch, *args)
    if max_drawn_mm is not None:
        drawn = _drawn_mm(strokes, mm_per_px)
        while drawn > max_drawn_mm and pitch < w_max:
            # the top layer's length goes as one over its pitch
            pitch = min(w_max, pitch * max(1.02, 1.02 * drawn / max_drawn_mm))
            strokes = _paint(pitch, *args)
            drawn = _drawn_mm(strokes, mm_per_px)
    if frame is not None:
        limit_px = reload_length_mm / mm_per_px
        strokes = [
            Stroke.make(
                _within(frame.back(s.points), limit_px), s.widths, s.colour, s.layer, s.segment
            )
            for s in strokes
        ]
    return StrokeList(w, h, tuple(int(round(c)) for c in paper), tuple(strokes))


def top_pitch_mm(width_range_mm: tuple[float, float], pitch_mm: float | None = None) -> float:
    """The top layer's row pitch, mm, that :func:`palette_strokes` starts from: ``pitch_mm``
    (None: ``PITCH_MM``) held within the brush's ``width_range_mm`` (narrowest, widest mark)."""
    w_min, w_max = float(width_range_mm[0]), float(width_range_mm[1])
    return min(max(PITCH_MM if pitch_mm is None else float(pitch_mm), w_min), w_max)


def _check(image, mm_per_px, wells, paper, width_range_mm, reload_length_mm):
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or 0 in image.shape:
        raise InputError(
            f"palette painting needs an (H, W, 3) uint8 image, got {image.shape} {image.dtype}"
        )
    if not (np.isfinite(mm_per_px) and mm_per_px > 0):
        raise InputError(f"mm_per_px must be a positive number, got {mm_per_px!r}")
    wells = np.asarray(wells)
    if wells.ndim != 2 or wells.shape[1] != 3 or len(wells) == 0:
        raise InputError(f"wells must be a (K, 3) array of colours, K >= 1, got {wells.shape}")
    lo, hi = width_range_mm
    if not (0 < lo <= hi and np.isfinite(hi)):
        raise InputError(f"width_range_mm must be 0 < narrowest <= widest, got {width_range_mm}")
    if not reload_length_mm > 0:
        raise InputError(f"reload_length_mm must be positive, got {reload_length_mm!r}")
    paper = np.asarray(paper, np.float64).reshape(3)
    return image, wells.astype(np.float64), paper


def _paint(
    pitch, image, inside, mm_per_px, wells, paper, w_min, w_max, reload_length_mm, vertical_cost
):
    """Both layers, the top one at row ``pitch`` mm, as strokes in painting order; cells whose
    centre is outside ``inside`` ((H, W) bool, or None: everywhere) are left bare."""
    h, w = image.shape[:2]
    cols = max(1, round(w * mm_per_px / CELL_MM))
    col_px = w / cols
    rows = max(1, round(h * mm_per_px / pitch))
    row_px = h / rows
    a_min = min(1.0, w_min / (row_px * mm_per_px))
    # power of the row pattern's fundamental that survives the viewer's blur, per unit contrast
    blur = math.exp(-2 * (math.pi * VIEW_SIGMA_MM / (row_px * mm_per_px)) ** 2)
    stripe = STRIPE_WEIGHT * 2 / math.pi**2 * blur**2

    # the under-layer: rows as wide as the widest brush allows, judged on a grid of
    # BASE_SUBROWS fine rows each (what the top layer will mix over them)
    # (rows an overlap narrower than the widest brush, so neighbouring rows overlap too)
    base_pitch = max(w_max - OVERLAP_MM, 0.5 * w_max)
    base_rows_n = max(1, math.ceil(h * mm_per_px / base_pitch - 1e-9))
    base_px = h / base_rows_n
    n = max(1, round(BASE_CELL_MM / (col_px * mm_per_px)))
    grid = cv2.resize(image, (cols, base_rows_n * BASE_SUBROWS), interpolation=cv2.INTER_AREA)
    base = base_rows(
        grid.astype(np.float64),
        BASE_SUBROWS,
        n,
        paper,
        wells,
        wells,
        a_min,
        BASE_SWITCH_COST,
        BASE_PAINT_COST,
        PAINT_COST,
        stripe,
        BASE_VERTICAL_COST,
    )
    if inside is not None:
        base[~_cells_inside(inside, base.shape)] = -1
    palette = np.vstack([wells, paper[None]])
    # what a top row's mark leaves showing is its band's edges: where an under-layer row's
    # boundary crosses the band, each edge shows its own under-colour, seen mixed
    under_cols = np.minimum(np.arange(cols) // n, base.shape[1] - 1)
    under = np.zeros((rows, cols, 3))
    for edge in (UNDER_EDGE, 1.0 - UNDER_EDGE):
        at = np.minimum(((np.arange(rows) + edge) * row_px / base_px).astype(int), len(base) - 1)
        under += 0.5 * palette[base][at][:, under_cols]

    target = cv2.resize(image, (cols, rows), interpolation=cv2.INTER_AREA).astype(np.float64)
    label, cover = top_rows(
        target,
        under,
        wells,
        a_min,
        stripe,
        SWITCH_COST,
        PAINT_COST,
        vertical_cost,
        DIFFUSION,
        SMOOTH_PASSES,
    )

    if inside is not None:
        outside = ~_cells_inside(inside, label.shape)
        label[outside], cover[outside] = -1, 0.0
    limit_px = reload_length_mm / mm_per_px
    w_min_px, w_max_px = w_min / mm_per_px, w_max / mm_per_px
    base_widths = np.full(base.shape, min(base_px + OVERLAP_MM / mm_per_px, w_max_px))
    strokes = layer_strokes(
        base, base_widths, base_px, n * col_px, wells, 0, limit_px, (h, w), (0.0, 0.0)
    )
    # a mark meant to cover its whole band overlaps the next by OVERLAP_MM, so no hairline of
    # what is under it shows where the machine's width falls a little short
    full = np.where(cover >= 1.0 - 1e-9, OVERLAP_MM / mm_per_px, 0.0)
    widths = np.clip(cover * row_px + full, w_min_px, w_max_px)
    turn = (w_min_px, TURN_TAPER_MM / mm_per_px)
    step = STEP_MM / mm_per_px
    strokes += layer_strokes(label, widths, row_px, col_px, wells, 1, limit_px, (h, w), turn, step)
    return strokes


def _within(points: np.ndarray, limit_px: float) -> np.ndarray:
    """``points`` (N, 2) with the last segment shortened so the polyline, once its points are
    rounded to the 1/1000 px a Stroke keeps, is no longer than ``limit_px`` (a turned row's
    rounding does not cancel along it as a horizontal one's does)."""
    rounded = np.round(points, 3)
    excess = polyline_length(rounded) - limit_px
    if excess <= 0 or len(points) < 2:
        return points
    out = points.copy()
    d = out[-1] - out[-2]
    n = float(np.hypot(*d))
    out[-1] = out[-2] + d * max(0.0, (n - excess - 0.005) / n) if n > 0 else out[-2]
    return out


def _cells_inside(inside: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(R, C) bool: the cells of an R x C grid over ``inside`` that are mostly in it."""
    share = cv2.resize(inside.astype(np.float32), shape[::-1], interpolation=cv2.INTER_AREA)
    return share >= 0.5


def _drawn_mm(strokes: list[Stroke], mm_per_px: float) -> float:
    return mm_per_px * sum(polyline_length(s.points) for s in strokes)
