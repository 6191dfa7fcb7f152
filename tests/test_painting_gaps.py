"""Covering bare canvas: strokes widen, within bounds, where their own segment shows through."""

from __future__ import annotations

import numpy as np
import skimage.data
from skimage.metrics import peak_signal_noise_ratio

from engine.painting import PaintConfig, Stroke, StrokeList, paint, render
from engine.painting.gaps import cover_gaps, coverage
from engine.painting.segmentation import segment_luminance

CLEAN = PaintConfig(alpha=1.0, colour_jitter=0.0, ridge=0.0, dry_brush=0.0)


def test_a_thin_stroke_in_a_wide_band_grows_to_cover_it_within_bounds():
    labels = np.zeros((30, 80), np.int32)
    labels[10:20, 5:75] = 7  # a band 10 px wide
    pts = np.stack([np.linspace(8, 72, 33), np.full(33, 15.0)], 1)
    thin = Stroke.make(pts, np.full(33, 6.0), (90, 20, 20), 0, 7)  # covers rows 12..17 only
    before = coverage([thin], labels.shape, 1.0)
    (grown,) = cover_gaps([thin], labels, 1.0)
    after = coverage([grown], labels.shape, 1.0)
    band = labels == 7
    assert (band & after).sum() > (band & before).sum() + 60
    assert band[10:20, 20:60].all() and after[10:20, 20:60].all()  # the band's body is covered
    # Widths only grow, by at most max(3 px, half the radius) per side; points stay.
    assert np.array_equal(np.sort(grown.points[:, 0]), np.sort(thin.points[:, 0]))
    assert (grown.widths >= thin.widths - 1e-9).all()
    assert (grown.widths <= thin.widths + 2 * 3.0 + 1e-9).all()
    assert grown.colour == thin.colour and grown.segment == 7


def test_other_segments_bare_pixels_never_widen_a_stroke():
    labels = np.zeros((30, 80), np.int32)
    labels[10:20, 5:75] = 3  # bare pixels of segment 3; the stroke paints segment 4
    labels[14:17, 12:68] = 4  # all under the stroke's body
    pts = np.stack([np.linspace(8, 72, 33), np.full(33, 15.5)], 1)
    s = Stroke.make(pts, np.full(33, 3.0), (0, 0, 0), 0, 4)
    (out,) = cover_gaps([s], labels, 1.0)
    assert np.array_equal(out.widths, s.widths)


def test_gap_covering_bares_less_paper_and_paints_closer_to_the_image():
    img = skimage.data.chelsea()[::4, ::4]
    base = PaintConfig(levels=24, cover_residuals=False, prune=False)
    on = paint(img, base)
    off = paint(img, base.replace(cover_gaps=False))
    assert len(on) == len(off)  # no strokes added
    labels = segment_luminance(img, 24)
    bare_on = ((labels > 0) & ~coverage(list(on), labels.shape, 1.0)).mean()
    bare_off = ((labels > 0) & ~coverage(list(off), labels.shape, 1.0)).mean()
    assert bare_on < 0.7 * bare_off
    ground = tuple(int(v) for v in img.reshape(-1, 3).mean(0).round())
    psnr = [
        peak_signal_noise_ratio(img, render(sl, CLEAN, underpainting=ground), data_range=255)
        for sl in (on, off)
    ]
    assert psnr[0] > psnr[1]
    for s in on:  # still starts at its widest end
        q = max(1, len(s.widths) // 3)
        assert s.widths[:q].mean() >= s.widths[-q:].mean()
    assert isinstance(on, StrokeList)
