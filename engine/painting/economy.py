"""Stroke colours from what each stroke shows, and dropping strokes that do not pay (economy).

The thesis samples a stroke's colour in boxes along its ridge (6.2). Painted, a stroke is seen
only where no later stroke covers it, and it also shows past its own segment (brushes are
wider than the medial axis). So, once the strokes are laid out, each takes the mean source
colour of the pixels where it is on top: for opaque paint that is the colour that brings the
painting closest to the image (least squares), given the strokes' shapes and order.

With the same map of which stroke is on top and which lies beneath, each stroke's worth is the
squared error it removes: on its visible pixels, the error of what would show without it (the
stroke beneath, or the ground) minus its own. Strokes worth less than ``min_gain`` are dropped
(a painter leaves out strokes that change nothing), never two touching ones at once, so the
stroke beneath each dropped one is known to stay, and the colours are then taken again.
"""

from __future__ import annotations

import numpy as np

from engine.painting import _economy_kernels
from engine.painting.flat import Flat
from engine.painting.rendering import outlines
from engine.painting.strokes import Stroke

Outlines = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # render.outlines' result


def layers(
    strokes: list[Stroke], shape: tuple[int, int], taper_off: float
) -> tuple[np.ndarray, np.ndarray]:
    """For opaque strokes painted in order on an (H, W) canvas: the index of the stroke on top
    at each pixel and of the one just beneath it, (H, W) int32 each, -1 for the bare ground.
    Shapes are the renderer's Filbert outlines (a pixel counts when its centre is inside)."""
    return stamp(outlines(strokes, 1.0, taper_off), shape)


def stamp(
    outl: Outlines,
    shape: tuple[int, int],
    select: np.ndarray | None = None,
    over: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`layers` from outlines already computed (``render.outlines``), for the strokes
    ``select`` only (indices, ascending; default all), numbered by those indices; painted over
    ``over`` (top, below), which is updated in place, instead of bare canvas."""
    h, w = shape
    if over is None:
        top, below = np.full((h, w), -1, np.int32), np.full((h, w), -1, np.int32)
    else:
        top, below = over
    n = len(outl[3]) - 1
    sel = np.arange(n, dtype=np.int64) if select is None else np.asarray(select, np.int64)
    if len(sel):
        _economy_kernels.stamp_layers(top, below, sel, outl[0], outl[1], outl[2], outl[3])
    return top, below


def join_outlines(a: Outlines, b: Outlines) -> Outlines:
    """The outlines of two stroke lists, one after the other."""
    if len(a[3]) == 1:
        return b
    return (
        np.concatenate([a[0], b[0]]), np.concatenate([a[1], b[1]]),
        np.concatenate([a[2], b[2]]), np.concatenate([a[3][:-1], b[3] + a[3][-1]]),
    )  # fmt: skip


def _visible_means(top: np.ndarray, image: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean source colour (n, 3) float of each stroke's visible pixels and their count (n,)."""
    count, sums = _economy_kernels.visible_sums(top, image, n)
    return sums / np.maximum(count, 1)[:, None], count


def refine(
    strokes: list[Stroke] | Flat,
    image: np.ndarray,
    taper_off: float,
    background: tuple[int, int, int] | None = None,
    min_gain: float = 0.0,
    recolour: bool = True,
    rounds: int = 2,
    stamped: tuple[np.ndarray, np.ndarray] | None = None,
    outl: Outlines | None = None,
):
    """Recolour strokes to the mean of the pixels they show on, and drop those not worth it.

    strokes: in painting order on the (H, W, 3) uint8 ``image``'s canvas. With a
    ``background`` (the ground colour) strokes whose removal would raise the painting's mean
    squared error (per channel, 0-255 scale) by less than ``min_gain`` are dropped (with
    ``min_gain`` 0, those that make it worse); without, none is. A stroke showing nowhere keeps
    its colour (or, pruning, goes); with ``recolour`` False every stroke keeps its colour (and
    is only pruned). Pruning runs ``rounds`` times, the strokes stamped again in between.
    ``stamped``, ``outl``: the strokes' :func:`layers` and outlines when already known.
    Returns the kept strokes in the same order (a list of Stroke for a list, a Flat for a
    Flat).
    """
    if not isinstance(strokes, Flat):
        flat = Flat.from_strokes(strokes)
        return refine(
            flat, image, taper_off, background, min_gain, recolour, rounds, stamped, outl
        ).to_strokes()
    n = len(strokes)
    if n == 0:
        return strokes
    h, w = image.shape[:2]
    if outl is None:
        outl = outlines(strokes, 1.0, taper_off)
    top, below = stamped if stamped is not None else stamp(outl, (h, w))
    old = strokes.colour.astype(np.float64)
    mean, count = _visible_means(top, image, n)
    colour = np.where((count[:, None] > 0) & recolour, np.clip(np.round(mean), 0, 255), old)
    keep = np.ones(n, bool)
    if background is not None:
        limit = min_gain * 3.0 * h * w
        for round_ in range(rounds):
            removed = _prune(top, below, image, colour, background, limit, keep)
            if not removed.any():
                break
            keep &= ~removed
            if round_ + 1 < rounds:  # stamp the kept strokes again for the next round
                top, below = stamp(outl, (h, w), np.flatnonzero(keep))
            else:  # where a dropped stroke was on top, the one beneath it (kept) now shows
                top = np.where(top >= 0, np.where(removed[np.maximum(top, 0)], below, top), -1)
            mean, count = _visible_means(top, image, n)
            colour = np.where(
                (count[:, None] > 0) & recolour, np.clip(np.round(mean), 0, 255), colour
            )
        keep &= count > 0
    out = strokes.take(np.flatnonzero(keep))
    out.colour = colour[keep].astype(np.int64)
    return out


def _prune(top, below, image, colour, background, limit: float, keep) -> np.ndarray:
    """(S,) bool: the strokes to drop (see the module docstring); only kept ones can go."""
    n = len(colour)
    ground = np.asarray(background, np.float64)
    # Gains first with every stroke a candidate, then the touching pairs among real candidates.
    gain, _ = _economy_kernels.stroke_gains(top, below, image, colour, ground, np.zeros(n, bool))
    may_go = (gain < limit) & keep
    if not may_go.any():
        return np.zeros(n, bool)
    _, keys = _economy_kernels.stroke_gains(top, below, image, colour, ground, may_go)
    # Strokes that touch (one lies on the other somewhere): an undirected graph in CSR form.
    pairs = np.unique(keys)
    i, j = pairs // n, pairs % n
    src, dst = np.concatenate([i, j]), np.concatenate([j, i])
    by = np.argsort(src, kind="stable")
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))]).astype(np.int64)
    order = np.lexsort((np.arange(n), gain))  # cheapest first, ties by painting order
    return _economy_kernels.independent_prune(order, may_go, indptr, dst[by].astype(np.int64))
