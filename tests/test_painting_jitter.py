"""The painter's colour jitter varies lightness, never hue: a grey photograph paints grey, and a
coloured one keeps each stroke's hue."""

from __future__ import annotations

import numpy as np
import skimage.data

from engine.painting import PaintConfig, paint, render
from engine.painting.rendering import make_underpainting


def _painted(img: np.ndarray, cfg: PaintConfig) -> np.ndarray:
    sl = paint(img, cfg)
    return render(sl, cfg, underpainting=make_underpainting(img, sl, cfg))


def test_a_grey_photograph_paints_grey_at_any_jitter():
    grey = skimage.data.camera()[::4, ::4]
    img = np.repeat(grey[:, :, None], 3, axis=2)
    for jitter in (0.03, 0.2):
        out = _painted(img, PaintConfig(levels=12, colour_jitter=jitter, ridge=0.2))
        assert out.shape == img.shape
        assert np.array_equal(out[..., 0], out[..., 1]) and np.array_equal(out[..., 1], out[..., 2])
    # the jitter still does something: lighter and darker strokes than without it
    plain = _painted(img, PaintConfig(levels=12, colour_jitter=0.0, ridge=0.2))
    assert np.abs(out.astype(int) - plain).mean() > 1.0


def test_jitter_moves_lightness_and_keeps_each_strokes_hue():
    img = skimage.data.coffee()[::6, ::6]
    cfg = PaintConfig(levels=12, colour_jitter=0.1, ridge=0.0, dry_brush=0.0, alpha=1.0)
    with_jitter = _painted(img, cfg).astype(int)
    without = _painted(img, cfg.replace(colour_jitter=0.0)).astype(int)
    diff = with_jitter - without
    moved = np.abs(diff).max(axis=2) > 2
    assert moved.mean() > 0.3  # most of the painting is jittered
    # where no channel was clipped, all three moved by the same amount (to rounding)
    inside = moved & (with_jitter.min(axis=2) > 0) & (with_jitter.max(axis=2) < 255)
    spread = diff[inside].max(axis=1) - diff[inside].min(axis=1)
    assert np.percentile(spread, 95) <= 1  # the rest: edges blending a stroke clipped at 0 or 255
