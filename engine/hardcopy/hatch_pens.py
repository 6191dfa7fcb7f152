"""Tone for several pens by hatching: the first pens draw the light tones, the last the rest.

One black pen draws a light grey as sparse black dashes; a lighter ink draws it as a denser
texture, and a darker pen plotted after it only has to add the shadows. :func:`hatch_pens`
hatches the pens in their plotting order (each with :func:`hatch.hatch_strokes`, at its own
width and its own line directions), each pen's ink covering what is under it (as the preview
draws it). Every pen but the last is held to what one level of its lines gives (a pen plotted
after it gives the darker tones over it). Each pen is asked for the darkness the earlier ones
leave: where a share ``c`` of a place is covered by ink of luminance ``Yj`` the place reads
``Ya = Ya' - c (Ya' - Yj)`` (seen blurred; ``Ya'`` before that pen, the paper's ``Yp`` at
first), and ink of luminance ``Yk < Ya`` must cover ``(Ya - Y) / (Ya - Yk)`` of it to bring it
to the photo's ``Y``. Plot the lighter inks first: a pen cannot darken a place below its ink.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from engine.errors import InputError
from engine.hardcopy.hatch import DEFAULT_PITCH_FACTOR, PlotPace, hatch_strokes
from engine.hardcopy.tone import drawn_length_mm, ink_coverage, luminance
from engine.painting.strokes import StrokeList

TIME_MARGIN = 0.97  # a length cut to fit the time aims this much under it
# The most coverage the pens before the last may give, tried in turn until the copy fits its
# time and length: one level of lines (no cross-hatching), then less, down to none (the last
# pen alone). A lighter ink needs more line for the same darkness, so it gives way first.
LIGHT_CAPS = (1.0 / DEFAULT_PITCH_FACTOR, 0.5, 0.25, 0.0)
ANGLES = ((45.0, 135.0), (0.0, 90.0), (22.5, 112.5), (67.5, 157.5))  # the last pen's first


def hatch_pens(
    image: np.ndarray,
    mm_per_px: float,
    pens: Sequence[tuple[tuple[int, int, int], float]],
    paper=(255, 255, 255),
    *,
    pace: PlotPace | None = None,
    max_length_mm: float | None = None,
) -> StrokeList:
    """Hatch an image with several pens.

    ``image`` (H, W, 3 uint8 RGB), ``mm_per_px`` and ``paper`` are those of
    :func:`hatch.hatch_strokes`.

    Parameters
    ----------
    pens : (ink RGB 0-255, line width mm) per pen, in plotting order (lighter inks first);
        each ink darker than the paper.
    pace : the machine's pace and time limit: its time shared equally among the pens that
        draw.
    max_length_mm : the most pen-down length of all pens together, mm (None: no limit).
        When the copy is over it or over the pace's time, the earlier pens draw less
        (``LIGHT_CAPS``) and, if the last pen alone is still over, each pen's hatching is held
        to its share of the length that fits.

    Returns
    -------
    StrokeList on the image's W x H px canvas, background ``paper``: each stroke in its pen's
    ink and width; ``segment`` is the hatch level of that pen. Pen after pen.
    """
    if not pens:
        raise InputError("pens must list at least one (colour, width) pen")
    order = list(range(len(pens)))
    limit = math.inf if max_length_mm is None else max_length_mm
    for cap in LIGHT_CAPS:  # the earlier pens give way to the last while the copy is too long
        layers = _layers(image, mm_per_px, pens, order, paper, pace, None, cap)
        lengths = [drawn_length_mm(sl, mm_per_px) for sl in layers]
        total = sum(lengths)
        fits = limit
        if pace is not None and cap > 0:  # the last pen alone keeps to the pace by itself
            fits = min(limit, _length_in_time(layers, total, pace))
        if total <= fits:
            return _join(layers, image, paper)
    shares = [fits * length / total for length in lengths]
    return _join(_layers(image, mm_per_px, pens, order, paper, pace, shares, cap), image, paper)


def _length_in_time(layers: list[StrokeList], drawn_mm: float, pace: PlotPace) -> float:
    """The drawn length, mm, that would bring these layers' plot within ``pace.seconds``:
    their length cut by the share the estimate is over (paths and runs shrink about as the
    length does; each run is a path's two points, see ``hatch._paths``)."""
    paths = sum(len(sl.strokes) for sl in layers)
    runs = sum(len(s.points) // 2 for sl in layers for s in sl.strokes)
    seconds = pace.estimate(drawn_mm, paths, runs)
    if seconds <= pace.seconds:
        return math.inf
    return TIME_MARGIN * drawn_mm * pace.seconds / seconds


def _layers(image, mm_per_px, pens, order, paper, pace, budgets, cap) -> list[StrokeList]:
    """Each pen's hatching in the plotting ``order``; ``budgets`` (one per pen) or None;
    ``cap``: the most coverage a pen but the last may give."""
    yp = float(luminance(paper))
    want = luminance(image)
    seen = np.full(want.shape, yp)  # what the pens so far leave, blurred
    out = []
    for rank, i in enumerate(order):
        colour, width = pens[i]
        yk = float(luminance(colour))
        darkest = rank == len(order) - 1
        if yp - yk < 0.02:
            raise InputError(
                f"pen {i + 1}'s ink {tuple(colour)} is not darker than the paper {tuple(paper)}"
            )
        need = np.where(seen > yk, (seen - want) / np.maximum(seen - yk, 1e-6), 0.0).clip(0, 1)
        if not darkest:
            need = np.minimum(need, cap)
        grey = np.round((yp - need * (yp - yk)) * 255.0).clip(0, 255).astype(np.uint8)
        share = pace
        if pace is not None and cap > 0:  # at cap 0 the last pen draws alone, in all the time
            share = dataclasses.replace(pace, seconds=pace.seconds / len(order))
        sl = hatch_strokes(
            np.repeat(grey[..., None], 3, axis=2),
            mm_per_px,
            width,
            colour,
            paper,
            angles=ANGLES[(len(order) - 1 - rank) % len(ANGLES)],
            pace=share,
            max_length_mm=None if budgets is None else max(budgets[rank], 1e-3),
        )
        out.append(sl)
        if not darkest:
            # measured at the supersampling that draws this pen at its width (a pen's ink
            # counted short would make the next pen add too much)
            cover = ink_coverage(sl)
            cover = ndimage.gaussian_filter(cover, width / mm_per_px * DEFAULT_PITCH_FACTOR)
            seen = seen - cover * (seen - yk)
    return out


def _join(layers: list[StrokeList], image: np.ndarray, paper) -> StrokeList:
    h, w = image.shape[:2]
    strokes = tuple(s for sl in layers for s in sl.strokes)
    return StrokeList(w, h, tuple(int(c) for c in paper), strokes)
