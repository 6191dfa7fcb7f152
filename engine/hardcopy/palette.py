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
#: Largest sideways step, in row pitches, of a back-and-forth stroke turning into the next row.
TURN_PITCHES = 3.0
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
#: A run that does not fit a stroke whole gives it the part that does only when both parts are at
#: least this share of the reload length (each part is a lift and a plunge on the machine).
FILL_SHARE = 0.05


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
    strokes = _layer_strokes(
        base, base_widths, base_px, n * col_px, wells, 0, limit_px, (h, w), (0.0, 0.0)
    )
    # a mark meant to cover its whole band overlaps the next by OVERLAP_MM, so no hairline of
    # what is under it shows where the machine's width falls a little short
    full = np.where(cover >= 1.0 - 1e-9, OVERLAP_MM / mm_per_px, 0.0)
    widths = np.clip(cover * row_px + full, w_min_px, w_max_px)
    turn = (w_min_px, TURN_TAPER_MM / mm_per_px)
    step = STEP_MM / mm_per_px
    strokes += _layer_strokes(label, widths, row_px, col_px, wells, 1, limit_px, (h, w), turn, step)
    return strokes


def _within(points: np.ndarray, limit_px: float) -> np.ndarray:
    """``points`` (N, 2) with the last segment shortened so the polyline, once its points are
    rounded to the 1/1000 px a Stroke keeps, is no longer than ``limit_px`` (a turned row's
    rounding does not cancel along it as a horizontal one's does)."""
    rounded = np.round(points, 3)
    excess = _length(rounded) - limit_px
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


def _layer_strokes(
    label, widths, row_px, col_px, wells, layer, limit_px, size, turn, step_px=float("inf")
):
    """Strokes of one layer: its runs joined back and forth, well by well.

    label: (R, C) int (-1 bare, else well index); widths: (R, C) mark width px; row_px,
    col_px: the grid's pitch across and along rows; turn: (width, taper) px of the turns
    between rows (:func:`_chains`); step_px: the least width step along a run shaped as a
    step (:func:`_run_profile`).
    """
    h, w = size
    runs = _row_runs(label, widths, row_px, col_px, limit_px, w, step_px)
    strokes = []
    for k in range(len(wells)):
        colour = tuple(int(v) for v in wells[k])
        for pts, wid in _chains(runs.get(k, {}), row_px * TURN_PITCHES, limit_px, turn):
            pts[:, 1] = np.minimum(pts[:, 1], h)
            strokes.append(Stroke.make(pts, wid, colour, layer=layer, segment=k))
    return strokes


def _row_runs(label, widths, row_px, col_px, limit_px, w, step_px=float("inf")):
    """Runs of one colour along each row, cut to ``limit_px``: {well: {row: [(pts, wid)]}}.

    A round brush paints past the centre of its last point by its radius, so the ends of a run,
    and the wide side of each width step of at least ``step_px`` along it, are shaped so that
    the paint its round edge puts past a cell boundary equals what it leaves bare before it
    (:func:`_edge_pull`): the area of each cell's mark is what its coverage asks for.
    """
    rows, cols = label.shape
    xs = np.minimum((np.arange(cols) + 0.5) * col_px, w)
    max_cells = max(1, int(limit_px / col_px))
    out: dict[int, dict[int, list]] = {}
    for i in range(rows):
        y = (i + 0.5) * row_px
        lab = label[i]
        cut = np.flatnonzero(np.diff(lab)) + 1
        for a, b in zip(np.r_[0, cut].tolist(), np.r_[cut, cols].tolist(), strict=True):
            k = int(lab[a])
            if k < 0:
                continue
            for c0 in range(a, b, max_cells):
                c1 = min(b, c0 + max_cells)
                # a cut for the reload length is no end: the next piece goes on from there
                x, wd = _run_profile(xs[c0:c1], widths[i, c0:c1], col_px, c0 == a, c1 == b, step_px)
                pts = np.column_stack([x, np.full(len(x), y)])
                out.setdefault(k, {}).setdefault(i, []).append((pts, wd))
    return out


def _edge_pull(r_wide: float, r_narrow: float) -> float:
    """How far short of a cell boundary a round brush of radius ``r_wide`` stops (its centre)
    where the mark narrows to radius ``r_narrow`` there (0: the run ends): its round edge then
    paints past the boundary as much as it leaves bare before it. For a run's end, pi/4 of
    the radius."""
    if r_wide <= r_narrow:
        return 0.0
    u = math.sqrt(r_wide * r_wide - r_narrow * r_narrow)  # where the edge meets r_narrow
    area = (u * r_narrow + r_wide * r_wide * math.asin(u / r_wide)) / 2
    return (area - r_narrow * u) / (r_wide - r_narrow)


def _run_profile(x, wd, col_px, starts, stops, step_px):
    """Points along a run (their x, px) and the mark's widths there, from its cells' centres
    ``x`` (n,) and widths ``wd`` (n,) px. Ends that are the run's own (``starts``, ``stops``)
    are pulled in by :func:`_edge_pull`; a width step of ``step_px`` or more between two cells
    becomes the wide mark pulled back from their boundary and the narrow one starting where
    the wide brush's edge hides it (its centre the radii's difference on), not a taper. A run
    too short for its ends is one touch of the brush, of the area its cells ask for."""
    px, pw = [], []
    n = len(x)
    half = col_px / 2
    for j in range(n):
        xj, wj = float(x[j]), float(wd[j])
        left = j > 0 and wj - wd[j - 1] >= step_px
        right = j + 1 < n and wj - wd[j + 1] >= step_px
        lo = xj - half + _edge_pull(wj / 2, wd[j - 1] / 2) if left else xj
        hi = xj + half - _edge_pull(wj / 2, wd[j + 1] / 2) if right else max(xj, lo)
        lo = min(lo, hi) if not left else lo
        if lo > hi:  # the cell is too short for its steps: its width held at its centre
            left = right = False
            lo = hi = xj
        if left:  # the narrow mark starts where the wide brush's edge hides it
            px.append(lo - (wj - wd[j - 1]) / 2)
            pw.append(float(wd[j - 1]))
        held = sorted({lo, hi, xj} if lo < xj < hi else {lo, hi})
        px += held
        pw += [wj] * len(held)
        if right:
            px.append(hi + (wj - wd[j + 1]) / 2)
            pw.append(float(wd[j + 1]))
    px, pw = np.array(px), np.array(pw)
    order = np.argsort(px, kind="stable")
    px, pw = px[order], pw[order]
    start = float(x[0]) - half + (_edge_pull(wd[0] / 2, 0.0) if starts else 0.0)
    stop = float(x[-1]) + half - (_edge_pull(wd[-1] / 2, 0.0) if stops else 0.0)
    if start >= stop:
        length = float(x[-1] - x[0]) + col_px
        # a disc of the run's painted area, no wider than its widest cell nor narrower than
        # its narrowest (the brush's range)
        area = length * float(np.mean(wd))
        disc = min(max(2 * math.sqrt(area / math.pi), float(wd.min())), float(wd.max()))
        return np.array([(x[0] + x[-1]) / 2]), np.array([disc])
    keep = (px > start) & (px < stop)
    return np.r_[start, px[keep], stop], np.r_[pw[0], pw[keep], pw[-1]]


def _chains(rows: dict[int, list], turn_px: float, limit_px: float, turn=(0.0, 0.0)):
    """Join runs back and forth: a run ending near the start of one in the next row (walked
    the other way) continues into it while the stroke stays within ``limit_px``. A run that
    does not fit whole gives the stroke the part that does (the rest stays for a later
    stroke), so strokes use up their dip of paint instead of leaving it in the brush.
    ``turn``: (width, taper) px: the stroke narrows to ``width`` within ``taper`` of each end
    of a turn (taper 0: it keeps the runs' widths)."""
    rows = {i: list(r) for i, r in rows.items()}
    taken = {i: [False] * len(r) for i, r in rows.items()}
    for i in sorted(rows):
        for q in range(len(rows[i])):
            if taken[i][q]:
                continue
            taken[i][q] = True
            pts, wid = rows[i][q]
            parts_p, parts_w = [pts], [wid]
            length = _length(pts)
            row, rightward = i, True
            while True:
                end = parts_p[-1][-1]
                nxt = rows.get(row + 1)
                if nxt is None:
                    break
                best, best_d = -1, turn_px
                for r, (p2, _) in enumerate(nxt):
                    if taken[row + 1][r]:
                        continue
                    entry = p2[-1] if rightward else p2[0]
                    d = abs(entry[0] - end[0])
                    if d <= best_d:
                        best, best_d = r, d
                if best < 0:
                    break
                p2, w2 = nxt[best]
                if rightward:  # walked right to left
                    p2, w2 = p2[::-1], w2[::-1]
                hop = float(np.hypot(*(p2[0] - end)))
                # (less a tenth of a px: a Stroke keeps its points to 1/1000 px)
                room = limit_px - 0.1 - length - hop
                if _length(p2) > room:
                    if min(room, _length(p2) - room) < FILL_SHARE * limit_px:
                        break  # too little paint left, or too little run left to be a stroke
                    (p2, w2), rest = _cut_run(p2, w2, room)
                    # the rest, in the run's own left-to-right order, starts a later stroke
                    nxt[best] = (rest[0][::-1], rest[1][::-1]) if rightward else rest
                    parts_p, parts_w = _turn(parts_p, parts_w, p2[0], hop, turn)
                    parts_p.append(p2)
                    parts_w.append(w2)
                    break
                taken[row + 1][best] = True
                parts_p, parts_w = _turn(parts_p, parts_w, p2[0], hop, turn)
                parts_p.append(p2)
                parts_w.append(w2)
                length += hop + _length(p2)
                row, rightward = row + 1, not rightward
            yield np.vstack(parts_p), np.concatenate(parts_w)


def _turn(parts_p: list, parts_w: list, start: np.ndarray, hop: float, turn):
    """``parts_p``, ``parts_w`` with the points of a narrow turn from their end to ``start``
    (2,) appended (none when the taper is 0 or the hop too short for two tapers)."""
    width, taper = turn
    if taper <= 0 or hop < 3 * taper:
        return parts_p, parts_w
    end = parts_p[-1][-1]
    t = taper / hop
    pts = np.vstack([end + t * (start - end), start - t * (start - end)])
    return parts_p + [pts], parts_w + [np.array([width, width])]


def _cut_run(pts: np.ndarray, wid: np.ndarray, at: float):
    """A run (points (N, 2) along a row, in walking order, and their widths) cut ``at`` px of
    length from its start: ((pts, wid) before the cut, (pts, wid) after it), the cut point in
    both (their round caps meet there)."""
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    k = int(np.searchsorted(cum, at, side="right"))  # first point past the cut
    t = (at - cum[k - 1]) / max(cum[k] - cum[k - 1], 1e-12)
    cp = pts[k - 1] + t * (pts[k] - pts[k - 1])
    cw = wid[k - 1] + t * (wid[k] - wid[k - 1])
    head = (np.vstack([pts[:k], cp]), np.r_[wid[:k], cw])
    tail = (np.vstack([cp, pts[k:]]), np.r_[cw, wid[k:]])
    return head, tail


def _length(pts: np.ndarray) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0


def _drawn_mm(strokes: list[Stroke], mm_per_px: float) -> float:
    return mm_per_px * sum(_length(s.points) for s in strokes)
