"""Tone for a single pen by hatching: the darker a place, the more of it the pen covers.

A pen has one colour and one width, so it shows tone only by coverage: seen from a viewing
distance (the eye blurs the hatching), a place covered a fraction ``c`` by ink of luminance
``Yk`` on paper of luminance ``Yp`` reads as ``Yp - c (Yp - Yk)``. :func:`hatch_strokes`
computes the coverage each pixel needs and draws it in levels: each level is a family of
parallel lines at its own angle, ``pitch`` apart, covering at most ``pen / pitch`` of the paper;
the levels lie over one another (cross-hatching) and together cover
``1 - prod(1 - c_k)``, so level ``k`` is asked only for the darkness the lighter levels cannot
give. Along each level's lines the pen-down cells are placed, where the plot's time allows it,
by an ordered screen: a sawtooth threshold of one period along every line, each line's shifted
by the golden ratio of a period from the last, so a tone ``f`` is a dash of ``f`` of a period
in each period of each line, the dashes of neighbouring lines on an even, staggered lattice,
which seen blurred is flat where the tone is flat. It lifts the pen once a period in every
tone, so a plot with no time for it (a long period's lattice shows) is placed instead by
error diffusion, where the local coverage follows the image continuously: most of a cell's
error goes to the neighbouring line, so a line runs on while its row is dark and tone it
cannot hold is taken up by the lines beside it, which keeps lines long and pen lifts few.
Near either end of a level's range more of the error runs along the line, so a light grey
becomes dashes close together rather than whole lines far apart (and a dark one short breaks
rather than whole gaps). Runs of neighbouring lines whose ends meet are chained into
serpentine paths; in light tones only runs that nearly touch, since a link's ink there clumps
the dashes. Even tone costs pen lifts: given a :class:`PlotPace`, the hatching gives up the
most even tone (the screen, then its longer periods, then error diffusion with less error
along light lines, then longer light links), step by step, until the plot fits its time limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from engine.errors import InputError
from engine.hardcopy._hatch_kernels import chain_order, diffuse_rows, link_runs
from engine.hardcopy.hatch_budget import fit_length
from engine.hardcopy.tone import (
    VIEW_BLUR_MM,
    drawn_length_mm,
    ink_coverage,
    target_coverage,
    tone_error,
)
from engine.painting.strokes import Stroke, StrokeList

DEFAULT_ANGLES = (45.0, 135.0)  # degrees from image x towards image y, one per level
DEFAULT_PITCH_FACTOR = 1.2  # line pitch over pen width: each level covers 1 / 1.2 = 83 %
CELL_FACTOR = 0.5  # cell length along a line over pen width
# The screen's period along a line, mm, tried in turn before error diffusion. At 0.6 mm pitch a
# 10 mm period puts neighbouring dashes about 2 mm apart, which a blur of 1 mm (the copy seen
# from a metre) flattens; longer ones lift the pen less on a coarser lattice.
PERIODS_MM = (10.0, 12.5, 15.0, 20.0)
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # the shift between lines, in periods: no two line up
FORWARD = 0.2  # share of a cell's error passed along its line (the rest to the next line)
# Near the ends of a level's range (few cells drawn, or few left bare) more of it goes along
# the line: a light grey drawn as whole lines far apart (or a dark one with whole gaps far
# apart) shows stripes; as dashes (or breaks) close together it reads as an even tone.
FORWARD_EDGES = (0.4, 0.3, 0.2)  # tried in turn, the first whose plot fits the time limit
EDGE_BELOW = 0.5  # cell fraction (or its complement) under which the along-line share rises
HYSTERESIS = 0.3
DOWN_WEIGHTS = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
LINK_FACTOR = 5.0  # longest link between two runs, in pen widths, where their level is dark
# In a light tone a link's ink is as long as the dashes it joins and clumps them into zigzags;
# there only neighbouring lines' runs that nearly touch are joined, unless the plot would take
# too long: then light links grow, step by step, until it fits.
LINK_LIGHT_FACTORS = (1.5, 2.5, 3.5, 5.0, 7.0)  # after the last of FORWARD_EDGES
# Under a length budget the dark runs' longest link, in pen widths, of the drawing tried beside
# the one with LINK_FACTOR.
BUDGET_LINK_FACTOR = 2.5
LINK_DARK_FROM = 0.5  # a run's mean wanted cell fraction from which its links may be long
MIN_RUN_FACTOR = 3.0  # shortest run of cells, in pen widths (a shorter dash is a lift for a dot)
MIN_GAP_CELLS = 2
# A round-capped run of centre length l covers w l + pi w^2 / 4; its cells cover w (l + w):
# lengthening the centre line by (1 - pi / 4) w makes the two areas equal.
CAP_LOSS = 1.0 - math.pi / 4.0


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


@dataclass(frozen=True)
class _Grid:
    """One level's cells: f (R, S) the wanted cell fractions, inside (R, S) bool, edge (R, S)
    how near f is to either end of its range (0..1), total (R, S + 1) f summed along each row;
    s_lo the along-line position of the cells' start, px; u (2,) along the rows, n (2,) across
    them, t (R,) each row's offset on n, px."""

    f: np.ndarray
    inside: np.ndarray
    edge: np.ndarray
    total: np.ndarray
    s_lo: float
    u: np.ndarray
    n: np.ndarray
    t: np.ndarray


def _level_grid(frac: np.ndarray, angle: float, pitch: float, cell: float) -> _Grid:
    """Sample a level's wanted fractions (H, W) at the cells of its rows at ``angle``."""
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
    mx, my = (x - 0.5).astype(np.float32), (y - 0.5).astype(np.float32)
    f = cv2.remap(frac.astype(np.float32), mx, my, cv2.INTER_LINEAR, None, cv2.BORDER_REPLICATE)
    f = np.where(inside, f.astype(np.float64), 0.0)
    edge = np.clip(1.0 - np.minimum(f, 1.0 - f) / EDGE_BELOW, 0.0, 1.0)
    total = np.pad(np.cumsum(f, axis=1), ((0, 0), (1, 0)))
    return _Grid(f, inside, edge, total, float(s_lo), u, n, t)


def _screened(grid: _Grid, period: float) -> np.ndarray:
    """(R, S) bool pen-down cells of the ordered screen of ``period`` cells."""
    rows, cols = grid.f.shape
    thr = (np.arange(cols)[None, :] / period + np.arange(rows)[:, None] * GOLDEN) % 1.0
    return (grid.f > thr) & grid.inside


def _level_runs(grid: _Grid, cell: float, w: float, texture: tuple[str, float]):
    """One level's pen-down runs: row (N,), a, b (N,) along-line ends in px, and dark (N,)
    bool (the run's cells want at least LINK_DARK_FROM on average). ``texture``: ("screen",
    its period in cells) or ("diffuse", the along-line share of error at the range's ends)."""
    f = grid.f
    kind, value = texture
    if kind == "screen":
        on = _screened(grid, value)
    else:
        min_on = max(int(math.ceil(MIN_RUN_FACTOR * w / cell - 1e-9)), int(math.ceil(w / cell)) + 1)
        forward = FORWARD + (value - FORWARD) * grid.edge
        on = diffuse_rows(f, grid.inside, forward, HYSTERESIS, DOWN_WEIGHTS, min_on, MIN_GAP_CELLS)
    edges = np.diff(np.pad(on, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    r0, j0 = np.nonzero(edges == 1)
    _, j1 = np.nonzero(edges == -1)
    shrink = 0.5 * w - 0.5 * CAP_LOSS * w
    a = grid.s_lo + j0 * cell + shrink
    b = np.maximum(grid.s_lo + j1 * cell - shrink, a)
    total = grid.total
    dark = (total[r0, j1] - total[r0, j0]) / np.maximum(j1 - j0, 1) >= LINK_DARK_FROM
    return r0.astype(np.int64), a, b, dark


def _paths(row, a, b, grid: _Grid, prev, flip, size) -> list[np.ndarray]:
    """Chain runs linked by ``prev`` / ``flip`` (:func:`link_runs`) into (M, 2) polylines in
    image px, rounded to the stroke list's precision and kept on the ``size`` (W, H) canvas."""
    if len(row) == 0:
        return []
    order, starts = chain_order(prev)
    first = np.where(flip[order], b[order], a[order])
    last = np.where(flip[order], a[order], b[order])
    s = np.column_stack([first, last]).reshape(-1)
    t = np.repeat(grid.t[row[order]], 2)
    xy = s[:, None] * grid.u[None, :] + t[:, None] * grid.n[None, :]
    xy = np.clip(np.round(xy, 3), [0.0, 0.0], [float(size[0]), float(size[1])]) + 0.0
    return np.split(xy, 2 * starts[1:-1])


@dataclass(frozen=True)
class PlotPace:
    """A machine's rough pace, to keep a hatching's plot within ``seconds``: drawing at
    ``mm_per_s`` on paper, plus ``s_per_path`` per path (lift, travel, plunge) and ``s_per_run``
    per run of a line (slowing into the turn at its end and out of it)."""

    seconds: float
    mm_per_s: float
    s_per_path: float
    s_per_run: float

    def estimate(self, drawn_mm: float, paths: int, runs: int) -> float:
        return drawn_mm / self.mm_per_s + paths * self.s_per_path + runs * self.s_per_run


def _plan(
    grids: list[_Grid], pitch: float, cell: float, w: float, mm_per_px: float, pace, dark_factor
):
    """Each level's runs and links: the most even tone (the screen at its shortest period,
    then error diffusion with most error along light and dark lines, then shortest light
    links) whose plot fits ``pace``, else the quickest tried. ``dark_factor``: the longest link
    between dark runs, pen widths, or at least the light runs' (None: LINK_FACTOR)."""
    light = LINK_LIGHT_FACTORS[0]
    tries = [(("screen", p / mm_per_px / cell), light) for p in PERIODS_MM]
    tries += [(("diffuse", fe), light) for fe in FORWARD_EDGES]
    tries += [(("diffuse", FORWARD_EDGES[-1]), f) for f in LINK_LIGHT_FACTORS[1:]]
    if pace is None:
        tries = tries[:1]
    levels, drawn_with, runs, drawn_mm = [], None, 0, 0.0
    for texture, factor in tries:
        if texture != drawn_with:
            levels = [_level_runs(g, cell, w, texture) for g in grids]
            drawn_with = texture
            runs = sum(len(lv[0]) for lv in levels)
            drawn_mm = sum(float((lv[2] - lv[1]).sum()) + len(lv[1]) * w for lv in levels)
            drawn_mm *= mm_per_px
        links = []
        for row, a, b, dark in levels:
            dark_reach = LINK_FACTOR if dark_factor is None else max(dark_factor, factor)
            reach = np.where(dark, dark_reach, factor) * w
            links.append(link_runs(row, a, b, reach, pitch) if len(row) else (row, row > 0))
        paths = sum(int((prev < 0).sum()) for prev, _ in links)
        if pace is None or pace.estimate(drawn_mm, paths, runs) <= pace.seconds:
            break
    return levels, links


def hatch_strokes(
    image: np.ndarray,
    mm_per_px: float,
    pen_width_mm: float,
    pen_colour=(0, 0, 0),
    paper=(255, 255, 255),
    *,
    angles: tuple[float, ...] = DEFAULT_ANGLES,
    pitch_mm: float | None = None,
    pace: PlotPace | None = None,
    under: StrokeList | None = None,
    max_length_mm: float | None = None,
) -> StrokeList:
    """Hatch an image for one pen.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB.
    mm_per_px : size of an image pixel on paper, mm.
    pen_width_mm : the width of the pen's line, mm.
    pen_colour, paper : RGB 0-255 of the ink and of the paper.
    angles : one line direction per level, degrees from image x towards image y (down); the
        first level draws the light tones, each further one darkens what is still too light.
    pitch_mm : distance between neighbouring lines of a level, mm (>= the pen width); default
        ``1.2 * pen_width_mm``.
    pace : the machine's rough pace and a time limit: runs of light tones, left apart where
        the limit allows (an even tone), are joined by longer links until the plot fits it
        (or the longest link is reached). None: no limit.
    under : strokes of the same pen drawn as well (e.g. outlines, on the same W x H canvas):
        their ink is counted, so the hatching adds only the darkness they leave to give.
    max_length_mm : the most pen-down length the hatching may draw, mm (None: no limit). When
        the full tone would draw more, the tone is lowered (``hatch_budget``: light tones
        first, contrast kept) until the drawn length is at most this; the ink the links lay
        beside the runs is counted in that tone, so the runs give only the rest.

    Returns
    -------
    StrokeList on the image's W x H px canvas, background ``paper``: each stroke a polyline
    (x right, y down, px) of widths ``pen_width_mm / mm_per_px`` in ``pen_colour``; its
    ``segment`` is the level's index. Level after level, paths in line order.
    """
    _check(image, mm_per_px, pen_width_mm)
    if not angles:
        raise InputError("angles must list at least one hatch direction")
    pitch_mm = DEFAULT_PITCH_FACTOR * pen_width_mm if pitch_mm is None else pitch_mm
    if not (math.isfinite(pitch_mm) and pitch_mm >= pen_width_mm):
        raise InputError(f"pitch_mm must be at least the pen width {pen_width_mm}, got {pitch_mm}")
    if max_length_mm is not None and not (
        isinstance(max_length_mm, (int, float)) and 0 < max_length_mm < math.inf
    ):
        raise InputError(f"max_length_mm must be a positive length in mm, got {max_length_mm!r}")
    h, wd = image.shape[:2]
    w = pen_width_mm / mm_per_px
    pitch = pitch_mm / mm_per_px
    cell = CELL_FACTOR * w
    cover = target_coverage(image, pen_colour, paper)
    if under is not None:
        if (under.width, under.height) != (wd, h):
            raise InputError(
                f"under is a {under.width} x {under.height} drawing, the image {wd} x {h}"
            )
        # what is left to cover where a share c is inked already: 1 - (1 - D) / (1 - c)
        inked = np.minimum(ink_coverage(under), 0.999)
        cover = np.clip(1.0 - (1.0 - cover) / (1.0 - inked), 0.0, 1.0)
    if pitch > 1.5:
        cover = ndimage.gaussian_filter(cover, 0.35 * pitch, mode="nearest")
    level_cover = np.full(len(angles), pen_width_mm / pitch_mm)
    canvas = (wd, h, tuple(int(c) for c in paper), tuple(int(c) for c in pen_colour))

    sigma = VIEW_BLUR_MM / mm_per_px

    def plan(coverage: np.ndarray, dark_factor):
        fracs = level_fractions(coverage, level_cover)
        grids = [
            _level_grid(frac, float(g), pitch, cell) for g, frac in zip(angles, fracs, strict=True)
        ]
        return (*_plan(grids, pitch, cell, w, mm_per_px, pace, dark_factor), grids)

    def draw(coverage: np.ndarray, dark_factor=None) -> tuple[StrokeList, float]:
        levels, links, grids = plan(coverage, dark_factor)
        strokes = _strokes(levels, grids, links, w, canvas)
        return strokes, drawn_length_mm(strokes, mm_per_px)

    def draw_counted(coverage: np.ndarray, dark_factor=None) -> tuple[StrokeList, float]:
        # the ink a first drawing's links lay beside its runs, seen blurred, is counted as ink
        # already down (as ``under``'s), so the runs of the drawing made give only the rest
        linked = ndimage.gaussian_filter(link_ink(*plan(coverage, dark_factor), w, canvas), sigma)
        left = np.clip(1.0 - (1.0 - coverage) / (1.0 - np.minimum(linked, 0.999)), 0.0, 1.0)
        return draw(left, dark_factor)

    full = draw(cover)
    if max_length_mm is None or full[1] <= max_length_mm:
        return full[0]
    # length per unit of summed level coverage: an image px of area mm_per_px^2 covered
    # once by lines of the pen's width
    mm_per_cost = mm_per_px * mm_per_px / pen_width_mm

    # Under a length budget a link's length is taken from the tone, and a link between dark
    # runs (a pitch or more across the rows) lays most of its ink on the runs it joins; short
    # links cost pen lifts, which the time limit may pay for with a coarser texture (less
    # structure). Both are fitted to the budget with each drawing's links' ink counted in the
    # tone. Counting it frees length that the light tones spend as dashes, each a lift, and
    # where the time limit pays for those with a coarser texture the copy that does not count
    # it can be the closer, so it is fitted too. The copy kept is the one whose tone seen from
    # a metre is the closest by the product of its RMS error and its SSIM dissimilarity
    # squared: a share of structure is given up only for twice that share of RMS (under a
    # budget the RMS is mostly the tone the budget takes from every copy alike).
    def fitted(counted: bool, dark_factor) -> StrokeList:
        drawing = draw_counted if counted else draw
        return fit_length(
            cover, level_cover, mm_per_cost, max_length_mm, lambda c: drawing(c, dark_factor), full
        )

    def seen_error(copy: StrokeList) -> float:
        rms, dissimilar = tone_error(copy, cover, mm_per_px)
        return rms * dissimilar**2

    copies = [fitted(True, None), fitted(True, BUDGET_LINK_FACTOR), fitted(False, None)]
    return min(copies, key=seen_error)


def _strokes(levels, grids, links, w: float, canvas) -> StrokeList:
    """The levels' chained runs as a stroke list; ``canvas`` (W, H, paper, pen colour)."""
    wd, h, paper, colour = canvas
    strokes = []
    for k, ((row, a, b, _), grid, (prev, flip)) in enumerate(
        zip(levels, grids, links, strict=True)
    ):
        for xy in _paths(row, a, b, grid, prev, flip, (wd, h)):
            strokes.append(Stroke.trusted(xy, np.full(len(xy), round(w, 3)), colour, 0, k))
    return StrokeList(wd, h, paper, tuple(strokes))


def link_ink(levels, links, grids, w: float, canvas) -> np.ndarray:
    """(H, W) float64 in 0..1: the share of each pixel the links of a plan (``levels``,
    ``links``, ``grids`` as :func:`_plan` and :func:`_level_grid` make them, pen width ``w``
    px, ``canvas`` as :func:`_strokes`') ink where none of its runs does."""
    bare = [(np.full(len(lv[0]), -1, np.int64), np.zeros(len(lv[0]), np.bool_)) for lv in levels]
    linked = ink_coverage(_strokes(levels, grids, links, w, canvas))
    return np.clip(linked - ink_coverage(_strokes(levels, grids, bare, w, canvas)), 0.0, 1.0)
