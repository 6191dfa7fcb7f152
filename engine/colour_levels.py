"""Colour levels of the hierarchy: below λ = :data:`COLOUR_BELOW`, regions merge by colour.

The boundary hierarchy (:func:`engine.hierarchy.build_hierarchy`) merges by boundary strength,
which is what boundary quality (BSDS500) rewards at the λ a user cuts a photo at, but its finest
cut is its leaf regions — the basins of a smooth edge map, about a thousand at 1024 px — and a
boundary-ordered merge says nothing about colour, so a drawing of its leaves in their mean
colours is far from the photo. For a drawing with many regions, colour fidelity is what counts.

So the hierarchy's low levels are rebuilt from finer leaves by colour:

1. fine regions: the watershed basins of a fine colour gradient (CIE Lab, σ = :data:`FINE_SIGMA`
   px at the working size) intersected with the boundary hierarchy's leaves (tens of thousands);
2. Ward's agglomeration of them (higra, RGB means, the merge that adds least squared error);
3. each fine boundary's strength: the boundary hierarchy's own where that is above
   :data:`COLOUR_BELOW`, else COLOUR_BELOW · w / (w + :data:`WARD_SCALE`), w the Ward merge
   height per image pixel (mean squared RGB error added, RGB in [0, 1]); made ultrametric again
   by a canonical binary partition tree;
4. the leaf regions are the cut at :data:`LEAF_FLOOR`.

Thin structures (lines up to :data:`THIN_WIDTH` - 1 px wide, darker or lighter than both
sides) vanish in the smoothed gradient, whose watershed line runs along them; so the fine
basins are first cut along the lines' pixels (:func:`thin_structures`, morphological top-hats
of the lightness), which then stand as fine regions of their own that Ward merges only by their
colour.

At every λ ≥ COLOUR_BELOW the cut is exactly the boundary hierarchy's (so its benchmark, whose
best λ lies above, is unchanged there); below it, each of those regions is split by colour.
"""

from __future__ import annotations

import cv2
import higra as hg
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from engine.grid import grid_edge_weights
from engine.pieces import adjacent_pairs, overlay_pieces
from engine.region_tree import absorb_small_regions
from engine.ward import ward_linkage
from engine.watershed import watershed_labels

COLOUR_BELOW = 0.5  # λ below which regions split by colour; under the BSDS500 best λ (≈ 0.63)
FINE_SIDE = 512  # px, longest side at which the fine gradient is taken
# px at the working size: smoothing of the fine gradient whose basins are the fine regions
# (a smaller σ gives finer regions and a closer drawing for more CPU: BENCHMARKS.md, Vector)
FINE_SIGMA = 3.0
WARD_SCALE = 2e-5  # Ward height per pixel (RGB in [0, 1]) that maps to COLOUR_BELOW / 2
LEAF_FLOOR = 0.02  # λ of the finest colour cut; below it, the fine end (fine_end)
# λ of the finest cut of the fine end: the leaf regions (Ward height ≈ 5e-7 per pixel; finer
# than flat fills need, for the compact drawing, engine.fit_merge, to merge by fit)
FINE_END_FLOOR = 0.0005
THIN_WIDTH = 5  # px: square opening / closing size; structures narrower than it are thin
THIN_CONTRAST = 12.0  # CIE L* units a thin structure stands out from its surroundings by
THIN_MIN_AREA = 12  # px: thinner specks than this are noise, not structure
TEXTURE_COLOURS = 16  # palette size of the quantised image whose pieces cut the fine basins
TEXTURE_WINDOW = 5  # px
TEXTURE_SLOPE = 2.0  # ΔE per px, mean over the window: texture


def colour_pieces(image: np.ndarray, colours: int = TEXTURE_COLOURS) -> np.ndarray:
    """(H, W) int32: where the picture has texture, each pixel's entry in an octree palette
    (PIL) of ``colours`` of the 3×3 median-filtered image; ``colours`` elsewhere.

    Texture is where the colour changes fast all around: the mean of |∇Lab| (CIE76 ΔE per
    px) over :data:`TEXTURE_WINDOW`² px reaches :data:`TEXTURE_SLOPE`. There, finer
    than the smoothed gradient sees (a checkerboard, foliage), the palette's pieces split the
    fine basins along its cells; a smooth shading (a sky) is left whole rather than banded.
    """
    from PIL import Image

    smooth = cv2.medianBlur(np.ascontiguousarray(image, dtype=np.uint8), 3)
    q = Image.fromarray(smooth).quantize(colours, method=Image.Quantize.FASTOCTREE, dither=0)
    lab = cv2.cvtColor(smooth.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    gy, gx = np.gradient(lab, axis=(0, 1))
    change = np.sqrt((gx * gx + gy * gy).sum(axis=2))
    slope = cv2.blur(change, (TEXTURE_WINDOW, TEXTURE_WINDOW))
    return np.where(slope >= TEXTURE_SLOPE, np.asarray(q, dtype=np.int32), colours)


def thin_structures(image: np.ndarray, dark_only: bool = False) -> np.ndarray:
    """(H, W) bool: pixels of lines narrower than :data:`THIN_WIDTH` px, dark or light
    (``dark_only``: darker than their surroundings only).

    The black top-hat (closing minus image) of the CIE L* lightness is the depth of a dark
    line below the surroundings on both sides, the white top-hat the height of a light one;
    a pixel is thin where either reaches :data:`THIN_CONTRAST`, in a connected piece of at
    least :data:`THIN_MIN_AREA` px.
    """
    lab = cv2.cvtColor(np.ascontiguousarray(image).astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    light = np.ascontiguousarray(lab[:, :, 0])
    kernel = np.ones((THIN_WIDTH, THIN_WIDTH), np.uint8)
    dark = cv2.morphologyEx(light, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REFLECT) - light
    bright = light - cv2.morphologyEx(light, cv2.MORPH_OPEN, kernel, borderType=cv2.BORDER_REFLECT)
    mask = (dark >= THIN_CONTRAST) | (~dark_only & (bright >= THIN_CONTRAST))
    mask = mask.astype(np.uint8)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= THIN_MIN_AREA
    keep[0] = False
    return keep[comp]


def fine_basins(image: np.ndarray, thin: bool = False) -> np.ndarray:
    """(H, W) int32: the watershed basins of the image's fine Lab gradient.

    The gradient and its watershed are taken at most :data:`FINE_SIDE` px on the longest side
    (the watershed of a 1024² grid alone costs 0.25 s) and the basins scaled back (nearest).
    ``thin``: the pixels of :func:`thin_structures` take labels of their own (a basin's thin
    pixels one label, its other pixels another; their connected pieces are the regions).
    """
    h, w = image.shape[:2]
    scale = min(1.0, FINE_SIDE / max(h, w))
    small = image
    if scale < 1.0:
        size = (max(2, round(w * scale)), max(2, round(h * scale)))
        small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    lab = cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    lab = cv2.GaussianBlur(lab, (0, 0), max(0.7, FINE_SIGMA * scale))
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.sqrt((gx * gx + gy * gy).sum(axis=2))
    basins = watershed_labels(grid_edge_weights(magnitude), magnitude.shape)
    basins = basins.reshape(magnitude.shape).astype(np.int32)
    if scale < 1.0:
        basins = cv2.resize(basins, (w, h), interpolation=cv2.INTER_NEAREST)
    if thin:
        thin_key = basins * 2 + thin_structures(image)
        basins = thin_key * (TEXTURE_COLOURS + 1) + colour_pieces(image)
    return basins


def colour_levels(
    image: np.ndarray,
    labels: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray, np.ndarray],
    parents: np.ndarray,
    altitudes: np.ndarray,
    min_area: int = 0,
    thin: bool = True,
):
    """Finer leaves and their ultrametric strengths, colour-merged below :data:`COLOUR_BELOW`.

    ``image`` (H, W, 3) uint8 RGB; ``labels`` (H, W) the boundary hierarchy's leaves,
    ``pairs`` its adjacent leaf pairs (a, b, λ strength), ``parents`` and ``altitudes`` its
    tree (altitudes in λ units); ``min_area``: no
    leaf smaller than this many pixels (as the boundary hierarchy's). Returns (labels
    (H, W) int32, n_leaves, pair_a int32, pair_b int32, pair_strength float64), the pairs
    sorted, as :class:`engine.hierarchy.Hierarchy` has them. ``thin``: the leaves are split
    along thin structures and texture below λ = LEAF_FLOOR (:func:`fine_end`; False: the
    leaves of engine version 9).
    """
    tree = hg.Tree(parents)
    alt = np.asarray(altitudes, dtype=np.float64)
    # the boundary hierarchy's regions at COLOUR_BELOW: the only structure kept below it
    pa, pb, ps = pairs
    n_coarse = tree.num_leaves()
    inside = ps <= COLOUR_BELOW
    adj = sp.coo_matrix(
        (np.ones(int(inside.sum())), (pa[inside], pb[inside])), shape=(n_coarse, n_coarse)
    )
    region_of_leaf = connected_components(adj, directed=False)[1]
    # fine regions: the connected pieces of the fine basins ∩ those regions (a basin can
    # cross a region's boundary more than once: its pieces are separate regions)
    fine, n, size, centroid, leaf_of = overlay_pieces(
        labels, region_of_leaf, fine_basins(image, False), image
    )
    fa, fb = adjacent_pairs(fine, n)
    if len(fa) == 0:
        return fine.astype(np.int32), 1, fa.astype(np.int32), fb.astype(np.int32), np.zeros(0)
    centroid /= size[:, None]
    region_of = region_of_leaf[leaf_of]
    # across two COLOUR_BELOW regions the strength is the boundary hierarchy's, which is the
    # same for any leaves on either side (ultrametric)
    across = region_of[fa] != region_of[fb]
    u = np.zeros(len(fa))
    u[across] = alt[tree.lowest_common_ancestor(leaf_of[fa[across]], leaf_of[fb[across]])]
    # Ward on the fine regions' RGB means, inside each of those regions: only their inner
    # pairs are candidates (the regions' trees are joined at +inf, never read)
    w = _inner_ward_heights(n, fa, fb, across, centroid, size) / labels.size
    s = np.where(across, u, COLOUR_BELOW * w / (w + WARD_SCALE))
    # made ultrametric by its canonical tree (the minimax strengths; a no-op up to rounding);
    # regions under min_area px are absorbed into their closest neighbour, as the boundary
    # hierarchy's are (every region above COLOUR_BELOW is a union of its leaves, which are at
    # least that large, so nothing changes there)
    fine, n, fa, fb, d = _ultrametric_pairs(fine, n, fa, fb, s, min_area)
    out = _cut(fine, n, fa, fb, d, LEAF_FLOOR)
    return fine_end(image, *out, min_area) if thin else out


def _cut(fine, n, fa, fb, d, floor: float):
    """The leaves of the fine regions joined at strengths ≤ ``floor``, and their pairs, as
    :func:`colour_levels` returns them (``d`` the ultrametric strength of each pair fa, fb)."""
    joined = d <= floor
    adj = sp.coo_matrix((np.ones(int(joined.sum())), (fa[joined], fb[joined])), shape=(n, n))
    n_leaves, leaf = connected_components(adj, directed=False)
    la, lb = leaf[fa[~joined]], leaf[fb[~joined]]
    lo, hi = np.minimum(la, lb), np.maximum(la, lb)
    # every fine boundary between the same two leaves has the same (ultrametric) strength
    key, first = np.unique(lo.astype(np.int64) * n_leaves + hi, return_index=True)
    return (
        leaf[fine].astype(np.int32),
        int(n_leaves),
        (key // n_leaves).astype(np.int32),
        (key % n_leaves).astype(np.int32),
        d[~joined][first],
    )


def fine_end(image, labels, n_leaves, pair_a, pair_b, pair_s, min_area: int = 0):
    """The leaves split along thin structures and texture, below λ = :data:`LEAF_FLOOR`.

    Each leaf is cut by :func:`thin_structures` and :func:`colour_pieces`; its pieces merge
    back by Ward inside it, at strengths LEAF_FLOOR · w / (w + WARD_SCALE) (w the Ward height
    per image pixel), the finest cut at :data:`FINE_END_FLOOR` being the new leaves. Every
    boundary between two old leaves keeps its strength, so every cut at λ ≥ LEAF_FLOOR, and
    what the brushes do there, is the same as without the fine end. Arguments and result as
    :func:`colour_levels` returns them.
    """
    key = thin_structures(image).astype(np.int32) * (TEXTURE_COLOURS + 1) + colour_pieces(image)
    ident = np.arange(n_leaves)
    fine, n, size, centroid, leaf_of = overlay_pieces(labels, ident, key, image)
    fa, fb = adjacent_pairs(fine, n)
    if n == n_leaves or len(fa) == 0:
        return labels, n_leaves, pair_a, pair_b, pair_s
    centroid /= size[:, None]
    across = leaf_of[fa] != leaf_of[fb]
    la, lb = leaf_of[fa], leaf_of[fb]
    keys = pair_a.astype(np.int64) * n_leaves + pair_b
    q = np.minimum(la, lb).astype(np.int64) * n_leaves + np.maximum(la, lb)
    u = np.zeros(len(fa))
    u[across] = pair_s[np.searchsorted(keys, q[across])]
    w = _inner_ward_heights(n, fa, fb, across, centroid, size) / labels.size
    s = np.where(across, u, LEAF_FLOOR * w / (w + WARD_SCALE))
    # a piece under min_area px joins its closest neighbour inside its leaf (its first merge:
    # every inner strength is below every strength between leaves)
    fine, n, fa, fb, d = _ultrametric_pairs(fine, n, fa, fb, s, min_area)
    return _cut(fine, n, fa, fb, d, FINE_END_FLOOR)


def _inner_ward_heights(n, fa, fb, across, centroid, size) -> np.ndarray:
    """The Ward height (float64 (P,)) at which each pair fa, fb of the n fine regions not
    ``across`` two groups merges, Ward run on the pairs inside groups only (``centroid`` (n, 3)
    RGB means, ``size`` (n,) px); 0 for the pairs across."""
    inner = ~across
    ward_parents, ward_alt = ward_linkage(n, fa[inner], fb[inner], centroid, size)
    w = np.zeros(len(fa))
    w[inner] = ward_alt[hg.Tree(ward_parents).lowest_common_ancestor(fa[inner], fb[inner])]
    return w


def _ultrametric_pairs(fine, n, fa, fb, s, min_area: int):
    """The fine regions (H, W) and their pairs after the canonical tree of the pair
    strengths ``s`` (P,): regions under ``min_area`` px absorbed into their closest neighbour
    (:func:`engine.region_tree.absorb_small_regions`). Returns (fine, n, fa, fb, d), ``d``
    each pair's ultrametric strength."""
    graph = hg.UndirectedGraph(n)
    graph.add_edges(fa, fb)
    tree, alt = hg.bpt_canonical(graph, s)
    if min_area > 1:
        group, n, fa, fb, d = absorb_small_regions(tree, alt, graph, fine.ravel(), min_area)
        return group[fine], n, fa, fb, d
    return fine, n, fa, fb, np.asarray(alt)[tree.lowest_common_ancestor(fa, fb)]
