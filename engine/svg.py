"""SVG export of a contour map: each visible chain fitted once, shared by its two regions.

Visible edges meeting at a junction whose other edges are hidden are joined into one chain
first, so curves are not cut where nothing meets. Every chain is fitted with cubic Béziers
once; a region's path walks its chains (reversed where the region lies on the other side),
so neighbouring fills share exactly the same curve: no gaps, no overlaps. Holes are separate
subpaths under the even-odd rule. The chains are vectorised numpy, the fit and the path text
compiled (:mod:`engine.bezier`, :mod:`engine.svg_text`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.bezier import Fit, fit_polylines
from engine.centre_lines import CentreLines
from engine.chains import order_chains
from engine.contour_graph import OUTSIDE, ContourGraph
from engine.gradients import LinearFills, gradient_defs
from engine.regions import Faces
from engine.svg_text import fill_paths, outline_paths, stroke_paths

DEFAULT_TOLERANCE = 0.5  # px: how far a fitted curve may stray from the crack midpoints
# Path coordinates are integers in 1/100 px, scaled back by the viewBox (as potrace writes
# integers under a transform): exact to 0.01 px, shorter, and much faster to format.
UNITS_PER_PX = 100
# px: width of the seam layer, every inner chain stroked beneath the fills (see seam_layer)
SEAM_WIDTH = 2.0


@dataclass(frozen=True)
class VisibleChains:
    """Visible edges joined into chains, oriented with the lower region on the normal side.

    Attributes
    ----------
    edge_seq : (V,) int64 visible edge ids, chain after chain, each chain in order.
    edge_flipped : (V,) bool, edge walked against its stored direction.
    edge_offsets : (C + 1,) int64 into ``edge_seq``.
    regions : (C, 2) int32 (normal-side region, other region); normal < other, -1 outside.
    nodes : (C, 2) int32 first and last node, -1 for closed chains.
    closed : (C,) bool.
    pts, offsets : the fitting polylines, (P, 2) float64 and (C + 1,) int64.
    """

    edge_seq: np.ndarray
    edge_flipped: np.ndarray
    edge_offsets: np.ndarray
    regions: np.ndarray
    nodes: np.ndarray
    closed: np.ndarray
    pts: np.ndarray
    offsets: np.ndarray

    @property
    def n_chains(self) -> int:
        return int(self.regions.shape[0])

    @property
    def is_frame(self) -> np.ndarray:
        return self.regions[:, 0] < 0


def _ranges(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated ``arange(counts[i])`` and the owner ``i`` of every element."""
    owner = np.repeat(np.arange(counts.shape[0]), counts)
    first = np.r_[0, np.cumsum(counts)[:-1]]
    return np.arange(owner.shape[0]) - first[owner], owner


def visible_chains(
    graph: ContourGraph, f: Faces, geometry: dict[int, np.ndarray] | None = None
) -> VisibleChains:
    """Join the visible edges of ``f`` into chains and build their fitting polylines.

    ``geometry`` maps an edge id to an override polyline (n, 2) float (smoothing) that runs
    in the edge's stored direction between the same end points.
    """
    geometry = geometry or {}
    vis = np.flatnonzero(f.visible)
    ra = graph.edge_regions[vis, 0]
    rb = graph.edge_regions[vis, 1]
    reg_n = np.where(ra == OUTSIDE, -1, f.leaf_region[np.maximum(ra, 0)])
    reg_o = f.leaf_region[rb]
    flip = reg_n > reg_o
    lo, hi = np.where(flip, reg_o, reg_n), np.where(flip, reg_n, reg_o)
    n0, n1 = graph.edge_nodes[vis, 0], graph.edge_nodes[vis, 1]
    start = np.where(flip, n1, n0)
    end = np.where(flip, n0, n1)
    n_nodes = max(graph.n_nodes, 1)
    has_nodes = start >= 0
    degree = np.bincount(np.concatenate([start[has_nodes], end[has_nodes]]), minlength=n_nodes)
    starting_here = np.full(n_nodes, -1, dtype=np.int64)
    starting_here[start[has_nodes]] = np.flatnonzero(has_nodes)
    succ = np.full(vis.shape[0], -1, dtype=np.int64)
    joinable = has_nodes & (degree[np.maximum(end, 0)] == 2)
    succ[joinable] = starting_here[end[joinable]]
    seq, is_start, is_cycle = order_chains(succ)
    chain_of = np.cumsum(is_start) - 1
    n_chains = int(is_start.sum())
    edge_offsets = np.r_[np.flatnonzero(is_start), seq.shape[0]].astype(np.int64)
    first_local = seq[is_start]
    last_local = seq[np.r_[is_start[1:], True]]
    regions = np.stack([lo[first_local], hi[first_local]], axis=1).astype(np.int32)
    closed = is_cycle | (start[first_local] < 0)
    nodes = np.where(
        closed[:, None], -1, np.stack([start[first_local], end[last_local]], axis=1)
    ).astype(np.int32)

    # Source points: the graph's corners, with smoothed overrides appended.
    src = graph.points.astype(np.float64)
    off = graph.offsets[:-1].copy()
    length = np.diff(graph.offsets)
    if geometry:
        extra, at = [], src.shape[0]
        for k in sorted(geometry):
            g = np.asarray(geometry[k], dtype=np.float64)
            off[k], length[k] = at, g.shape[0]
            extra.append(g)
            at += g.shape[0]
        src = np.concatenate([src, *extra])

    # Corner sequence of every chain: its edges in order, shared end points once.
    e = vis[seq]
    rev = flip[seq]
    drop = (~is_start).astype(np.int64)
    counts = length[e] - drop
    j, owner = _ranges(counts)
    j = j + drop[owner]
    le = length[e][owner]
    corners = src[off[e][owner] + np.where(rev[owner], le - 1 - j, j)]
    corner_chain = chain_of[owner]
    chain_counts = np.bincount(corner_chain, minlength=n_chains)
    k, _ = _ranges(chain_counts)

    # Fitting polylines. Inner chains: crack midpoints (ends kept exact where chains meet);
    # the frame: its turning corners only, since it is straight and the image's corner
    # pixels would be cut off by midpoints.
    frame = regions[:, 0] < 0
    n_c = chain_counts[corner_chain]
    same_next = np.r_[corner_chain[1:] == corner_chain[:-1], False]
    mids = 0.5 * (corners[:-1] + corners[1:])
    mid_idx = np.flatnonzero(same_next[:-1] & ~frame[corner_chain[:-1]])
    c_frame = frame[corner_chain]
    c_closed = closed[corner_chain]
    keep_corner = ~c_frame & ~c_closed & ((k == 0) | (k == n_c - 1))
    d_prev = np.r_[np.zeros((1, 2)), corners[1:] - corners[:-1]]
    d_next = np.r_[corners[1:] - corners[:-1], np.zeros((1, 2))]
    turns = np.any(d_prev != d_next, axis=1)
    keep_corner |= c_frame & ((k == 0) | (k == n_c - 1) | turns)
    corner_idx = np.flatnonzero(keep_corner)
    # Closed inner chains repeat their first midpoint at the end.
    if mid_idx.shape[0]:
        starts = np.r_[True, corner_chain[mid_idx[1:]] != corner_chain[mid_idx[:-1]]]
        first_mid = mid_idx[starts]
    else:  # only the frame is visible: one region (λ above every boundary)
        first_mid = mid_idx
    repeat_idx = first_mid[closed[corner_chain[first_mid]]]
    pts = np.concatenate([corners[corner_idx], mids[mid_idx], mids[repeat_idx]])
    p_chain = np.concatenate(
        [corner_chain[corner_idx], corner_chain[mid_idx], corner_chain[repeat_idx]]
    )
    p_pos = np.concatenate([2 * k[corner_idx], 2 * k[mid_idx] + 1, 2 * n_c[repeat_idx] + 2])
    order = np.lexsort((p_pos, p_chain))
    pts = pts[order]
    offsets = np.r_[0, np.cumsum(np.bincount(p_chain, minlength=n_chains))].astype(np.int64)
    return VisibleChains(
        edge_seq=e,
        edge_flipped=rev,
        edge_offsets=edge_offsets,
        regions=regions,
        nodes=nodes,
        closed=closed,
        pts=pts,
        offsets=offsets,
    )


def segment_units(fit: Fit) -> np.ndarray:
    """(S, 8) int64: every segment's control points in 1 / UNITS_PER_PX px."""
    return np.rint(fit.ctrl.reshape(-1, 8) * UNITS_PER_PX).astype(np.int64)


def region_cycles(
    chains: VisibleChains,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every region's boundary as closed trails of half-chains.

    A half-chain is a chain walked with one of its regions on the normal side: forwards for
    the lower region, backwards for the higher. Around any node a region has as many
    half-chains arriving as leaving, so pairing the k-th arrival with the k-th departure at
    each (region, node) makes the successor relation a permutation, whose cycles are closed
    trails: the subpaths of the region's even-odd path.

    Returns, in trail order with each region's trails together: ``half_chain`` (H,) chain
    ids, ``half_rev`` (H,) bool, ``trail_start`` (H,) bool marking each trail's first
    half-chain, and ``half_region`` (H,) the region each half-chain bounds.
    """
    c = np.arange(chains.n_chains)
    inner = chains.regions[:, 0] >= 0
    half_chain = np.concatenate([c[inner], c])
    half_rev = np.r_[np.zeros(int(inner.sum()), bool), np.ones(c.shape[0], bool)]
    half_region = np.concatenate([chains.regions[inner, 0], chains.regions[:, 1]]).astype(np.int64)
    n0, n1 = chains.nodes[half_chain, 0], chains.nodes[half_chain, 1]
    leave = np.where(half_rev, n1, n0).astype(np.int64)
    arrive = np.where(half_rev, n0, n1).astype(np.int64)
    n_h = half_chain.shape[0]
    span = int(max(chains.nodes.max(initial=0), 0)) + 2
    closed = chains.closed[half_chain]
    # A closed chain is a trail by itself: give it a private node.
    private = span + np.arange(n_h)
    leave = np.where(closed, private, leave)
    arrive = np.where(closed, private, arrive)
    width = span + n_h
    out_key = half_region * width + leave
    in_key = half_region * width + arrive
    out_order = np.argsort(out_key, kind="stable")
    in_order = np.argsort(in_key, kind="stable")
    if not np.array_equal(out_key[out_order], in_key[in_order]):
        raise ValueError("svg: a region boundary is not closed")
    succ = np.empty(n_h, dtype=np.int64)
    succ[in_order] = out_order
    seq, trail_start, _ = order_chains(succ)
    # Trails of one region together, regions in id order, trails in order of first element.
    trail_id = np.cumsum(trail_start) - 1
    region_of_trail = half_region[seq[trail_start]]
    order = np.lexsort((np.arange(seq.shape[0]), region_of_trail[trail_id]))
    seq = seq[order]
    trail_start = trail_start[order]
    return half_chain[seq], half_rev[seq], trail_start, half_region[seq]


def seam_layer(
    chains: VisibleChains,
    q: np.ndarray,
    fit: Fit,
    colours: np.ndarray,
    paint: np.ndarray | None = None,
) -> str:
    """The inner chains stroked beneath the fills, each in the colour of its lower region.

    Two anti-aliased fills meeting on a curve each cover a boundary pixel only partly, and a
    renderer compositing them one after the other lets the background show through the
    seam. Beneath both, a stroke in the colour of the region drawn first (the lower id) fills
    that gap exactly: over it, the first fill at coverage ``a`` then the second at ``1 - a``
    composite to ``a·first + (1 - a)·second``, what a single exact coverage would give. The
    stroke is hidden wherever the fills are opaque, so no edge moves. A region with a
    gradient (``paint``, as :func:`engine.svg_text.fill_paths`) strokes with its gradient.
    """
    inner = np.flatnonzero(~chains.is_frame)
    owner = chains.regions[inner, 0]
    order = np.argsort(owner, kind="stable")
    body = stroke_paths(q, fit.is_line, fit.seg_offsets, inner[order], owner[order], colours, paint)
    width = round(SEAM_WIDTH * UNITS_PER_PX)
    return (
        f'<g fill="none" stroke-width="{width}" stroke-linejoin="round" '
        f'stroke-linecap="round">\n{body}</g>\n'
    )


def to_svg(
    graph: ContourGraph,
    f: Faces,
    colours: np.ndarray,
    geometry: dict[int, np.ndarray] | None = None,
    outline: bool = False,
    tolerance: float = DEFAULT_TOLERANCE,
    fills: LinearFills | None = None,
    overlay: str = "",
) -> str:
    """The SVG document of the map: filled regions (mean colours) or outlines only.

    ``fills``: regions drawn with a fitted linear gradient instead of their flat colour;
    ``overlay``: SVG elements drawn over the fills (:func:`engine.texture.blob_paths`).
    """
    h, w = graph.shape
    chains = visible_chains(graph, f, geometry)
    fit = fit_polylines(chains.pts, chains.offsets, chains.closed, tolerance, chains.is_frame)
    q = segment_units(fit)
    head = (
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}" height="{h}" '
        f'viewBox="0 0 {w * UNITS_PER_PX} {h * UNITS_PER_PX}">\n'
    )
    if outline:
        inner = np.flatnonzero(~chains.is_frame)
        body = outline_paths(q, fit.is_line, fit.seg_offsets, inner)
        return (
            head
            + f'<g fill="none" stroke="#000" stroke-width="{UNITS_PER_PX}">\n'
            + body
            + "</g>\n</svg>\n"
        )
    half_chain, half_rev, trail_start, half_region = region_cycles(chains)
    paint = None if fills is None else fills.paint_index(colours.shape[0])
    defs = "" if fills is None else gradient_defs(fills, UNITS_PER_PX)
    body = fill_paths(
        q,
        fit.is_line,
        fit.seg_offsets,
        half_chain,
        half_rev,
        trail_start,
        half_region,
        colours,
        paint,
    )
    seams = seam_layer(chains, q, fit, colours, paint)
    return (
        head + defs + seams + '<g fill-rule="evenodd">\n' + body + "</g>\n" + overlay + "</svg>\n"
    )


# lineart: the luma step across a chain (Rec. 601, levels) that draws it, and the step at which
# its stroke reaches its widest
LINE_CONTRAST = 24.0
LINE_FULL = 96.0
LINE_WIDTHS = (0.5, 1.0, 1.5, 2.0)  # px: the stroke widths a contrast is rounded to


def _luma(colours: np.ndarray) -> np.ndarray:
    return np.asarray(colours, dtype=np.float64) @ np.array([0.299, 0.587, 0.114])


def _polyline_d(xy: np.ndarray) -> str:
    first, rest = xy[0], xy[1:]
    return f"{first[0]} {first[1]}" + "".join(f"L{x} {y}" for x, y in rest.tolist())


def to_lineart_svg(
    graph: ContourGraph,
    f: Faces,
    colours: np.ndarray,
    lines: CentreLines,
    geometry: dict[int, np.ndarray] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> str:
    """A pen drawing of the map in black on white: every boundary across which the lightness
    (Rec. 601 luma of ``colours``, (R, 3) uint8) steps by :data:`LINE_CONTRAST` or more
    stroked, wider the larger the step (:data:`LINE_WIDTHS`), and the thin dark structures'
    centre lines (``lines``) stroked with their own widths. No fills.
    """
    h, w = graph.shape
    chains = visible_chains(graph, f, geometry)
    fit = fit_polylines(chains.pts, chains.offsets, chains.closed, tolerance, chains.is_frame)
    q = segment_units(fit)
    luma = _luma(colours)
    inner = np.flatnonzero(~chains.is_frame)
    ra, rb = chains.regions[inner, 0], chains.regions[inner, 1]
    step = np.abs(luma[ra] - luma[rb])
    drawn = step >= LINE_CONTRAST
    widths = np.asarray(LINE_WIDTHS)
    share = np.clip((step - LINE_CONTRAST) / (LINE_FULL - LINE_CONTRAST), 0.0, 1.0)
    width_class = np.rint(share * (widths.shape[0] - 1)).astype(np.int64)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}" height="{h}" '
        f'viewBox="0 0 {w * UNITS_PER_PX} {h * UNITS_PER_PX}">\n',
        f'<rect width="{w * UNITS_PER_PX}" height="{h * UNITS_PER_PX}" fill="#fff"/>\n',
    ]
    for c, width in enumerate(widths.tolist()):
        sel = inner[drawn & (width_class == c)]
        if sel.shape[0]:
            parts.append(
                f'<g fill="none" stroke="#000" stroke-width="{round(width * UNITS_PER_PX)}" '
                'stroke-linecap="round" stroke-linejoin="round">\n'
                + outline_paths(q, fit.is_line, fit.seg_offsets, sel)
                + "</g>\n"
            )
    for k in range(lines.n_lines):
        xy = np.rint(lines.points[lines.offsets[k] : lines.offsets[k + 1]] * UNITS_PER_PX)
        parts.append(
            f'<path d="M{_polyline_d(xy.astype(np.int64))}" fill="none" stroke="#000" '
            f'stroke-width="{round(lines.width[k] * UNITS_PER_PX)}" stroke-linecap="round" '
            'stroke-linejoin="round"/>\n'
        )
    parts.append("</svg>\n")
    return "".join(parts)
