"""The orders of :func:`devices.ordering.order_paths` stay the same bit for bit across
refactors of the package.

The digests below are golden values on purpose: they were computed with the code as it stood
before the ordering modules were gathered into the ``devices.ordering`` package (commit
96e909e), and this test's only job is to show that a change meant to move or tidy the code
leaves every order and direction unchanged. A change that is meant to change orders (a better
search) updates them, and says so. The plans are deterministic synthetic ones that reach every
search the package has: the open search interpreted (under ``COMPILE_FROM`` paths) and
compiled (one-way paths), and the cyclic search with ruin kicks and, above
``RUIN_MAX_PATHS``, random-walk double bridges; random lines and lines on a grid (ties
everywhere).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from devices.ordering import order_paths


def random_lines(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) start and end points, mm: lines of 1-10 mm from random points of 300 x 200 mm."""
    rng = np.random.default_rng(seed)
    a = rng.uniform([0, 0], [300, 200], (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    b = a + np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(1, 10, n)[:, None]
    return a, b


def grid_lines(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) start and end points on a 5 mm grid: many equal distances, so ties decide."""
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 40, (n, 2)).astype(float) * 5.0
    b = a + rng.integers(-1, 2, (n, 2)) * 5.0
    return a, b


CASES = [
    # name, maker, paths, seed, reversible, evaluations (None: the default budget), sha1
    ("lines-120-rev", random_lines, 120, 1, True, None, "00f9b35455f55467df4c807052df039d63c0a2f2"),
    (
        "lines-120-fixed",
        random_lines,
        120,
        2,
        False,
        None,
        "b98c9240a029d8b7779edbcba093aaac7834c66b",
    ),
    ("grid-200-rev", grid_lines, 200, 3, True, None, "5b5a32ce264b129d76ee4372efce004f3cbd3ff6"),
    (
        "lines-600-rev",
        random_lines,
        600,
        4,
        True,
        3_000_000,
        "2d927fbc25c217d1aa00decaff427075600075b6",
    ),
    (
        "lines-600-fixed",
        random_lines,
        600,
        5,
        False,
        2_000_000,
        "1c1fa8fcaf089baf7d19404b03b344781d56c623",
    ),
    (
        "grid-500-rev",
        grid_lines,
        500,
        6,
        True,
        2_000_000,
        "de92fa0d9ef923f15af522620ec7f8365c39a9ab",
    ),
    (
        "lines-3500-rev",
        random_lines,
        3500,
        7,
        True,
        4_000_000,
        "06987a3bd6dd4f51cdc6fddb96feac3b558eb545",
    ),
]


def order_digest(order: np.ndarray, reverse: np.ndarray) -> str:
    """sha1 of the order (as int64) followed by the directions (as uint8)."""
    h = hashlib.sha1()
    h.update(np.asarray(order, np.int64).tobytes())
    h.update(np.asarray(reverse, np.uint8).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_orders_are_the_same_bit_for_bit(case):
    _, make, n, seed, reversible, evaluations, expected = case
    a, b = make(n, seed)
    o = order_paths(a, b, reversible=reversible, origin=(0.0, 0.0), max_evaluations=evaluations)
    assert sorted(o.order.tolist()) == list(range(n))
    assert reversible or not o.reverse.any()
    assert order_digest(o.order, o.reverse) == expected
