"""The painting pipeline on images whose answer is known, the stroke format and the config."""

from __future__ import annotations

import json

import numpy as np
import pytest
import skimage.data
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import InputError
from engine.painting import PaintConfig, StrokeList, enhance, paint, stroke_list_hash
from engine.painting.segmentation import segment_luminance, thresholds

# The thesis's strokes alone: no strokes for leftovers, no pruning, box-sampled colours (the
# economy steps on top of them are tested in test_painting_economy).
THESIS = {"cover_residuals": False, "prune": False, "colour_sampling": "boxes"}


def bar_image(width: int, top: int = 18) -> np.ndarray:
    img = np.full((48, 120, 3), 30, np.uint8)
    img[top : top + width, 12:108] = (220, 180, 120)
    return img


@pytest.mark.parametrize("grouping", ["moments", "cones"])
@pytest.mark.parametrize("width", [5, 9, 13])
def test_bar_becomes_one_stroke_along_its_axis_with_its_width(grouping, width):
    img = bar_image(width)
    # width_scale 1: the stroke list's widths are then the medial widths themselves (the
    # default paints 1.5 times wider to overlap neighbours). The thesis's strokes alone (the
    # leftover pieces would get strokes of their own: the corners a cone stroke stops short of).
    strokes = paint(img, PaintConfig(levels=12, grouping=grouping, width_scale=1.0, **THESIS))
    labels = segment_luminance(img, 12)
    bar_id = labels[18 + width // 2, 60]
    bar = [s for s in strokes if s.segment == bar_id]
    assert len(bar) == 1
    s = bar[0]
    axis_y = 18 + width / 2
    assert np.abs(s.points[:, 1] - axis_y).max() <= 1.0
    assert abs(float(np.median(s.widths)) - width) <= 1.0
    # Along the bar: from near one end to near the other (12..108).
    assert s.points[:, 0].min() <= 12 + width and s.points[:, 0].max() >= 108 - width
    assert s.colour == (220, 180, 120)
    wide = paint(img, PaintConfig(levels=12, grouping=grouping, **THESIS))
    (w15,) = [s for s in wide if s.segment == bar_id]
    assert abs(float(np.median(w15.widths)) - 1.5 * float(np.median(s.widths))) <= 0.01
    # A wider brush reaches further past the ridge's ends (its round tip grows over its half
    # width), on the same axis.
    assert np.abs(w15.points[:, 1] - axis_y).max() <= 1.0
    if grouping == "moments":
        assert w15.points[:, 0].min() < s.points[:, 0].min() - 0.5
        assert w15.points[:, 0].max() > s.points[:, 0].max() + 0.5


def noisy_band(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A wavy band 18 px wide whose boundary is jittered pixel by pixel (thesis Fig. 6.2)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:80, :160]
    centre = 40 + 10 * np.sin(xx / 25.0)
    half = 9 + rng.integers(-3, 4, size=yy.shape) * 0.7
    labels = (np.abs(yy - centre) < half).astype(np.int32)
    img = np.full((80, 160, 3), 60, np.uint8)
    img[labels == 1] = (200, 150, 90)
    return img, labels


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_grouping_cuts_the_stroke_count_of_a_noisy_region(seed):
    img, labels = noisy_band(seed)

    def count(grouping: str) -> int:
        cfg = PaintConfig(source="regions", grouping=grouping, **THESIS)
        return sum(s.segment == 1 for s in paint(img, cfg, region_labels=labels))

    ungrouped, grouped = count("none"), count("moments")
    assert ungrouped >= 25
    assert grouped * 3 <= ungrouped
    assert count("cones") < ungrouped


def test_thresholds_follow_the_recursive_formula():
    t = thresholds(12, 0.01)[::-1]  # ascending I_1..I_11
    r = (1 / 0.01) ** (1 / 12)
    assert np.allclose(t[1:] / t[:-1], r)
    assert np.isclose(t[0], 0.01 * r) and np.isclose(t[-1] * r, 1.0)


def test_flood_fill_segments_bands_and_recycles_small_regions():
    img = np.zeros((40, 120, 3), np.uint8)
    for k, v in enumerate((40, 90, 150, 230)):  # four stripes, four grey levels apart
        img[:, 30 * k : 30 * (k + 1)] = v
    img[5:8, 5:8] = 255  # 9 px speck: under 25 px, recycled into its dark stripe
    img[20:26, 5:11] = 255  # 36 px speck: a segment of its own
    labels = segment_luminance(img, 12, min_region=25)
    assert len(np.unique(labels)) == 5
    assert labels[6, 6] == labels[30, 20]
    assert labels[22, 7] != labels[30, 20]
    for k in range(4):
        assert len(np.unique(labels[30:, 30 * k : 30 * (k + 1)])) == 1
    # Brightest band first (the light stripe and the speck share it: raster order), then the
    # other stripes from light to dark.
    assert labels[0, 100] == 1 and labels[22, 7] == 2 and labels[0, 70] == 3
    assert labels[0, 40] == 4 and labels[0, 10] == 5
    assert np.bincount(labels.ravel())[1:].min() >= 25


def test_small_pockets_join_a_neighbouring_segment():
    img = skimage.data.coffee()[::6, ::6]
    labels = segment_luminance(img, 12, min_region=25)
    assert labels.min() >= 1
    assert np.bincount(labels.ravel())[1:].min() >= 25


def test_more_levels_give_more_segments_and_strokes():
    img = skimage.data.astronaut()[::8, ::8]
    counts = [len(paint(img, PaintConfig(levels=n))) for n in (6, 24)]
    assert counts[0] < counts[1]


def test_paint_is_deterministic_and_round_trips_json():
    img = skimage.data.chelsea()[::4, ::4]
    cfg = PaintConfig(levels=24)
    a, b = paint(img, cfg), paint(img.copy(), cfg)
    assert a == b and stroke_list_hash(a) == stroke_list_hash(b)
    doc = json.loads(json.dumps(a.to_json()))
    back = StrokeList.from_json(doc)
    assert back == a and back.canonical_bytes() == a.canonical_bytes()
    assert doc["format"] == "brushgraph-strokes" and doc["version"] == 1
    for s in doc["strokes"]:
        assert len(s["points"]) == len(s["widths"])
        q = max(1, len(s["widths"]) // 3)
        assert np.mean(s["widths"][:q]) >= np.mean(s["widths"][-q:])  # widest end first
    assert stroke_list_hash(paint(img, cfg.replace(levels=25))) != stroke_list_hash(a)


def test_strokes_stay_on_the_canvas_and_are_sane():
    img = skimage.data.coffee()[::5, ::5]
    h, w = img.shape[:2]
    for grouping in ("cones", "moments"):  # moment strokes' ends reach out: clipped at the edge
        for s in paint(img, PaintConfig(levels=16, grouping=grouping)):
            assert (s.points[:, 0] >= 0).all() and (s.points[:, 0] <= w).all()
            assert (s.points[:, 1] >= 0).all() and (s.points[:, 1] <= h).all()
    for s in paint(img, PaintConfig(levels=16, grouping="cones")):
        assert (s.widths > 0).all()


def test_regions_source_paints_the_given_labels_with_their_ids():
    img = np.zeros((60, 90, 3), np.uint8)
    labels = np.zeros((60, 90), np.int32)
    labels[:, 30:60] = 7
    labels[:, 60:] = 42
    img[labels == 0] = (200, 30, 30)
    img[labels == 7] = (30, 200, 30)
    img[labels == 42] = (30, 30, 200)
    sl = paint(img, PaintConfig(source="regions", **THESIS), region_labels=labels)
    assert {s.segment for s in sl} == {0, 7, 42}
    for s in sl:
        expected = img[labels == s.segment][0]
        assert np.abs(np.array(s.colour) - expected).max() <= 2
    with pytest.raises(InputError, match="region labels"):
        paint(img, PaintConfig(source="regions"))
    with pytest.raises(InputError, match="shape"):
        paint(img, PaintConfig(source="regions"), region_labels=labels[:10])


def test_enhance_adds_strokes_on_a_later_layer_inside_the_mask():
    img = skimage.data.astronaut()[::6, ::6]
    cfg = PaintConfig(levels=8)
    base = paint(img, cfg)
    mask = np.zeros(img.shape[:2], bool)
    mask[20:60, 30:70] = True
    more = enhance(img, base, mask, 48, cfg)
    assert more.strokes[: len(base)] == base.strokes
    new = more.strokes[len(base) :]
    assert len(new) > 0 and all(s.layer == 1 for s in new)
    assert min(s.segment for s in new) > max(s.segment for s in base)
    for s in new:
        # Centre lines inside the mask, but for a stroke's ends, which reach out by the brush's
        # half width (its round tip grows over that length) and smoothing (a pixel or two).
        r = float(s.widths.max()) / 2 + 2
        assert ((s.points[:, 0] >= 30 - r) & (s.points[:, 0] <= 70 + r)).all()
        assert ((s.points[:, 1] >= 20 - r) & (s.points[:, 1] <= 60 + r)).all()
        assert ((s.points[:, 0] >= 28) & (s.points[:, 0] <= 72)).mean() > 0.6
    assert enhance(img, base, np.zeros_like(mask), 48, cfg) == base


def test_paint_rejects_bad_images():
    with pytest.raises(InputError, match="uint8"):
        paint(np.zeros((10, 10, 3), np.float32), PaintConfig())
    with pytest.raises(InputError, match="shape"):
        paint(np.zeros((10, 10), np.uint8), PaintConfig())


def test_config_payload_round_trip_and_errors():
    cfg = PaintConfig.from_payload({"levels": 72, "grouping": "cones", "ground": [10, 20, 30]})
    assert cfg.levels == 72 and cfg.ground == (10, 20, 30)
    payload = cfg.to_payload()
    assert json.loads(json.dumps(payload)) == payload
    assert PaintConfig.from_payload(payload) == cfg
    assert list(payload) == sorted(payload)
    bad = [
        ({"levles": 3}, "levles"),
        ({"levels": "12"}, "levels"),
        ({"levels": True}, "levels"),
        ({"levels": 1}, "levels"),
        ({"grouping": "magic"}, "grouping"),
        ({"alpha": 0}, "alpha"),
        ({"alpha": float("nan")}, "alpha"),
        ({"ground": [1, 2]}, "ground"),
        ({"ground": [1, 2, 300]}, "ground"),
        ({"seed": -1}, "seed"),
        ({"cross_region": 1}, "cross_region"),
    ]
    for payload, field in bad:
        with pytest.raises(InputError, match=field):
            PaintConfig.from_payload(payload)
    with pytest.raises(InputError):
        PaintConfig.from_payload([1, 2])


def test_config_payload_keeps_the_stored_color_keys():
    # Stored paint.configured events and users' config files spell these keys "color".
    payload = PaintConfig(colour_jitter=0.2, colour_sampling="boxes").to_payload()
    assert payload["color_jitter"] == 0.2 and payload["color_sampling"] == "boxes"
    assert "cross_region_color" in payload and not any("colour" in k for k in payload)
    cfg = PaintConfig.from_payload({"cross_region_color": 9.0})
    assert cfg.cross_region_colour == 9.0
    with pytest.raises(InputError, match="color_jitter must be a number"):
        PaintConfig.from_payload({"color_jitter": 2.0})
    with pytest.raises(InputError, match="unknown field 'colour_jitter'"):
        PaintConfig.from_payload({"colour_jitter": 0.1})


def test_stroke_list_json_errors_name_the_field():
    good = paint(bar_image(7), PaintConfig(levels=6)).to_json()
    cases = [
        (lambda d: d.update(format="x"), "format"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d.update(width=0), "width"),
        (lambda d: d["strokes"][0].update(widths=[1.0]), r"strokes\[0\]"),
        (lambda d: d["strokes"][0].update(color=[1, 2, 256]), r"strokes\[0\].color"),
        (lambda d: d["strokes"][0].update(extra=1), "extra"),
    ]
    for change, field in cases:
        d = json.loads(json.dumps(good))
        change(d)
        with pytest.raises(InputError, match=field):
            StrokeList.from_json(d)


def _one_stroke_list(points, widths) -> dict:
    """A 64 x 48 px stroke list: a good first stroke, then ``points`` / ``widths``."""
    return {
        "format": "brushgraph-strokes",
        "version": 1,
        "width": 64,
        "height": 48,
        "strokes": [
            {"points": [[10, 10], [20, 20]], "widths": [2, 2], "color": [0, 0, 0]},
            {"points": points, "widths": widths, "color": [0, 0, 0]},
        ],
    }


@pytest.mark.parametrize(
    ("points", "widths", "field"),
    [
        ([[10, 10], [1e308, 20]], [2, 2], "strokes[1].points"),
        ([[10, -1e308], [20, 20]], [2, 2], "strokes[1].points"),
        ([[10, 10], [100_001, 20]], [2, 2], "strokes[1].points"),  # past 100 x 1000 px
        ([[10, 10], [20, 20]], [2, float("nan")], "strokes[1].widths"),
        ([[10, 10], [20, 20]], [2, 1e308], "strokes[1].widths"),
    ],
)
def test_stroke_list_refuses_absurd_coordinates_and_widths(points, widths, field):
    d = json.loads(json.dumps(_one_stroke_list(points, widths)))  # NaN survives as JSON NaN
    with pytest.raises(InputError) as err:
        StrokeList.from_json(d)
    assert field in str(err.value) and "\n" not in str(err.value)


def test_stroke_list_keeps_points_off_the_canvas_within_the_limit():
    d = _one_stroke_list([[-100_000, 10], [6400, 100_000]], [0, 100_000])
    sl = StrokeList.from_json(d)
    assert sl.strokes[1].points.tolist() == [[-100_000.0, 10.0], [6400.0, 100_000.0]]
    assert sl.strokes[1].widths.tolist() == [0.0, 100_000.0]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from(["moments", "cones"]), st.integers(2, 30))
def test_paint_random_images_gives_valid_strokes(seed, grouping, levels):
    rng = np.random.default_rng(seed)
    img = (rng.random((24, 32, 3)) * 255).astype(np.uint8)
    img = np.repeat(np.repeat(img[::4, ::4], 4, 0), 4, 1)[:24, :32]
    sl = paint(img, PaintConfig(levels=levels, grouping=grouping))
    assert len(sl) >= 1
    assert StrokeList.from_json(json.loads(json.dumps(sl.to_json()))) == sl


@pytest.mark.parametrize("grouping", ["moments", "cones"])
def test_cross_region_merging_joins_a_bar_split_in_two_of_one_colour(grouping):
    img = np.full((40, 140, 3), 30, np.uint8)
    img[15:24, 10:130] = (200, 150, 100)
    labels = np.zeros((40, 140), np.int32)
    labels[15:24, 10:70] = 1
    labels[15:24, 70:130] = 2

    def bar_strokes(image, cross):
        cfg = PaintConfig(source="regions", grouping=grouping, cross_region=cross, **THESIS)
        return [s for s in paint(image, cfg, region_labels=labels) if s.segment in (1, 2)]

    assert len(bar_strokes(img, False)) == 2
    (joined,) = bar_strokes(img, True)
    assert joined.points[:, 0].min() < 20 and joined.points[:, 0].max() > 120
    two_colours = img.copy()
    two_colours[15:24, 70:130] = (40, 90, 220)  # far apart in colour: stays two strokes
    assert len(bar_strokes(two_colours, True)) == 2
