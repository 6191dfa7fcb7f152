"""Hatching for one pen (engine.hardcopy.hatch): the tone it draws, its geometry, its errors."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import InputError
from engine.hardcopy import hatch_strokes
from engine.hardcopy.hatch import PlotPace, level_fractions
from engine.hardcopy.tone import drawn_length_mm, ink_coverage, target_coverage
from engine.painting.strokes import Stroke, StrokeList

MM_PER_PX = 0.5
PEN_MM = 0.5


def ink(strokes) -> np.ndarray:
    return ink_coverage(strokes, supersample=8)


def ramp(levels: np.ndarray, band: int = 40, height: int = 100) -> np.ndarray:
    """Vertical bands of the grey ``levels`` (0-255), ``band`` px wide each."""
    row = np.repeat(np.asarray(levels, np.uint8), band)
    return np.repeat(np.repeat(row[None, :, None], height, axis=0), 3, axis=2)


def test_coverage_rises_monotonically_on_a_grey_ramp_and_matches_the_tone():
    greys = np.linspace(255, 0, 12).round()
    strokes = hatch_strokes(ramp(greys), MM_PER_PX, PEN_MM)
    cover = ink(strokes)
    # each band's middle, away from its neighbours' and the frame's influence
    bands = np.array([cover[20:-20, 40 * i + 10 : 40 * i + 30].mean() for i in range(len(greys))])
    assert np.all(np.diff(bands) > 0.01), bands
    want = 1 - greys / 255
    # up to the darkest two levels of 83 % can give (1 - 0.17^2 = 0.97), the tone is matched
    reachable = want <= 0.9
    assert np.abs(bands - want)[reachable].max() < 0.05, (bands, want)
    assert bands[0] < 0.01  # white paper stays bare
    assert bands[-1] > 0.9


def test_coverage_of_a_photo_follows_it_after_a_blur():
    image = skimage.data.camera()[::2, ::2]
    rgb = np.repeat(image[..., None], 3, axis=2)
    strokes = hatch_strokes(rgb, MM_PER_PX, PEN_MM)
    from scipy.ndimage import gaussian_filter

    seen = gaussian_filter(1 - ink(strokes), 2.0)  # sigma 1 mm
    photo = gaussian_filter(image / 255.0, 2.0)
    assert np.corrcoef(seen.ravel(), photo.ravel())[0, 1] > 0.95
    assert np.abs(seen - photo).mean() < 0.06


def test_lines_are_long_and_levels_cross():
    strokes = hatch_strokes(ramp([100] * 5), MM_PER_PX, PEN_MM)
    lengths = [np.hypot(*np.diff(s.points, axis=0).T).sum() * MM_PER_PX for s in strokes]
    # 100 x 200 px = 50 x 100 mm at about half coverage: metres of line in few paths
    assert sum(lengths) > 3000
    assert np.mean(lengths) > 40 * PEN_MM
    assert {s.segment for s in strokes} == {0}  # one level holds this grey
    # darker than one level can give: the second level crosses the first
    dark = hatch_strokes(ramp([20] * 5), MM_PER_PX, PEN_MM)
    for level, angle in ((0, 45.0), (1, 135.0)):
        d = np.concatenate([np.diff(s.points, axis=0) for s in dark if s.segment == level])
        long = np.hypot(*d.T) > 10  # runs, not the links between them
        assert long.sum() > 20
        off = (np.degrees(np.arctan2(d[long, 1], d[long, 0])) - angle + 90) % 180 - 90
        assert np.abs(off).max() < 0.5


def test_white_image_draws_nothing_and_pen_colour_sets_the_tone():
    white = np.full((40, 60, 3), 255, np.uint8)
    assert len(hatch_strokes(white, MM_PER_PX, PEN_MM)) == 0
    grey = np.full((60, 80, 3), 128, np.uint8)
    black_pen = ink(hatch_strokes(grey, MM_PER_PX, PEN_MM))[10:-10, 10:-10].mean()
    grey_pen = ink(hatch_strokes(grey, MM_PER_PX, PEN_MM, pen_colour=(60, 60, 60)))
    # a lighter ink must cover more to give the same grey
    assert grey_pen[10:-10, 10:-10].mean() > black_pen + 0.1


def test_level_fractions_stack_to_the_coverage():
    cover = np.linspace(0, 1, 51)
    fr = level_fractions(cover, np.array([0.8, 0.8]))
    got = 1 - (1 - 0.8 * fr[0]) * (1 - 0.8 * fr[1])
    reachable = cover <= 0.96  # 1 - 0.2^2
    assert np.allclose(got[reachable], cover[reachable])
    assert np.allclose(got[~reachable], 0.96)
    assert np.all(fr[1][cover <= 0.8] == 0)  # the second level only where the first is full


def test_deterministic():
    image = skimage.data.coffee()[::3, ::3]
    a = hatch_strokes(image, 0.7, PEN_MM)
    b = hatch_strokes(image.copy(), 0.7, PEN_MM)
    assert a.canonical_bytes() == b.canonical_bytes()


@settings(max_examples=25, deadline=None)
@given(
    h=st.integers(1, 40),
    w=st.integers(1, 40),
    seed=st.integers(0, 2**16),
    mm_per_px=st.floats(0.2, 2.0),
    pen=st.floats(0.2, 1.0),
    angle=st.floats(-180, 180),
)
def test_points_inside_the_image_widths_the_pen(h, w, seed, mm_per_px, pen, angle):
    image = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    strokes = hatch_strokes(image, mm_per_px, pen, (10, 20, 30), angles=(angle, angle + 90))
    assert (strokes.width, strokes.height) == (w, h)
    for s in strokes:
        assert np.all(s.points >= 0) and np.all(s.points[:, 0] <= w) and np.all(s.points[:, 1] <= h)
        assert np.all(s.widths == round(pen / mm_per_px, 3))
        assert s.colour == (10, 20, 30)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"pen_width_mm": 0.0}, "pen_width_mm"),
        ({"mm_per_px": -1.0}, "mm_per_px"),
        ({"pitch_mm": 0.3}, "pitch_mm"),
        ({"pen_colour": (255, 255, 255)}, "not darker"),
        ({"angles": ()}, "angles"),
        ({"image": np.zeros((4, 4), np.uint8)}, "(H, W, 3)"),
    ],
)
def test_bad_input_is_named(kwargs, message):
    args = {"image": np.zeros((8, 8, 3), np.uint8), "mm_per_px": 0.5, "pen_width_mm": 0.5}
    args.update(kwargs)
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        hatch_strokes(**args)


def test_target_coverage_of_paper_and_ink():
    px = np.array([[[255, 255, 255], [0, 0, 0], [128, 128, 128]]], np.uint8)
    c = target_coverage(px)
    assert c[0, 0] == 0 and c[0, 1] == 1 and abs(c[0, 2] - (1 - 128 / 255)) < 1e-9


def test_a_time_limit_trades_even_tone_for_fewer_paths():
    image = np.repeat(skimage.data.camera()[::2, ::2, None], 3, axis=2)
    free = hatch_strokes(image, MM_PER_PX, PEN_MM)
    roomy = PlotPace(seconds=1e9, mm_per_s=50.0, s_per_path=0.5, s_per_run=0.1)
    assert hatch_strokes(image, MM_PER_PX, PEN_MM, pace=roomy).canonical_bytes() == (
        free.canonical_bytes()
    )
    counts = []
    for seconds in (1500.0, 1000.0, 1.0):
        pace = PlotPace(seconds, 50.0, 0.5, 0.1)
        counts.append(len(hatch_strokes(image, MM_PER_PX, PEN_MM, pace=pace)))
    assert len(free) >= counts[0] >= counts[1] >= counts[2]
    assert counts[2] < 0.6 * len(free)  # the quickest tried: long links, less error along lines
    # unlimited, this one takes about 1,630 s by the pace's own estimate (drawn length, paths
    # and runs of the result); held to 1,200 s it fits
    tight = hatch_strokes(image, MM_PER_PX, PEN_MM, pace=PlotPace(1200.0, 50.0, 0.5, 0.1))
    drawn = sum(np.hypot(*np.diff(s.points, axis=0).T).sum() for s in tight) * MM_PER_PX
    runs = sum(len(s.points) // 2 for s in tight)
    assert drawn / 50.0 + 0.5 * len(tight) + 0.1 * runs <= 1200.0


def test_ink_coverage_of_a_known_line():
    line = Stroke.make(np.array([[10.0, 20.0], [90.0, 20.0]]), np.full(2, 2.0), (0, 0, 0))
    c = ink_coverage(StrokeList(100, 40, (255, 255, 255), (line,)), supersample=8)
    assert abs(c.sum() - (80 * 2 + np.pi)) < 1.5  # the line's area and its two round caps
    assert np.all(c[19:21, 12:88] == 1) and c[17, 50] == 0 and c[22, 50] == 0


@pytest.mark.parametrize("width", [0.5, 0.89, 1.0, 2.0])
@pytest.mark.parametrize("length", [0.0, 0.7, 3.0])
def test_ink_coverage_of_dots_and_short_dashes_is_their_area(width, length):
    # a dash shorter than the pen is mostly its round caps: a disc of the pen's width at
    # length 0, which the pen lays however few cells the tone asked for
    start = np.array([20.3, 20.6])
    dash = Stroke.make(
        np.array([start, start + length / np.sqrt(2.0)]), np.full(2, width), (0,) * 3
    )
    c = ink_coverage(StrokeList(40, 40, (255, 255, 255), (dash,)))
    # drawn 8 to 16 whole pixels to the pen's width: within 12 % of its area
    assert c.sum() == pytest.approx(width * length + np.pi * width**2 / 4, rel=0.12)


def test_hatching_counts_the_ink_of_strokes_drawn_under_it():
    grey = np.full((80, 120, 3), 128, np.uint8)
    # lines 1 px wide every 4 px over the left half: a quarter of it inked already
    rows = np.arange(2.0, 80.0, 4.0)
    lines = tuple(
        Stroke.make(np.array([[0.0, y], [60.0, y]]), np.full(2, 1.0), (0, 0, 0)) for y in rows
    )
    under = StrokeList(120, 80, (255, 255, 255), lines)
    drawn = ink(under)
    assert abs(drawn[:, :56].mean() - 0.25) < 0.02
    alone = ink(hatch_strokes(grey, MM_PER_PX, PEN_MM))
    over = ink(hatch_strokes(grey, MM_PER_PX, PEN_MM, under=under))
    both = 1 - (1 - over) * (1 - drawn)
    left, right = (slice(8, -8), slice(8, 52)), (slice(8, -8), slice(68, -8))
    want = 1 - 128 / 255
    # together they give the grey where the lines are, as the hatching alone does elsewhere
    assert abs(both[left].mean() - want) < 0.04, both[left].mean()
    assert abs(over[right].mean() - alone[right].mean()) < 0.03
    assert over[left].mean() < alone[left].mean() - 0.1
    with pytest.raises(InputError, match="under"):
        hatch_strokes(grey, MM_PER_PX, PEN_MM, under=StrokeList(10, 10, (255, 255, 255), ()))


def _blurred_ink(strokes, mm_per_px: float) -> np.ndarray:
    """Ink coverage seen from a metre (Gaussian of 1 mm), 10 mm of margin cut off."""
    from scipy.ndimage import gaussian_filter

    margin = int(round(10.0 / mm_per_px))
    c = gaussian_filter(ink_coverage(strokes), 1.0 / mm_per_px)
    return c[margin:-margin, margin:-margin]


@pytest.mark.parametrize("grey", [230, 215, 190, 150])
def test_a_flat_grey_reads_as_an_even_tone(grey):
    # error diffusion along the lines left blurred std 0.016-0.036 on these greys (clumped
    # dashes); the staggered screen is flat to under 0.012 at the wanted mean
    mm = 0.25
    strokes = hatch_strokes(np.full((240, 240, 3), grey, np.uint8), mm, PEN_MM)
    seen = _blurred_ink(strokes, mm)
    assert abs(seen.mean() - (1 - grey / 255)) < 0.012, seen.mean()
    assert seen.std() < 0.012, seen.std()


def test_a_time_limit_takes_longer_dashes_with_fewer_lifts_per_metre():
    mm = 0.25
    image = np.full((240, 240, 3), 150, np.uint8)
    free = hatch_strokes(image, mm, PEN_MM)
    pace = PlotPace(seconds=1.0, mm_per_s=50.0, s_per_path=0.5, s_per_run=0.1)
    quick = hatch_strokes(image, mm, PEN_MM, pace=pace)
    per_m = [len(s) / (drawn_length_mm(s, mm) / 1000) for s in (free, quick)]
    assert per_m[1] < 0.75 * per_m[0], per_m
    # the quickest tried (error diffusion, long light links) keeps the grey's mean, less evenly
    seen = _blurred_ink(quick, mm)
    assert abs(seen.mean() - (1 - 150 / 255)) < 0.02 and seen.std() < 0.04, seen.std()
