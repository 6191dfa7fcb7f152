"""Centre lines of thin structures, with their widths: strokes instead of slivers of fill.

A line 1-3 px wide drawn as a filled region is two long boundaries a pixel apart; drawn as one
stroked path along its centre with the line's width, it is one curve a plotter or an editor can
follow. :func:`centre_lines` skeletonises a mask (scikit-image), cuts the skeleton into its
branches (runs of pixels between junctions and ends), simplifies each (Douglas-Peucker, OpenCV)
and measures its width from the distance to the mask's edge along it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit
from scipy import ndimage
from skimage.morphology import thin

SIMPLIFY = 0.7  # px: how far a simplified centre line may stray from the skeleton
MIN_LENGTH = 6  # px: shorter branches (spurs of the skeleton, specks) are dropped
MAX_WIDTH = 4.5  # px: wider is not a thin structure (under engine.colour_levels.THIN_WIDTH)
ELONGATION = 4.0  # a line is at least this many times as long as it is wide


@dataclass(frozen=True)
class CentreLines:
    """Polylines along thin structures.

    Attributes
    ----------
    points : (P, 2) float64 (x, y) px, pixel centres at (j + 0.5, i + 0.5), line after line.
    offsets : (L + 1,) int64 into ``points``.
    width : (L,) float64 px, each line's mean width.
    """

    points: np.ndarray
    offsets: np.ndarray
    width: np.ndarray

    @property
    def n_lines(self) -> int:
        return int(self.width.shape[0])


def centre_lines(
    mask: np.ndarray, min_length: int = MIN_LENGTH, max_width: float = MAX_WIDTH
) -> CentreLines:
    """The centre lines of the thin structures in ``mask`` (H, W) bool.

    Each branch of the skeleton between junctions or ends is one line (a closed loop with no
    junction is one line that returns to its start); its width is the number of mask pixels
    nearest to it over its length (with the half widths its skeleton stops short of its
    ends). Lines wider than ``max_width`` px or shorter than :data:`ELONGATION` times their
    width are blobs, not lines, and are left out.
    """
    mask = np.asarray(mask, dtype=bool)
    skel = thin(mask)
    runs = [r for r in _branches(skel) if r.shape[0] >= min_length]
    # each mask pixel belongs to the branch of its nearest skeleton pixel: a branch's width
    # is its pixels' count over its length
    owner = np.full(mask.shape, -1, dtype=np.int64)
    for k, run in enumerate(runs):
        owner[run[:, 0], run[:, 1]] = k
    nearest = ndimage.distance_transform_edt(owner < 0, return_distances=False, return_indices=True)
    of_pixel = owner[nearest[0][mask], nearest[1][mask]] if runs else np.zeros(0, np.int64)
    area = np.bincount(of_pixel[of_pixel >= 0], minlength=len(runs))
    pts, offs, widths = [], [0], []
    ends = cv2.filter2D(skel.astype(np.uint8), -1, np.ones((3, 3), np.float32)) == 2
    ends &= skel  # skeleton pixels with one neighbour
    for k, run in enumerate(runs):
        length = float(np.hypot(*np.diff(run, axis=0).T).sum()) + 1.0
        width = _width(
            area[k], length, int(ends[run[0, 0], run[0, 1]] + ends[run[-1, 0], run[-1, 1]])
        )
        if width > max_width or length < ELONGATION * width:
            continue  # a blob or a speck, not a line
        closed = run.shape[0] > 2 and np.abs(run[0] - run[-1]).max() <= 1
        curve = cv2.approxPolyDP(run[:, ::-1].astype(np.int32).reshape(-1, 1, 2), SIMPLIFY, closed)
        xy = curve.reshape(-1, 2).astype(np.float64) + 0.5
        if closed:
            xy = np.vstack([xy, xy[:1]])
        pts.append(xy)
        offs.append(offs[-1] + xy.shape[0])
        widths.append(width)
    return CentreLines(
        points=np.concatenate(pts) if pts else np.zeros((0, 2)),
        offsets=np.asarray(offs, dtype=np.int64),
        width=np.asarray(widths, dtype=np.float64),
    )


def _width(area: float, length: float, free_ends: int) -> float:
    """A line's width from its pixels and its skeleton's length: the skeleton stops half a
    width short of each free end, so area = width · (length + free_ends · width / 2)."""
    if free_ends == 0:
        return max(1.0, area / length)
    half = free_ends / 2.0
    return max(1.0, (np.sqrt(length * length + 4.0 * half * area) - length) / (2.0 * half))


def _branches(skel: np.ndarray) -> list[np.ndarray]:
    """Every branch of a skeleton as (n, 2) int (row, col) pixels in walking order."""
    pts, offs = _walk(np.ascontiguousarray(skel, dtype=np.bool_))
    return [pts[offs[k] : offs[k + 1]] for k in range(offs.shape[0] - 1)]


@njit(cache=True)
def _walk(skel):  # pragma: no cover - compiled
    h, w = skel.shape
    dy = np.array([-1, -1, -1, 0, 1, 1, 1, 0])
    dx = np.array([-1, 0, 1, 1, 1, 0, -1, -1])
    deg = np.zeros((h, w), np.int64)
    n_on = 0
    for i in range(h):
        for j in range(w):
            if skel[i, j]:
                n_on += 1
                for k in range(8):
                    y, x = i + dy[k], j + dx[k]
                    if 0 <= y < h and 0 <= x < w and skel[y, x]:
                        deg[i, j] += 1
    visited = np.zeros((h, w), np.bool_)
    pts = np.empty((3 * n_on + 2, 2), np.int64)
    offs = np.zeros(2 * n_on + 2, np.int64)
    n_pts, n_runs = 0, 0
    for loops in range(2):  # first from junctions and ends, then the loops left
        for i in range(h):
            for j in range(w):
                if not skel[i, j] or visited[i, j] or (deg[i, j] == 2) != (loops == 1):
                    continue
                if loops == 1:
                    visited[i, j] = True
                for k in range(8):
                    y, x = i + dy[k], j + dx[k]
                    if not (0 <= y < h and 0 <= x < w and skel[y, x]):
                        continue
                    if deg[y, x] != 2:
                        # two junctions side by side: one run, recorded from the first
                        if loops == 0 and y * w + x > i * w + j:
                            pts[n_pts, 0], pts[n_pts, 1] = i, j
                            pts[n_pts + 1, 0], pts[n_pts + 1, 1] = y, x
                            n_pts += 2
                            n_runs += 1
                            offs[n_runs] = n_pts
                        continue
                    if visited[y, x]:
                        continue
                    pts[n_pts, 0], pts[n_pts, 1] = i, j
                    n_pts += 1
                    py, px, cy, cx = i, j, y, x
                    while True:
                        pts[n_pts, 0], pts[n_pts, 1] = cy, cx
                        n_pts += 1
                        if deg[cy, cx] != 2 or visited[cy, cx]:
                            break
                        visited[cy, cx] = True
                        ny, nx = -1, -1
                        for m in range(8):
                            yy, xx = cy + dy[m], cx + dx[m]
                            if (yy, xx) == (py, px) or not (0 <= yy < h and 0 <= xx < w):
                                continue
                            if skel[yy, xx] and (deg[yy, xx] != 2 or not visited[yy, xx]):
                                ny, nx = yy, xx
                                break
                            if loops == 1 and (yy, xx) == (i, j):
                                ny, nx = yy, xx
                        if ny < 0:
                            break
                        py, px, cy, cx = cy, cx, ny, nx
                    n_runs += 1
                    offs[n_runs] = n_pts
                    if loops == 1:
                        break  # a loop is walked one way round
    return pts[:n_pts].copy(), offs[: n_runs + 1].copy()
