"""Palette painting for a brush plotter: only well colours, the tool's widths, the reload length,
and colours chosen by what the copy shows (flat patches in their own wells, grey as a density)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import skia
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from skimage import data

from engine.errors import InputError
from engine.hardcopy.palette import palette_strokes
from engine.painting.strokes import stroke_list_hash
from tests.hardcopy_support import BRUSH_Z_WELLS

# a 3:2 image fitted to brush-z's 340 x 280 mm drawable canvas is 340 mm wide
COFFEE = cv2.resize(data.coffee(), (240, 160), interpolation=cv2.INTER_AREA)
COFFEE_MM_PER_PX = 340.0 / 240


def render(strokes, mm_per_px: float, px_per_mm: float = 4.0) -> np.ndarray:
    """The strokes as opaque round-capped marks on their background, (h, w, 3) uint8."""
    k = mm_per_px * px_per_mm
    w, h = round(strokes.width * k), round(strokes.height * k)
    canvas = np.zeros((h, w, 4), np.uint8)
    canvas[..., :3] = strokes.background
    canvas[..., 3] = 255
    surface = skia.Surface(canvas, colorType=skia.kRGBA_8888_ColorType)
    with surface as c:
        for s in strokes:
            paint = skia.Paint(
                Color=skia.Color(*s.colour),
                AntiAlias=True,
                Style=skia.Paint.kStroke_Style,
                StrokeCap=skia.Paint.kRound_Cap,
            )
            p, wd = s.points * k, s.widths * k
            if len(p) == 1:
                paint.setStyle(skia.Paint.kFill_Style)
                c.drawCircle(float(p[0, 0]), float(p[0, 1]), float(wd[0]) / 2, paint)
            for i in range(len(p) - 1):
                paint.setStrokeWidth(float(wd[i] + wd[i + 1]) / 2)
                c.drawLine(*map(float, (*p[i], *p[i + 1])), paint)
    return canvas[..., :3].copy()


def stroke_lengths_mm(strokes, mm_per_px: float) -> np.ndarray:
    return np.array([mm_per_px * np.hypot(*np.diff(s.points, axis=0).T).sum() for s in strokes])


@pytest.fixture(scope="module")
def coffee_strokes():
    return palette_strokes(COFFEE, COFFEE_MM_PER_PX, BRUSH_Z_WELLS, reload_length_mm=250.0)


def test_only_well_colours_and_the_paper_left_bare(coffee_strokes):
    wells = {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}
    colours = {s.colour for s in coffee_strokes}
    assert colours <= wells
    assert len(colours) >= 3  # a photo of a brown table and a red cup needs several
    assert coffee_strokes.background == (255, 255, 255)
    assert (coffee_strokes.width, coffee_strokes.height) == (240, 160)


def test_widths_within_the_brush_range_at_the_mm_scale(coffee_strokes):
    widths_mm = np.concatenate([s.widths for s in coffee_strokes]) * COFFEE_MM_PER_PX
    slack = 1e-3 * COFFEE_MM_PER_PX  # widths are stored to 1/1000 px
    assert widths_mm.min() >= 0.5 - slack
    assert widths_mm.max() <= 10.0 + slack
    # both ends of the range are used: wide marks for large areas, narrow ones for tone
    assert widths_mm.max() > 5.0 and widths_mm.min() < 1.0


def test_strokes_no_longer_than_the_reload_length(coffee_strokes):
    lengths = stroke_lengths_mm(coffee_strokes, COFFEE_MM_PER_PX)
    assert lengths.max() <= 250.0 + 1e-6
    short = palette_strokes(COFFEE, COFFEE_MM_PER_PX, BRUSH_Z_WELLS, reload_length_mm=40.0)
    assert stroke_lengths_mm(short, COFFEE_MM_PER_PX).max() <= 40.0 + 1e-6


def test_deterministic_across_runs(coffee_strokes):
    again = palette_strokes(COFFEE.copy(), COFFEE_MM_PER_PX, BRUSH_Z_WELLS.copy())
    assert stroke_list_hash(again) == stroke_list_hash(coffee_strokes)


def test_the_copy_looks_like_the_photo(coffee_strokes):
    """Seen from a metre (both blurred by 1 mm), the copy is closer to the photo than every
    pixel in its nearest well colour is."""
    copy = render(coffee_strokes, COFFEE_MM_PER_PX).astype(np.float64)
    photo = cv2.resize(COFFEE, copy.shape[1::-1], interpolation=cv2.INTER_AREA).astype(float)
    pal = np.vstack([BRUSH_Z_WELLS, [[255, 255, 255]]]).astype(float)
    nearest = pal[np.argmin(((photo[:, :, None] - pal) ** 2).sum(-1), -1)]

    def mse(a):
        return np.mean(
            (cv2.GaussianBlur(a, (0, 0), 4.0) - cv2.GaussianBlur(photo, (0, 0), 4.0)) ** 2
        )

    assert mse(copy) < 0.7 * mse(nearest)


def test_a_smaller_budget_paints_less(coffee_strokes):
    full = stroke_lengths_mm(coffee_strokes, COFFEE_MM_PER_PX).sum()
    budget = 0.6 * full
    less = palette_strokes(COFFEE, COFFEE_MM_PER_PX, BRUSH_Z_WELLS, max_drawn_mm=budget)
    assert stroke_lengths_mm(less, COFFEE_MM_PER_PX).sum() <= budget


def test_a_finer_pitch_paints_its_rows_that_far_apart_and_more_of_them(coffee_strokes):
    def row_pitch_mm(strokes) -> float:  # each top-layer stroke starts at a row's centre
        starts = sorted({round(float(s.points[0, 1]), 3) for s in strokes if s.layer})
        return float(np.diff(starts).min()) * COFFEE_MM_PER_PX

    finer = palette_strokes(
        COFFEE, COFFEE_MM_PER_PX, BRUSH_Z_WELLS, reload_length_mm=250.0, pitch_mm=1.5
    )
    height_mm = COFFEE.shape[0] * COFFEE_MM_PER_PX
    assert row_pitch_mm(finer) == pytest.approx(height_mm / round(height_mm / 1.5), abs=1e-3)
    assert row_pitch_mm(coffee_strokes) == pytest.approx(height_mm / round(height_mm / 2.0), 1e-3)
    top = [
        stroke_lengths_mm([s for s in sl if s.layer], COFFEE_MM_PER_PX).sum()
        for sl in (coffee_strokes, finer)
    ]
    assert top[1] > 1.15 * top[0]  # a third more rows, mostly painted
    assert {s.colour for s in finer} <= {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}


def test_a_higher_vertical_cost_paints_fewer_longer_strokes_that_still_look_alike(coffee_strokes):
    """Colours that must agree from row to row run on: fewer strokes for the same rows, still
    in well colours, within the reload length, and seen from a metre still closer to the photo
    than every pixel in its nearest well colour is."""
    joined = palette_strokes(
        COFFEE, COFFEE_MM_PER_PX, BRUSH_Z_WELLS, reload_length_mm=250.0, vertical_cost=3000.0
    )
    assert len(joined) < 0.95 * len(coffee_strokes)
    wells = {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}
    assert {s.colour for s in joined} <= wells
    assert stroke_lengths_mm(joined, COFFEE_MM_PER_PX).max() <= 250.0 + 1e-6
    size = render(coffee_strokes, COFFEE_MM_PER_PX).shape[1::-1]
    photo = cv2.resize(COFFEE, size, interpolation=cv2.INTER_AREA).astype(np.float64)

    pal = np.vstack([BRUSH_Z_WELLS, [[255, 255, 255]]]).astype(float)
    nearest = pal[np.argmin(((photo[:, :, None] - pal) ** 2).sum(-1), -1)]

    def mse(a):
        return np.mean(
            (cv2.GaussianBlur(a, (0, 0), 4.0) - cv2.GaussianBlur(photo, (0, 0), 4.0)) ** 2
        )

    assert mse(render(joined, COFFEE_MM_PER_PX).astype(np.float64)) < 0.7 * mse(nearest)


def test_flat_patches_of_two_well_colours_are_painted_in_their_own_wells():
    red, blue = BRUSH_Z_WELLS[2], BRUSH_Z_WELLS[4]
    img = np.empty((60, 120, 3), np.uint8)
    img[:, :60] = red
    img[:, 60:] = blue
    mm = 1.0
    sl = palette_strokes(img, mm, BRUSH_Z_WELLS)
    copy = render(sl, mm).astype(int)
    h, w = copy.shape[:2]
    # inside each patch (away from the seam and the edge) the copy is that patch's well colour
    left = copy[h // 8 : -h // 8, w // 16 : w // 2 - w // 16]
    right = copy[h // 8 : -h // 8, w // 2 + w // 16 : -w // 16]
    assert np.abs(left - red).max(-1).mean() < 3
    assert np.abs(right - blue).max(-1).mean() < 3
    for s in sl:
        x = s.points[:, 0]
        if x.max() < 55:
            assert s.colour == tuple(red)
        if x.min() > 65:
            assert s.colour == tuple(blue)


def test_mid_grey_with_only_black_and_white_is_a_density_of_black():
    wells = np.array([[0, 0, 0], [255, 255, 255]], np.uint8)
    shades = {}
    for level in (0, 128, 200, 255):
        img = np.full((40, 80, 3), level, np.uint8)
        sl = palette_strokes(img, 1.0, wells)
        copy = render(sl, 1.0)
        inner = copy[16:-16, 16:-16].astype(float)
        shades[level] = inner.mean()
        if level == 255:
            assert len(sl) == 0  # paper is left bare
    # black where the photo is black, bare paper where it is white, a density in between
    assert shades[0] < 10 and shades[255] == 255
    assert 0.25 * 255 < shades[128] < 0.75 * 255
    assert shades[128] < shades[200] < 255
    assert abs(shades[128] - 128) < 30


@settings(max_examples=15, deadline=None)
@given(
    img=arrays(np.uint8, st.tuples(st.integers(1, 24), st.integers(1, 24), st.just(3))),
    mm=st.floats(0.3, 4.0),
    reload=st.floats(5.0, 300.0),
)
def test_invariants_on_any_image(img, mm, reload):
    sl = palette_strokes(img, mm, BRUSH_Z_WELLS, reload_length_mm=reload)
    wells = {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}
    for s in sl:
        assert s.colour in wells
        assert np.all(s.widths * mm >= 0.5 - 1e-3 * mm)
        assert np.all(s.widths * mm <= 10.0 + 1e-3 * mm)
        assert np.all(s.points >= -1e-3) and np.all(s.points[:, 0] <= img.shape[1] + 1e-3)
        assert np.all(s.points[:, 1] <= img.shape[0] + 1e-3)
    if len(sl):
        assert stroke_lengths_mm(sl, mm).max() <= reload + 1e-6


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"image": np.zeros((4, 4), np.uint8)}, "image"),
        ({"image": np.zeros((4, 4, 3), np.float32)}, "image"),
        ({"mm_per_px": 0.0}, "mm_per_px"),
        ({"wells": np.zeros((0, 3), np.uint8)}, "wells"),
        ({"width_range_mm": (2.0, 1.0)}, "width_range_mm"),
        ({"reload_length_mm": 0.0}, "reload_length_mm"),
        ({"vertical_cost": -1.0}, "vertical_cost"),
        ({"vertical_cost": float("nan")}, "vertical_cost"),
        ({"pitch_mm": 0.0}, "pitch_mm"),
        ({"pitch_mm": float("inf")}, "pitch_mm"),
    ],
)
def test_bad_input_is_refused_with_the_field_named(kwargs, word):
    args = {"image": np.zeros((4, 4, 3), np.uint8), "mm_per_px": 1.0, "wells": BRUSH_Z_WELLS}
    args.update(kwargs)
    with pytest.raises(InputError, match=word):
        palette_strokes(**args)


def test_the_plan_dips_little_more_often_than_the_painted_length_needs(coffee_strokes):
    """Strokes use up their dip (a run that does not fit gives a stroke the part that does) and
    the plan fills the paint left with short strokes nearby: coffee on brush-z dips at most 12 %
    more often than its painted length over the reload length, plus one dip per colour group."""
    from devices.plan import build_plan
    from devices.profiles import load_profile

    prof = load_profile("brush-z")
    plan = build_plan(coffee_strokes, prof)
    needed = plan.stats["drawn_mm"] / prof.reload_length
    groups = len({(s.layer, s.colour) for s in coffee_strokes})
    assert plan.stats["reloads"] <= 1.12 * needed + groups


def test_a_flat_patch_of_a_well_colour_shows_no_hairlines_of_paper_as_plotted():
    """Marks that cover their whole band overlap the next a little, so the G-code (widths
    within its Z tolerance) leaves no line of bare paper in a flat black patch."""
    from devices.adapter import adapter_for
    from devices.plan import build_plan
    from devices.preview import as_plotted
    from devices.profiles import load_profile

    prof = load_profile("brush-z")
    img = np.full((60, 100, 3), BRUSH_Z_WELLS[0], np.uint8)
    plan = build_plan(palette_strokes(img, 1.0, BRUSH_Z_WELLS), prof, scale=1.0)
    copy = as_plotted(plan, adapter_for(prof).emit(plan)).astype(float)
    inner = copy[40:-40, 40:-40]  # 4 px/mm, 10 mm in from the edges
    assert np.abs(inner - BRUSH_Z_WELLS[0]).max() <= 3


def test_turns_between_rows_narrow_to_the_finest_mark(monkeypatch):
    """A back-and-forth stroke turns into the next row at the brush's narrowest mark, so a flat
    mid-grey patch (black at a density) is not outlined at its row ends by bars as wide as the
    marks: as plotted and seen from a metre, its end strips differ less from its middle than
    with turns at the marks' width."""
    import engine.hardcopy.palette as palette
    from devices.adapter import adapter_for
    from devices.plan import build_plan
    from devices.preview import as_plotted
    from devices.profiles import load_profile

    prof = load_profile("brush-z")
    img = np.full((60, 100, 3), 150, np.uint8)  # 100 x 60 mm at 1 mm/px

    def painted(taper_mm):
        monkeypatch.setattr(palette, "TURN_TAPER_MM", taper_mm)
        strokes = palette_strokes(img, 1.0, BRUSH_Z_WELLS)
        plan = build_plan(strokes, prof, scale=1.0)
        copy = as_plotted(plan, adapter_for(prof).emit(plan)).astype(float).mean(2)
        seen = cv2.GaussianBlur(copy, (0, 0), 4.0)[40:-40]  # sigma 1 mm at 4 px/mm
        middle = seen[:, 40:-40].mean()
        ends = np.r_[seen[:, :12].mean(), seen[:, -12:].mean()]  # 3 mm at each end
        return strokes, np.abs(ends - middle).max()

    strokes, narrow = painted(palette.TURN_TAPER_MM)
    _, wide = painted(0.0)
    turn_widths = [
        w
        for s in strokes
        if s.layer == 1
        for (_, y), w in zip(s.points, s.widths, strict=True)
        if abs((y / 2.0) % 1.0 - 0.5) > 0.05  # off every row's centre line (rows 2 mm apart)
    ]
    assert turn_widths and np.allclose(turn_widths, 0.5)  # the narrowest mark, 0.5 mm
    assert narrow < wide - 1.0


def _swept(points: np.ndarray, widths: np.ndarray, x0: float, x1: float, y: float, k=50):
    """(columns,) mm² a round brush along ``points`` (N, 2) mm, widths (N,) mm linear between
    them, covers in each 1 mm column from x0 to x1 of the band y +- 3 mm (a 1/k mm grid)."""
    ys, xs = np.mgrid[y - 3 : y + 3 : 1 / k, x0 : x1 : 1 / k] + 0.5 / k
    inside = np.zeros(xs.shape, bool)
    for (pa, pb), (wa, wb) in zip(
        zip(points[:-1], points[1:], strict=True),
        zip(widths[:-1], widths[1:], strict=True),
        strict=True,
    ):
        n = max(2, int(np.hypot(*(pb - pa)) * k * 2))
        for t in np.linspace(0.0, 1.0, n):
            c, r = pa + t * (pb - pa), (wa + t * (wb - wa)) / 2
            if x0 - r <= c[0] <= x1 + r:
                inside |= (xs - c[0]) ** 2 + (ys - c[1]) ** 2 <= r * r
    return inside.reshape(inside.shape[0], -1, k).sum(axis=(0, 2)) / k / k


def test_a_width_step_along_a_row_paints_each_side_what_it_asks():
    # dark | light grey: black row marks, wide then narrow; a round brush tapering between
    # the cells' centres would paint the first light cell as if dark
    img = np.full((12, 40, 3), 190, np.uint8)
    img[:, :20] = 40
    sl = palette_strokes(img, 1.0, BRUSH_Z_WELLS)
    y = 7.0  # a top-layer row's centre near the middle (rows 2 mm apart)
    on_row = [
        (s.points[sel], s.widths[sel])
        for s in sl
        if s.layer == 1 and (sel := np.abs(s.points[:, 1] - y) < 1e-6).sum() > 2
    ]
    assert len(on_row) == 1
    pts, wid = on_row[0]
    order = np.argsort(pts[:, 0])
    wide, narrow = np.interp([10.0, 30.0], pts[order, 0], wid[order])
    assert wide - narrow >= 1.0
    cols = _swept(pts, wid, 16.0, 24.0, y)
    asked = np.r_[np.full(4, wide), np.full(4, narrow)]
    assert abs(cols.sum() - asked.sum()) <= 0.03 * asked.sum()
    assert cols[4] - narrow <= 0.12  # the first light cell (a taper painted it +0.3 mm²)
