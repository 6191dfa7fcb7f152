"""The oriented watershed (OWT): each watershed line ranked by the detector's response across
the line's own direction, not its best one.

A watershed line between two basins follows the map's valleys between minima, so in places
it leaves the boundary and runs *across* an oriented edge (down one flank, around a corner),
where the map is high but the edge it sees runs the other way. Arbelaez et al. (2011, §4.1)
re-weight each line element by the oriented detector evaluated at the line's orientation,
E(x, θ_line). The built-in detector's response at any orientation is its quadratic form
(:func:`engine.edges.oriented_strength`), so this costs one evaluation per line element.

The line's direction here is the ridge normal of the blurred crack image (every grid edge
between two basins marked on the inter-pixel grid, as :mod:`engine.ucm` draws the contours):
vectorised, no polyline walk, and as good as the direction of a chord along higra's fitted
contour polylines (BENCHMARKS.md, Boundary quality).

Also here: lines that hug the picture's frame (:func:`frame_parallel_edges`). Scanned and
cropped photographs often carry a strip a few pixels wide along an edge (a scanner's dark
line, a vignetted border); its boundary is strong, straight and parallel to the frame, and
it bounds no object. Those grid edges count as zero in the ranking, so the strip joins its
neighbour at the bottom of the hierarchy instead of lasting to high λ.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.edges import OrientedEdges, oriented_strength
from engine.grid import grid_edge_ends

CRACK_SIGMA = 2.0  # inter-pixel units (half pixels): the blur of the crack image; BENCHMARKS
FRAME_FRACTION = 0.008  # of the longest side: 4 px on a 481×321 benchmark image, 8 at 1024


def crack_normals(
    shape: tuple[int, int], u: np.ndarray, v: np.ndarray, sigma: float = CRACK_SIGMA
) -> np.ndarray:
    """Normal angle in [0, π) (x towards columns) of the line through each crack (u, v).

    ``u``, ``v``: flat pixel indices of the grid edges on the lines (adjacent pixels of
    different basins). The cracks are marked on the (2H − 1, 2W − 1) inter-pixel grid,
    blurred by ``sigma`` (in its units), and the Hessian's most-curved direction read at each
    crack: across a line, the blurred marks fall off fastest. float64 (N,).
    """
    h, w = shape
    ru, cu = np.divmod(u, w)
    rv, cv = np.divmod(v, w)
    kr, kc = ru + rv, cu + cv
    marks = np.zeros((2 * h - 1, 2 * w - 1), np.float32)
    marks[kr, kc] = 1.0
    g = cv2.GaussianBlur(marks, (0, 0), sigma)
    hxx = cv2.Sobel(g, cv2.CV_32F, 2, 0)[kr, kc].astype(np.float64)
    hyy = cv2.Sobel(g, cv2.CV_32F, 0, 2)[kr, kc].astype(np.float64)
    hxy = cv2.Sobel(g, cv2.CV_32F, 1, 1)[kr, kc].astype(np.float64)
    return np.mod(0.5 * np.arctan2(2.0 * hxy, hxx - hyy) + np.pi / 2, np.pi)


def frame_parallel_edges(shape: tuple[int, int], width: int) -> np.ndarray:
    """Bool per grid edge (higra's order): a crack within ``width`` px of the picture's
    frame that runs parallel to the nearest side (vertical cracks near the left and right
    sides, horizontal ones near the top and bottom)."""
    h, w = shape
    out = np.zeros((h, w, 2), bool)
    if width > 0:
        cols = np.zeros(w, bool)
        cols[:width] = cols[w - 1 - width :] = True
        rows = np.zeros(h, bool)
        rows[:width] = rows[h - 1 - width :] = True
        out[:, :, 0] = cols[None, :]
        out[:, :, 1] = rows[:, None]
    valid = np.ones((h, w, 2), bool)
    valid[:, -1, 0] = False
    valid[-1, :, 1] = False
    return out[valid]


def frame_width(shape: tuple[int, int]) -> int:
    """The frame band of :func:`frame_parallel_edges` for a picture of ``shape``, px."""
    return int(round(FRAME_FRACTION * max(shape)))


def oriented_frontier(
    labels: np.ndarray, edges: OrientedEdges, crest: np.ndarray, crest_share: float
) -> np.ndarray:
    """Weights of the 4-adjacency grid edges that rank the watershed lines, float64 (E,),
    in higra's grid edge order (:func:`engine.grid.grid_edge_ends`).

    ``labels`` (H, W): the watershed basins; ``crest`` (E,): the crest map's edge weights
    (:func:`engine.hierarchy.frontier_map` at share 1). On a line (two basins meet):
    (1 − share) · the detector's response across the line's direction (the OWT) + share ·
    crest; zero on lines that hug the frame; elsewhere share · crest (never read: the means
    are taken on the lines only).
    """
    shape = (int(labels.shape[0]), int(labels.shape[1]))
    u, v = grid_edge_ends(shape)
    flat = labels.reshape(-1)
    on = np.flatnonzero(flat[u] != flat[v])
    angle = crack_normals(shape, u[on], v[on], CRACK_SIGMA)
    across = 0.5 * (oriented_strength(edges, angle, u[on]) + oriented_strength(edges, angle, v[on]))
    crest = np.asarray(crest, dtype=np.float64)
    out = crest_share * crest
    out[on] += (1.0 - crest_share) * across
    out[frame_parallel_edges(shape, frame_width(shape))] = 0.0
    return out
