"""Ridge set and thinning (thesis chapter 5).

The distance transform gives every region pixel its distance to the boundary; the ridge set is
the pixels at least as far as all 8 neighbours; Rosenfeld-style parallel thinning with an
8-simple test removes double lines and thick spots, leaving one-pixel-wide, 8-connected axes.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.painting import _thinning_kernels

# 3x3 chamfer weights OpenCV uses for DIST_L2 / mask 3. Dividing by the first makes a step to an
# edge neighbour cost 1 and to a corner neighbour 1.434: the thesis's 1 and sqrt(2) passes.
_CHAMFER_A = 0.955

# Ring order of the 8-neighbourhood and the bit each position sets in a neighbourhood code.
_RING = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]


def distance_transform(mask: np.ndarray) -> np.ndarray:
    """Chamfer distance (1, ~sqrt 2) of every true pixel to the nearest false pixel, float32 (H, W).

    A region pixel touching the background gets 1, as in the thesis's first pass (section 5.1).
    Outside the array counts as background.
    """
    u8 = np.pad(mask.astype(np.uint8), 1)
    d = cv2.distanceTransform(u8, cv2.DIST_L2, 3)[1:-1, 1:-1]
    return d / np.float32(_CHAMFER_A)


def ridge_set(dist: np.ndarray) -> np.ndarray:
    """Pixels with positive distance that are >= every 8-neighbour (the thesis's strict test)."""
    big = cv2.dilate(dist, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (dist > 0) & (dist >= big)


def _ring_components(code: int) -> int:
    """Number of 8-connected groups among the neighbours set in ``code``."""
    present = [i for i in range(8) if code >> i & 1]
    seen: set[int] = set()
    groups = 0
    for start in present:
        if start in seen:
            continue
        groups += 1
        stack = [start]
        seen.add(start)
        while stack:
            a = stack.pop()
            ya, xa = _RING[a]
            for b in present:
                yb, xb = _RING[b]
                if b not in seen and max(abs(ya - yb), abs(xa - xb)) == 1:
                    seen.add(b)
                    stack.append(b)
    return groups


def _tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    degree = np.array([bin(c).count("1") for c in range(256)], np.uint8)
    groups = np.array([_ring_components(c) for c in range(256)], np.uint8)
    # 8-simple (the thesis's test, section 5.3): the neighbours stay connected without the centre.
    # End points (< 2 neighbours) are kept so axes do not shrink away.
    removable = (groups == 1) & (degree >= 2)
    return degree, groups, removable


DEGREE, GROUPS, REMOVABLE = _tables()


_BITS = np.zeros((3, 3), np.float32)
for _bit, (_dy, _dx) in enumerate(_RING):
    _BITS[1 + _dy, 1 + _dx] = 1 << _bit


def neighbourhood_codes(mask: np.ndarray) -> np.ndarray:
    """(H, W) uint8 code of each pixel's 8-neighbourhood (bit i = ring position i is true);
    outside the array counts as false."""
    code = cv2.filter2D(mask.astype(np.uint8), cv2.CV_16S, _BITS, borderType=cv2.BORDER_CONSTANT)
    return code.astype(np.uint8)


def rosenfeld_thin(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Parallel thinning to one-pixel-wide axes with at most 3 neighbours per point.

    Rosenfeld's parallel scheme: in turn for north, south, east and west border points (the
    neighbour on that side is background), remove at once every point that is 8-simple (thesis
    5.3: its neighbours stay 8-connected without it) and not an end. Each direction's pass is
    split over the four 2x2 sub-lattices (i mod 2, j mod 2): two points of one sub-lattice are
    never neighbours, so removing them together is the same as removing them one by one, and
    each removal keeps its neighbours connected, so the number of 8-connected components never
    changes. Repeated until nothing changes.

    A four-way crossing (an X) cannot be drawn with at most 3 neighbours per point without
    moving arms, so where a point keeps 4 or more neighbours one arm pixel is cut off (that arm
    becomes its own axis, one pixel away) and thinning resumes. The pixel cut is the one whose
    own neighbours fall into the fewest groups without it (so a cut splits off one arm, not a
    junction's three), then the one with the fewest neighbours. Returns (thinned (H, W) bool,
    number of such cuts).
    """
    m, _, cuts = _thin(mask)
    return m[1:-1, 1:-1].copy(), cuts


def thin_points(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """:func:`rosenfeld_thin`, returning the points of the thinned set instead of a mask: (N, 2)
    int64 (row, col) in raster order, and the number of cuts (what ``tokens.trace_points`` takes;
    spares a pass over the mask)."""
    _, pts, cuts = _thin(mask)
    return pts - 1, cuts


def _thin(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Thinning on a copy padded by one pixel: (padded mask, its points (N, 2) in raster order,
    cuts)."""
    m = np.pad(mask.astype(bool), 1)
    cuts = 0
    while True:
        ys, xs = _thinning_kernels.thin_sweeps(m, REMOVABLE)
        pts = np.stack([ys, xs], 1)
        deg = DEGREE[_codes(m, pts[:, 0], pts[:, 1])]
        crowded = pts[deg >= 4]
        if len(crowded) == 0:
            return m, pts, cuts
        for y, x in crowded:  # rare: a handful per image, in raster order
            if not m[y, x] or DEGREE[_code_at(m, y, x)] < 4:
                continue
            best = None
            for dy, dx in _RING:
                if m[y + dy, x + dx]:
                    code = _code_at(m, y + dy, x + dx)
                    key = (int(GROUPS[code]), int(DEGREE[code]))
                    if best is None or key < best[0]:
                        best = (key, y + dy, x + dx)
            m[best[1], best[2]] = False
            cuts += 1


def _codes(m: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Neighbourhood codes of the points (y, x) of a padded mask (no point on the pad)."""
    code = np.zeros(len(y), np.uint8)
    for bit, (dy, dx) in enumerate(_RING):
        code |= m[y + dy, x + dx].astype(np.uint8) << bit
    return code


def _code_at(m: np.ndarray, y: int, x: int) -> int:
    """Neighbourhood code of one point of a padded mask."""
    return int(_codes(m, np.array([y]), np.array([x]))[0])
