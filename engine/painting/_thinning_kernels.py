"""The pixel loop of :mod:`engine.painting.thinning`, compiled by numba (see
:mod:`engine.painting`): Rosenfeld's parallel thinning sweeps.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def thin_sweeps(m, removable):  # pragma: no cover - compiled
    """Rosenfeld's parallel thinning sweeps of ``thinning.rosenfeld_thin`` on a padded mask
    (modified in place): north, south, east, west border points in turn, each side's pass over the
    four 2x2 sub-lattices, removing the points whose neighbourhood code is ``removable``; repeated
    until a sweep removes nothing. Points of one sub-lattice are never neighbours, so removing them
    one by one is the same as removing them at once. Returns the points left (ys, xs) in raster
    order."""
    ys, xs = np.nonzero(m)
    n = ys.shape[0]
    border = np.zeros(n, np.bool_)
    sides = ((-1, 0), (1, 0), (0, 1), (0, -1))
    changed = True
    while changed:
        changed = False
        for side in sides:
            k = 0
            for i in range(n):  # drop removed points, keep raster order
                if m[ys[i], xs[i]]:
                    ys[k], xs[k] = ys[i], xs[i]
                    k += 1
            n = k
            for i in range(n):  # border points as the pass starts
                border[i] = not m[ys[i] + side[0], xs[i] + side[1]]
            for a in range(2):
                for b in range(2):
                    for i in range(n):
                        y, x = ys[i], xs[i]
                        if not border[i] or y % 2 != a or x % 2 != b:
                            continue
                        code = (
                            m[y - 1, x - 1] * 1 + m[y - 1, x] * 2 + m[y - 1, x + 1] * 4
                            + m[y, x + 1] * 8 + m[y + 1, x + 1] * 16 + m[y + 1, x] * 32
                            + m[y + 1, x - 1] * 64 + m[y, x - 1] * 128
                        )  # fmt: skip
                        if removable[code]:
                            m[y, x] = False
                            changed = True
    return ys[:n].copy(), xs[:n].copy()
