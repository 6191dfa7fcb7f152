"""Rendering strokes: Filbert shape, alpha blending, determinism, SVG and the time-lapse."""

from __future__ import annotations

import io

import numpy as np
import skimage.data
import svgelements
from PIL import Image

from engine.painting import PaintConfig, Stroke, StrokeList, paint, render, strokes_svg
from engine.painting.rendering import make_underpainting, outline
from engine.painting.timelapse import encode_timelapse, timelapse_frames

PLAIN = PaintConfig(colour_jitter=0.0, ridge=0.0, dry_brush=0.0, alpha=1.0)


def one_stroke(width: float = 10.0, colour=(200, 40, 40)) -> StrokeList:
    pts = np.stack([np.linspace(10, 70, 31), np.full(31, 20.0)], 1)
    return StrokeList(80, 40, (255, 255, 255), (Stroke.make(pts, np.full(31, width), colour),))


def test_filbert_stroke_is_round_at_the_start_and_tapers_off():
    img = render(one_stroke(), PLAIN)
    painted = np.abs(img.astype(int) - 255).sum(2) > 60
    cols = painted.sum(0)
    assert cols[35:45].min() >= 9 and cols[35:45].max() <= 11  # full width in the middle
    assert not painted[:, :9].any() and not painted[:, 72:].any()  # within the centre line
    # Round tip: at 1 px in, a circle of radius 5 is sqrt(1*9) = 3 px half wide.
    assert 4 <= cols[11] <= 8
    # Parabolic tail over the last width (10 px): at 2.5 px from the tip, half width 5*sqrt(.25).
    assert 3 <= cols[67] <= 7
    assert cols[60] > cols[67] > cols[69]
    c, n, half = outline(one_stroke().strokes[0].points, np.full(31, 10.0), 1.0)
    assert half[0] == 0 and half[-1] == 0 and np.isclose(half.max(), 5.0)


def test_alpha_blends_over_the_underpainting():
    cfg = PLAIN.replace(alpha=0.5)
    img = render(one_stroke(colour=(0, 0, 0)), cfg, underpainting=(200, 200, 200))
    assert abs(int(img[20, 40, 0]) - 100) <= 2
    assert img[2, 2].tolist() == [200, 200, 200]


def test_render_is_deterministic_and_effects_are_seeded():
    img = skimage.data.coffee()[::5, ::5]
    cfg = PaintConfig(levels=16, dry_brush=0.5, ridge=0.2, colour_jitter=0.05)
    sl = paint(img, cfg)
    up = make_underpainting(img, sl, cfg)
    a, b = render(sl, cfg, underpainting=up), render(sl, cfg, underpainting=up.copy())
    assert a.dtype == np.uint8 and a.shape == img.shape
    assert np.array_equal(a, b)
    c = render(sl, cfg.replace(seed=1), underpainting=up)
    assert not np.array_equal(a, c)
    # The painting looks like the image: much closer than the flat ground colour is.
    err = np.abs(a.astype(float) - img).mean()
    flat = np.abs(np.array(sl.background, float) - img).mean()
    assert err < 0.6 * flat


def test_render_scales_to_a_requested_size():
    sl = one_stroke()
    big = render(sl, PLAIN, (160, 80))
    assert big.shape == (80, 160, 3)
    painted = (np.abs(big.astype(int) - 255).sum(2) > 60).sum(0)
    assert 18 <= painted[80] <= 22


def test_svg_has_one_path_per_stroke_with_its_colour():
    img = skimage.data.chelsea()[::6, ::6]
    cfg = PaintConfig(levels=10)
    sl = paint(img, cfg)
    svg = svgelements.SVG.parse(io.StringIO(strokes_svg(sl, cfg)))
    paths = [e for e in svg.elements() if isinstance(e, svgelements.Path)]
    assert len(paths) == len(sl)
    for p, s in zip(paths, sl, strict=True):
        assert (p.fill.red, p.fill.green, p.fill.blue) == s.colour
        x0, y0, x1, y1 = p.bbox()
        assert x0 <= s.points[:, 0].min() + 1 and x1 >= s.points[:, 0].max() - 1


def test_timelapse_frames_grow_to_the_painting():
    img = skimage.data.astronaut()[::8, ::8]
    cfg = PaintConfig(levels=8)
    sl = paint(img, cfg)
    frames = timelapse_frames(sl, cfg, None, frames=6, max_side=64)
    assert len(frames) == 6 and frames[0].shape == (64, 64, 3)
    ground = np.array(sl.background, float)
    diffs = [np.abs(f.astype(float) - ground).mean() for f in frames]
    assert diffs[-1] > diffs[0]
    assert np.array_equal(frames[-1], render(sl, cfg, (64, 64)))
    for fmt in ("GIF", "WEBP"):
        data = encode_timelapse(frames, fmt)
        im = Image.open(io.BytesIO(data))
        assert im.format == fmt and im.n_frames == 6
