"""bench.row_contrast: the row pattern of a copy seen from about half a metre."""

import numpy as np
import pytest

from bench.row_contrast import row_contrast

PX_PER_MM = 20.0  # fine enough that a mark's width is not rounded to whole px


def rows_image(pitch_mm: float, cover: float, size=(600, 300)) -> np.ndarray:
    """Black marks covering ``cover`` of each horizontal band ``pitch_mm`` wide, on white."""
    y = (np.arange(size[0]) + 0.5) / PX_PER_MM
    phase = (y / pitch_mm) % 1.0
    mark = np.abs(phase - 0.5) < cover / 2
    img = np.where(mark[:, None, None], 20, 240) * np.ones((1, size[1], 3))
    return img.astype(np.uint8)


def test_a_flat_image_has_no_row_contrast():
    assert row_contrast(np.full((200, 300, 3), 128, np.uint8), PX_PER_MM) == pytest.approx(0.0)


def test_rows_show_and_finer_or_fuller_rows_show_less():
    half_2mm = row_contrast(rows_image(2.0, 0.5), PX_PER_MM)
    assert half_2mm > 20  # a square wave of 220 grey levels, about a third left after the blur
    assert row_contrast(rows_image(1.4, 0.5), PX_PER_MM) < 0.5 * half_2mm
    assert row_contrast(rows_image(2.0, 0.9), PX_PER_MM) < 0.5 * half_2mm


def test_vertical_stripes_are_not_rows():
    turned = np.ascontiguousarray(rows_image(2.0, 0.5).transpose(1, 0, 2))
    assert row_contrast(turned, PX_PER_MM) < 1.0


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="px_per_mm"):
        row_contrast(np.zeros((10, 10, 3)), 0.0)
    with pytest.raises(ValueError, match="image"):
        row_contrast(np.zeros((10, 10, 4)), 4.0)
