"""Economy steps on top of the thesis's strokes: colours from what shows, pruning, leftovers."""

from __future__ import annotations

import numpy as np
import skimage.data
from skimage.metrics import peak_signal_noise_ratio

from engine.painting import PaintConfig, Stroke, StrokeList, paint, render
from engine.painting.economy import layers, refine
from engine.painting.gaps import coverage
from engine.painting.segmentation import segment_luminance

CLEAN = PaintConfig(alpha=1.0, colour_jitter=0.0, ridge=0.0, dry_brush=0.0)
THESIS = {"cover_residuals": False, "prune": False, "colour_sampling": "boxes"}


def line(x0, x1, y, width, colour, segment=1):
    pts = np.stack([np.linspace(x0, x1, 20), np.full(20, float(y))], 1)
    return Stroke.make(pts, np.full(20, float(width)), colour, 0, segment)


def two_halves() -> np.ndarray:
    img = np.zeros((40, 100, 3), np.uint8)
    img[:, :50] = (200, 40, 40)
    img[:, 50:] = (40, 40, 200)
    return img


def psnr(img, sl):
    ground = tuple(int(v) for v in img.reshape(-1, 3).mean(0).round())
    out = render(sl, CLEAN, underpainting=ground)
    return peak_signal_noise_ratio(img, out, data_range=255)


def test_layers_say_which_stroke_shows_and_which_lies_beneath():
    under = line(10, 90, 20, 20, (0, 0, 0))
    over = line(60, 80, 20, 8, (0, 0, 0))
    top, below = layers([under, over], (40, 100), 1.0)
    assert top[20, 70] == 1 and below[20, 70] == 0  # the later stroke on the earlier
    assert top[20, 30] == 0 and below[20, 30] == -1  # the earlier alone, over bare ground
    assert top[2, 2] == -1 and below[2, 2] == -1
    assert np.array_equal(top >= 0, coverage([under, over], (40, 100), 1.0))


def test_each_stroke_takes_the_mean_colour_of_the_pixels_it_shows_on():
    img = two_halves()
    under = line(8, 92, 20, 30, (0, 0, 0))  # across both halves
    over = line(60, 85, 20, 10, (0, 0, 0))  # inside the blue half, painted later
    a, b = refine([under, over], img, 1.0)
    assert b.colour == (40, 40, 200)
    top, _ = layers([under, over], img.shape[:2], 1.0)
    expected = img[top == 0].mean(0).round().astype(int)
    assert a.colour == tuple(expected.tolist())
    assert np.array_equal(a.points, under.points) and np.array_equal(a.widths, under.widths)
    # Without pruning (no ground colour given) every stroke stays, even one showing nowhere.
    hidden = line(65, 80, 20, 4, (1, 2, 3))
    out = refine([under, hidden, over], img, 1.0)
    assert len(out) == 3 and out[1].colour == (1, 2, 3)


def test_pruning_drops_strokes_that_change_nothing_and_keeps_the_rest():
    img = two_halves()
    ground = (40, 40, 200)  # the blue half is the ground colour already
    img[14:27, 12:38] = (40, 200, 40)  # a green patch in the red half
    red = line(8, 42, 20, 30, (0, 0, 0), 1)
    blue = line(58, 92, 20, 30, (0, 0, 0), 2)  # repaints the ground: worth nothing
    hidden = line(20, 30, 20, 4, (0, 0, 0), 1)  # under the last stroke everywhere
    cover = line(15, 35, 20, 12, (0, 0, 0), 3)  # paints the green patch
    kept = refine([red, blue, hidden, cover], img, 1.0, ground, min_gain=0.5)
    assert [s.segment for s in kept] == [1, 3]
    assert kept[1].colour == (40, 200, 40)
    assert kept[0].colour[0] > 150 and kept[0].colour[1] < 100  # the red it shows on, mostly
    # min_gain 0 drops only what makes the painting worse (or shows nowhere).
    kept0 = refine([red, blue, hidden, cover], img, 1.0, ground, min_gain=0.0)
    assert len(kept0) == 3 and hidden not in kept0


def test_economy_paints_closer_to_the_image_with_fewer_strokes():
    img = skimage.data.chelsea()[::4, ::4]
    thesis = paint(img, PaintConfig(levels=24, **THESIS))
    default = paint(img, PaintConfig(levels=24))
    assert len(default) < 0.9 * len(thesis)
    assert psnr(img, default) > psnr(img, thesis) + 0.5
    # Pruning at gain 0 drops strokes and never costs more than rounding.
    unpruned = paint(img, PaintConfig(levels=24, prune=False))
    pruned0 = paint(img, PaintConfig(levels=24, min_gain=0.0))
    assert len(pruned0) < len(unpruned)
    assert psnr(img, pruned0) >= psnr(img, unpruned) - 0.05
    assert psnr(img, default) >= psnr(img, pruned0) - 1.0
    again = paint(img, PaintConfig(levels=24))
    assert again == default  # deterministic


def test_leftover_pieces_of_a_segment_get_strokes_of_their_own():
    # A bright elliptic ring on a dark ground: the ground's strokes follow the frame's medial
    # axis and leave its corners bare (widening cannot reach that far); leftovers of at least
    # min_region px get strokes of their own, painted last.
    yy, xx = np.mgrid[:120, :160]
    r = np.hypot((yy - 60) / 30, (xx - 80) / 50)
    img = np.full((120, 160, 3), 20, np.uint8)
    img[(r < 1) & (r > 1 - 8 / 30)] = (240, 230, 210)
    labels = segment_luminance(img, 12)
    base = {"prune": False, "colour_sampling": "boxes"}
    without = paint(img, PaintConfig(levels=12, cover_residuals=False, **base))
    with_ = paint(img, PaintConfig(levels=12, **base))
    bare_without = ((labels > 0) & ~coverage(list(without), labels.shape, 1.0)).sum()
    bare_with = ((labels > 0) & ~coverage(list(with_), labels.shape, 1.0)).sum()
    assert bare_without > 1000
    assert bare_with < 0.2 * bare_without
    assert list(with_)[: len(without)] == list(without)  # the same strokes, then the new ones
    assert {s.segment for s in list(with_)[len(without) :]} <= set(np.unique(labels).tolist())
    assert isinstance(with_, StrokeList)
