"""Hatching for several pens (engine.hardcopy.hatch_pens, a profile's [[pens]]): the first
pens draw the light tones, the last the darks, plotted as layers with a pen-change pause."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data
from scipy.ndimage import gaussian_filter

from devices.hardcopy import hard_copy, tool_drawing
from devices.profiles import Pen, load_profile
from engine.errors import InputError
from engine.hardcopy import drawn_length_mm, hatch_pens, hatch_strokes, ink_coverage
from engine.painting.strokes import StrokeList

MM_PER_PX = 0.5
GREY, BLACK = (128, 128, 128), (0, 0, 0)
PENS = [(GREY, 0.5), (BLACK, 0.5)]  # plotting order: the lighter ink first


def ramp(levels, band: int = 40, height: int = 100) -> np.ndarray:
    row = np.repeat(np.asarray(levels, np.uint8), band)
    return np.repeat(np.repeat(row[None, :, None], height, axis=0), 3, axis=2)


def pen_ink(strokes: StrokeList, colour) -> np.ndarray:
    only = tuple(s for s in strokes if s.colour == colour)
    return ink_coverage(StrokeList(strokes.width, strokes.height, (255, 255, 255), only), 8)


def seen(strokes: StrokeList, pens) -> np.ndarray:
    """Luminance 0..1 of opaque inks laid pen after pen on white paper."""
    y = np.ones((strokes.height, strokes.width))
    for colour, _ in pens:
        c = pen_ink(strokes, colour)
        y = y - c * (y - np.mean(colour) / 255.0)
    return y


def band_means(a: np.ndarray, n: int) -> np.ndarray:
    return np.array([a[20:-20, 40 * i + 10 : 40 * i + 30].mean() for i in range(n)])


def test_light_pen_draws_light_tones_dark_pen_the_darks_and_the_tone_follows_the_ramp():
    greys = np.linspace(255, 0, 12).round()
    strokes = hatch_pens(ramp(greys), MM_PER_PX, PENS)
    grey, black = (band_means(pen_ink(strokes, c), len(greys)) for c in (GREY, BLACK))
    assert grey[1:4].min() > 0.1 and np.all(grey[1:4] > 3 * black[1:4])  # light: grey ink
    assert black[-1] > 0.8 and black[-1] > black[6] > black[3]  # the darks: black ink
    assert grey.max() < 0.87  # the grey pen never cross-hatches
    tone = band_means(seen(strokes, PENS), len(greys))
    assert np.all(np.diff(tone) < 0.0), tone  # darker band, darker copy
    assert np.abs(tone - greys / 255).max() < 0.06, (tone, greys / 255)


def test_two_pens_follow_a_photo_at_least_as_well_as_one():
    image = np.repeat(skimage.data.camera()[::2, ::2, None], 3, axis=2)
    photo = gaussian_filter(image[..., 0] / 255.0, 2.0)
    one = gaussian_filter(1 - ink_coverage(hatch_strokes(image, MM_PER_PX, 0.5), 4), 2.0)
    two = gaussian_filter(seen(hatch_pens(image, MM_PER_PX, PENS), PENS), 2.0)
    err_one, err_two = np.abs(one - photo).mean(), np.abs(two - photo).mean()
    assert err_two < 0.05 and err_two < err_one + 0.01, (err_one, err_two)
    assert np.corrcoef(two.ravel(), photo.ravel())[0, 1] > 0.95


def test_the_budget_holds_for_all_pens_together_and_the_lighter_ink_gives_way_first():
    image = np.repeat(skimage.data.camera()[::4, ::4, None], 3, axis=2)

    def grey_share(sl):
        only = StrokeList(
            sl.width, sl.height, sl.background, tuple(s for s in sl if s.colour == GREY)
        )
        return drawn_length_mm(only, MM_PER_PX) / drawn_length_mm(sl, MM_PER_PX)

    free = hatch_pens(image, MM_PER_PX, PENS)
    full = drawn_length_mm(free, MM_PER_PX)
    shares = [grey_share(free)]
    for part in (0.8, 0.4):
        held = hatch_pens(image, MM_PER_PX, PENS, max_length_mm=part * full)
        assert drawn_length_mm(held, MM_PER_PX) <= part * full
        assert BLACK in {s.colour for s in held}
        shares.append(grey_share(held))
    assert shares[0] > 0.3 and shares[0] > shares[1] > shares[2], shares


def test_a_profile_with_two_pens_hatches_with_both_and_pauses_to_change_them():
    from dataclasses import replace

    prof = replace(load_profile("pen-z"), pens=(Pen(GREY, 0.5), Pen(BLACK, 0.5)))
    image = ramp(np.linspace(240, 20, 4).round(), band=24, height=48)
    copy = hard_copy(tool_drawing(image, prof, scale=1.0), prof, scale=1.0)
    assert [s.index for s in copy.plan.steps if s.kind == "pen"] == [0, 1]
    assert copy.program.lines.count("M0") == 2
    preview = copy.preview(4.0).astype(float).mean(axis=2)
    tone = gaussian_filter(preview, 4.0)[16:-16].reshape(preview.shape[0] - 32, 4, -1)
    tone = tone[:, :, 16:-16].mean(axis=(0, 2))
    assert np.all(np.diff(tone) < -15), tone  # the preview darkens band by band


@pytest.mark.parametrize(
    ("pens", "message"),
    [([], "at least one"), ([((255, 255, 255), 0.5), (BLACK, 0.5)], "pen 1's ink")],
)
def test_bad_pens_are_named(pens, message):
    with pytest.raises(InputError, match=message):
        hatch_pens(np.zeros((8, 8, 3), np.uint8), MM_PER_PX, pens)
