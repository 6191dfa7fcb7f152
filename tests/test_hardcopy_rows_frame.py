"""Brush rows along the image's structure: the dominant direction of a striped image, and
palette strokes painted along it (turned rows mapped back inside the image)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from engine.errors import InputError
from engine.hardcopy.palette import palette_strokes
from engine.hardcopy.rows_frame import RowsFrame, dominant_direction
from tests.hardcopy_support import BRUSH_Z_WELLS


def stripes(angle_deg: float, period_px: float = 12.0, size=(120, 180)) -> np.ndarray:
    """Black and white stripes running at ``angle_deg`` counter-clockwise from x (y down)."""
    h, w = size
    y, x = np.mgrid[0:h, 0:w].astype(float)
    a = np.radians(angle_deg)
    across = -x * np.sin(a) - y * np.cos(a)  # distance across the stripes (y up)
    dark = (np.floor(across / (period_px / 2)) % 2) == 0
    img = np.where(dark[..., None], BRUSH_Z_WELLS[0], np.uint8(255))
    return np.ascontiguousarray(img.astype(np.uint8))


def stroke_angles(strokes) -> np.ndarray:
    """Angle (degrees, counter-clockwise, in [0, 180)) of every stroke segment, repeated once
    per tenth of a px of its length (so long runs count for more than the turns between)."""
    out = []
    for s in strokes:
        for dx, dy in np.diff(s.points, axis=0):
            n = int(10 * np.hypot(dx, dy))
            out += [np.degrees(np.arctan2(-dy, dx)) % 180.0] * n
    return np.array(out)


def angle_gap(a: np.ndarray, b: float) -> np.ndarray:
    d = np.abs(a - b) % 180.0
    return np.minimum(d, 180.0 - d)


@pytest.mark.parametrize("angle", [30.0, -45.0, 90.0])
def test_the_dominant_direction_of_stripes_is_along_them(angle):
    assert angle_gap(np.array([dominant_direction(stripes(angle))]), angle)[0] < 1e-9


def test_an_image_without_a_dominant_direction_gets_horizontal_rows():
    rng = np.random.default_rng(5)
    noise = rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)
    assert dominant_direction(noise) == 0.0


@pytest.mark.parametrize("angle", [30.0, -60.0])
def test_strokes_follow_diagonal_stripes_and_stay_in_the_image(angle):
    img = stripes(angle)
    sl = palette_strokes(img, 1.0, BRUSH_Z_WELLS, direction=None)
    gaps = angle_gap(stroke_angles(sl), angle)
    assert len(gaps) > 10000
    assert np.median(gaps) < 1.0 and np.mean(gaps < 5.0) > 0.9
    # horizontal rows (the default) cross the same stripes at the stripes' angle
    flat = angle_gap(stroke_angles(palette_strokes(img, 1.0, BRUSH_Z_WELLS)), angle)
    assert np.median(flat) > abs(angle) - 5.0
    for s in sl:
        assert s.colour in {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}
        assert (s.points >= 0).all() and (s.points[:, 0] <= 180).all()
        assert (s.points[:, 1] <= 120).all()
    # the dark stripes are painted black, the light ones left bare
    black = [s for s in sl if s.colour == tuple(BRUSH_Z_WELLS[0])]
    assert sum(len(s.points) for s in black) > 0.8 * sum(len(s.points) for s in sl)


def test_turning_the_frame_and_back_is_the_identity_inside_the_image():
    img = stripes(20.0)
    frame = RowsFrame.turn(img, 20.0)
    rng = np.random.default_rng(2)
    pts = rng.uniform([0, 0], [180, 120], (50, 2))
    there = pts @ frame.forward[:, :2].T + frame.forward[:, 2]
    assert frame.inside[there[:, 1].astype(int), there[:, 0].astype(int)].all()
    assert np.allclose(frame.back(there), pts, atol=1e-9)


def test_a_direction_that_is_not_a_number_is_refused():
    with pytest.raises(InputError, match="direction"):
        palette_strokes(stripes(0.0), 1.0, BRUSH_Z_WELLS, direction=float("nan"))


@settings(max_examples=12, deadline=None)
@given(
    img=arrays(np.uint8, st.tuples(st.integers(2, 24), st.integers(2, 24), st.just(3))),
    angle=st.floats(-180.0, 180.0),
    reload=st.floats(5.0, 300.0),
)
def test_turned_rows_keep_the_painting_invariants(img, angle, reload):
    sl = palette_strokes(img, 2.0, BRUSH_Z_WELLS, reload_length_mm=reload, direction=angle)
    h, w = img.shape[:2]
    wells = {tuple(int(v) for v in c) for c in BRUSH_Z_WELLS}
    for s in sl:
        assert s.colour in wells
        assert np.all(s.widths * 2.0 >= 0.5 - 2e-3) and np.all(s.widths * 2.0 <= 10.0 + 2e-3)
        assert (s.points >= 0).all() and (s.points[:, 0] <= w).all()
        assert (s.points[:, 1] <= h).all()
        assert 2.0 * np.hypot(*np.diff(s.points, axis=0).T).sum() <= reload + 1e-6
