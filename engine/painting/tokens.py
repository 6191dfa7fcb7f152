"""Tokens (thesis 6.1-6.2): ridge points classified by their 16-neighbourhood, ordered into
chains, and summarised by width-weighted moments.

The thesis classifies each ridge point by the ridge points in its 16-neighbourhood (the outer
ring of the 5x5 window around it): none = orphan, one = seed, two = line, three = branch, and
grows tokens from seeds through line points, ending them at branch points. Here that walk is
done for all points at once on the graph of their links (compiled loops: components, and each
point's path length from its chain's start), which gives the same chains.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.painting import _tokens_kernels

ORPHAN, SEED, LINE, BRANCH = 0, 1, 2, 3
# The 16-neighbourhood: the outer ring of the 5x5 window (thesis 6.1, "two pixel rings out").
_RING16 = np.zeros((5, 5), np.float32)
_RING16[[0, -1], :] = 1
_RING16[:, [0, -1]] = 1
# Length of each offset of the 5x5 window (the links' weights along a chain).
_WEIGHTS = np.array([[np.hypot(dy, dx) for dx in range(-2, 3)] for dy in range(-2, 3)])


def classify(ridge: np.ndarray) -> np.ndarray:
    """Thesis 6.1 classes of ridge points by how many ridge points their 16-neighbourhood holds:
    0 orphan, 1 seed, 2 line, 3 or more branch. (H, W) bool -> (H, W) uint8 (0 off the set)."""
    n = cv2.filter2D(ridge.astype(np.uint8), cv2.CV_16S, _RING16, borderType=cv2.BORDER_CONSTANT)
    return (np.minimum(n, BRANCH) * ridge).astype(np.uint8)


def trace_chains(ridge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order the points of a thinned ridge set (H, W) bool into chains (tokens before cutting).

    Points within each other's 5x5 window are linked (this bridges the one-pixel gaps the
    strict ridge test leaves, which is why the thesis looks two rings out); branch points are
    only linked to touching branch points, so they split the set into chains, and each cluster of
    them becomes a short chain of its own (thesis: a branch point ends a token). A chain starts at
    its end with the fewest links (a seed) and is ordered by distance along the chain from there
    (Dijkstra); a closed loop is ordered by angle around its centre. Isolated points are chains of
    one point (orphans). Returns points (N, 2) int (row, col) in chain order and chain (N,) int
    ids, ascending, chains numbered by their first point in raster order.
    """
    return trace_points(np.argwhere(ridge), ridge.shape[0])


def trace_points(pts: np.ndarray, height: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`trace_chains` from the ridge points themselves: pts (N, 2) int (row, col) in
    raster order on a canvas of ``height`` rows (what ``thinning.thin_points`` returns)."""
    n = len(pts)
    if n == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    ys = np.ascontiguousarray(pts[:, 0], dtype=np.int64)
    xs = np.ascontiguousarray(pts[:, 1], dtype=np.int64)
    # Links, components, each chain's start (fewest links, then lowest index: raster order)
    # and the path length from it (Dijkstra), in compiled loops working on the points only
    # (the canvas of all segments is 8x the image at 150 levels, the points 3 % of it).
    branch, indptr, nbr, wt = _tokens_kernels.window_graph(ys, xs, int(height), _WEIGHTS)
    comp, dist, size, min_deg = _tokens_kernels.components_and_lengths(indptr, nbr, wt)
    ncomp = len(size)
    # Closed loops (no point with fewer links than a line interior) go by angle instead.
    loop = (min_deg >= 4) & ~np.bincount(comp, weights=branch, minlength=ncomp).astype(bool)
    loop &= size >= 8
    key = dist
    if loop.any():
        cy = np.bincount(comp, pts[:, 0], ncomp) / size
        cx = np.bincount(comp, pts[:, 1], ncomp) / size
        ang = np.arctan2(pts[:, 0] - cy[comp], pts[:, 1] - cx[comp])
        in_loop = loop[comp]
        key[in_loop] = ang[in_loop]
    # By component, then key, then raster order; chains numbered by their first point in
    # raster order (deterministic).
    order, chain = _tokens_kernels.chain_order(comp, key, ncomp)
    return pts[order], chain


@dataclass
class Tokens:
    """Token properties as parallel arrays over T tokens (coordinates x right, y down, px).

    pos (T, 2) width-weighted centroid; axis (T, 2) unit major axis, oriented from the token's
    first point to its last; length, width (T,) from the second moments; colour (T, 3) float;
    weight (T,) sum of point widths; segment (T,) int; orphan (T,) bool (single-point token);
    start, end (T, 2) first and last points, start_dir, end_dir (T, 2) outward unit directions at
    them; xy (N, 2) and widths (N,) every token's points and full widths one token after
    another, token t at ``offsets[t]:offsets[t + 1]``.
    """

    pos: np.ndarray
    axis: np.ndarray
    length: np.ndarray
    width: np.ndarray
    colour: np.ndarray
    weight: np.ndarray
    segment: np.ndarray
    orphan: np.ndarray
    start: np.ndarray
    end: np.ndarray
    start_dir: np.ndarray
    end_dir: np.ndarray
    xy: np.ndarray
    widths: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.pos)

    @property
    def points(self) -> list[np.ndarray]:
        """Per-token (n, 2) point arrays (views of ``xy``)."""
        return np.split(self.xy, self.offsets[1:-1])

    @property
    def point_widths(self) -> list[np.ndarray]:
        """Per-token (n,) full widths (views of ``widths``)."""
        return np.split(self.widths, self.offsets[1:-1])


def make_tokens(
    xy: np.ndarray,
    widths: np.ndarray,
    piece: np.ndarray,
    segments: np.ndarray,
    colours: np.ndarray,
) -> Tokens:
    """Summarise pieces of chains by width-weighted moments.

    xy: (N, 2) float (x, y) points, ordered along their pieces; widths: (N,) full widths;
    piece: (N,) ascending token ids 0..T-1; segments: (T,) segment ids; colours: (N, 3) colour
    sampled at each point. Each point stands for a
    disc of its width, so the token's second moments include the disc's own spread (radius^2 / 4
    per axis): the minor axis of a straight token is then its width (thesis: "the minor axis ...
    used for the width"), the major axis its length.
    """
    t = len(segments)
    if t == 0:
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return Tokens(z2, z2, z1, z1, np.zeros((0, 3)), z1, np.zeros(0, np.int64),
                      np.zeros(0, bool), z2, z2, z2, z2, z2, z1, np.zeros(1, np.int64))  # fmt: skip
    ids = piece
    counts = np.bincount(ids, minlength=t)
    xy = xy.astype(np.float64)
    wd = widths.astype(np.float64)
    wt = np.maximum(wd, 1e-6)
    sw = np.bincount(ids, wt, t)
    cx = np.bincount(ids, wt * xy[:, 0], t) / sw
    cy = np.bincount(ids, wt * xy[:, 1], t) / sw
    dx, dy = xy[:, 0] - cx[ids], xy[:, 1] - cy[ids]
    sxx = np.bincount(ids, wt * dx * dx, t) / sw
    syy = np.bincount(ids, wt * dy * dy, t) / sw
    sxy = np.bincount(ids, wt * dx * dy, t) / sw
    disc = np.bincount(ids, wt * (wd / 2) ** 2 / 4, t) / sw
    half_tr, diff = (sxx + syy) / 2, np.hypot((sxx - syy) / 2, sxy)
    lam_max, lam_min = half_tr + diff, np.maximum(half_tr - diff, 0)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    axis = np.stack([np.cos(theta), np.sin(theta)], 1)
    offs = np.concatenate([[0], np.cumsum(counts)[:-1]])
    first, last = xy[offs], xy[offs + counts - 1]
    flip = np.einsum("ij,ij->i", axis, last - first) < 0
    axis[flip] *= -1
    length = np.sqrt(12 * lam_max)
    width = 4 * np.sqrt(lam_min + disc)
    colour = np.stack([np.bincount(ids, wt * colours[:, c], t) for c in range(3)], 1) / sw[:, None]
    # Outward directions at both ends, looking up to 3 points in (a one-pixel step alone has only
    # 8 directions; the thesis uses the first two points).
    k = np.minimum(3, counts - 1)
    start_dir = _unit(xy[offs] - xy[offs + k])
    end_dir = _unit(xy[offs + counts - 1] - xy[offs + counts - 1 - k])
    return Tokens(
        pos=np.stack([cx, cy], 1),
        axis=axis,
        length=length,
        width=width,
        colour=colour,
        weight=sw,
        segment=np.asarray(segments, np.int64),
        orphan=counts == 1,
        start=first,
        end=last,
        start_dir=start_dir,
        end_dir=end_dir,
        xy=xy,
        widths=wd,
        offsets=np.concatenate([offs, [len(xy)]]).astype(np.int64),
    )


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.hypot(v[:, 0], v[:, 1])
    return v / np.where(n > 0, n, 1)[:, None]
