"""What a State looks like: its regions, what changed between two Contents, its SVG drawing
and its painting.

Every view is a pure function of the Base and the State; the ones that cost most (the faces of
a Content, a State's stroke list) are kept in the Base's :class:`engine.cache.EngineCache`
under keys that name what they were computed from.
"""

from __future__ import annotations

import numpy as np

from engine.brushes.brush_stroke import SUBPIXEL, SUBPIXEL_BITS
from engine.brushes.context import content_faces as brush_faces
from engine.cache import cache_of
from engine.centre_lines import centre_lines
from engine.colour_levels import thin_structures
from engine.core.base import Base
from engine.core.state import Content, State, content_graph, state_hash
from engine.fit_merge import compact_faces, locked_edges
from engine.gradient_curves import curve_fills
from engine.gradients import (
    COMPACT_MIN_GAIN,
    COMPACT_MIN_SHARE,
    MIN_GAIN,
    MIN_SHARE,
    fit_linear_fills,
    region_moments,
)
from engine.presets import texture_rule
from engine.regions import Faces, region_colours, region_label_image
from engine.svg import DEFAULT_TOLERANCE, UNITS_PER_PX, to_lineart_svg, to_svg
from engine.texture import texture_overlay


def content_faces(base: Base, content: Content) -> Faces:
    """The regions of a Content (kept in the Base's cache by the brushes package)."""
    return brush_faces(base, content)


def state_faces(base: Base, state: State) -> Faces:
    """The regions of a State's Content."""
    return content_faces(base, state.content)


def _leaf_labels(base: Base, content: Content) -> np.ndarray:
    """(H, W) int32 leaf id of every pixel (the Base's until a Freehand insertion)."""
    t = content.topology
    return base.hierarchy.labels if t is None else t.labels


def region_labels(base: Base, state: State) -> np.ndarray:
    """(H, W) int32 region id of every pixel at this State."""
    return region_label_image(_leaf_labels(base, state.content), state_faces(base, state))


def render_svg(
    base: Base,
    state: State,
    outline: bool = False,
    tolerance: float = DEFAULT_TOLERANCE,
    gradients: bool = False,
    palette: str = "mean",
    keep: float = 1.0,
    texture: bool = False,
) -> str:
    """The State's drawing as an SVG document.

    ``gradients``: a region may be filled with a linear gradient fitted to its pixels
    (:mod:`engine.gradients`); ``palette``: "mean" colours or "ink" (a pen drawing,
    :func:`engine.svg.to_lineart_svg`); ``keep`` < 1: neighbouring regions merged
    by fit to at most that share of the leaf regions (:func:`engine.fit_merge.compact_faces`;
    the edges a user forced or drew stay); ``texture``: a compact drawing spends a share of
    its paths on texture blobs over the fills (:func:`engine.presets.texture_rule`).
    """
    f = state_faces(base, state)
    t = state.content.topology
    leaves = base if t is None else t  # both carry leaf_sum / leaf_count
    graph = content_graph(base, state.content)
    blobs, blob_rule = 0, None
    if keep < 1.0:
        labels = region_label_image(_leaf_labels(base, state.content), f)
        moments = region_moments(base.image, labels, f.n_regions)
        locked = locked_edges(state.content.forced, graph.edge_regions.shape[0])
        if texture and palette == "mean" and not outline:
            blob_rule = texture_rule(keep)
        share = 0.0 if blob_rule is None else blob_rule.share
        cut_regions = f.n_regions
        f = compact_faces(
            graph, f, moments, keep * (1 - share), locked, gradients and palette == "mean"
        )
        # blobs take the paths the merge freed, never more than the cut's own regions (a
        # coarse cut exported compact stays coarse)
        total = round(keep * f.leaf_region.shape[0])
        blobs = max(0, min(round(share * total), total - f.n_regions, cut_regions - f.n_regions))
    colours = region_colours(leaves.leaf_sum, leaves.leaf_count, f)
    fills = None
    if palette == "ink":
        lines = centre_lines(thin_structures(base.image, dark_only=True))
        geometry = state.content.geometry
        return to_lineart_svg(graph, f, colours, lines, geometry, tolerance)
    if gradients and not outline:
        labels = region_label_image(_leaf_labels(base, state.content), f)
        # a compact drawing fills as its merge judged its regions (engine.fit_merge)
        rule = (COMPACT_MIN_GAIN, COMPACT_MIN_SHARE) if keep < 1.0 else (MIN_GAIN, MIN_SHARE)
        fills = fit_linear_fills(base.image, labels, f.n_regions, *rule)
        if keep < 1.0:
            # its few large regions shade along a curve where that pays (engine.gradient_curves)
            fills = curve_fills(base.image, labels, fills)
    overlay = ""
    if blobs:
        labels = region_label_image(_leaf_labels(base, state.content), f)
        overlay = texture_overlay(
            base.image,
            labels,
            colours,
            fills,
            blobs,
            UNITS_PER_PX,
            blob_rule.threshold,
            blob_rule.min_pixels,
        )
    return to_svg(graph, f, colours, state.content.geometry, outline, tolerance, fills, overlay)


def _topology_digest(c: Content) -> str:
    return "" if c.topology is None else c.topology.digest


def diff_contents(base: Base, old: Content, new: Content) -> dict:
    """What changed between two contents, for clients: edges, regions, λ, geometry."""
    fo, fn = content_faces(base, old), content_faces(base, new)
    # Freehand appends edge ids: compare visibility over the longer id range
    n = max(fo.visible.shape[0], fn.visible.shape[0])
    vo, vn = np.zeros(n, bool), np.zeros(n, bool)
    vo[: fo.visible.shape[0]] = fo.visible
    vn[: fn.visible.shape[0]] = fn.visible
    changed_vis = np.flatnonzero(vo != vn)
    og, ng = old.geometry, new.geometry
    # An override a brush left alone is the same array in both (States share what is
    # unchanged): only the others need comparing, which matters once hundreds accumulate.
    geom_changed = sorted(
        k
        for k in og.keys() | ng.keys()
        if (k in og) != (k in ng) or (og[k] is not ng[k] and not np.array_equal(og[k], ng[k]))
    )
    return {
        "lambda": new.lam,
        "shown": np.flatnonzero(vn & ~vo).tolist(),
        "hidden": np.flatnonzero(vo & ~vn).tolist(),
        "n_edges": int(fn.visible.shape[0]),
        "topology_changed": _topology_digest(old) != _topology_digest(new),
        "edges_changed": int(changed_vis.shape[0]),
        "geometry": geom_changed,
        "regions_before": fo.n_regions,
        "regions_after": fn.n_regions,
        "paint_changed": old.paint != new.paint or old.enhancements != new.enhancements,
    }


def brush_mask(shape: tuple[int, int], points: np.ndarray, radius: float) -> np.ndarray:
    """(H, W) bool: pixels whose centre lies within ``radius`` of the polyline (area coords).

    OpenCV draws in integer coordinates; with ``shift`` it reads them as fixed point with that
    many fractional bits, so the polyline and the caps' radius are passed in units of
    1/``SUBPIXEL`` px and keep their sub-pixel position. Pixel centres sit at half-integer area
    coordinates, hence the 0.5 offset.
    """
    import cv2

    mask = np.zeros(shape, dtype=np.uint8)
    fixed = np.rint((np.asarray(points, float) - 0.5) * SUBPIXEL).astype(np.int32)
    centre = fixed.reshape(-1, 1, 2)
    thickness = max(1, int(round(2 * radius)))
    cv2.polylines(
        mask, [centre], False, 1, thickness=thickness, lineType=cv2.LINE_8, shift=SUBPIXEL_BITS
    )
    cap = int(round(radius * SUBPIXEL))
    for x, y in fixed:  # round caps at both ends
        cv2.circle(mask, (int(x), int(y)), cap, 1, -1, cv2.LINE_8, shift=SUBPIXEL_BITS)
    return mask.astype(bool)


def stroke_list(base: Base, state: State):
    """The State's painting (an ``engine.painting.StrokeList``), kept in the Base's cache.

    The paint settings are the last ``paint.configured`` (defaults before one), the segments
    the luminance levels or the current regions, then each enhancement in order.
    """
    from engine.painting import PaintConfig, enhance, paint

    def make():
        c = state.content
        config = PaintConfig.from_payload(c.paint or {})
        labels = region_labels(base, state) if config.source == "regions" else None
        strokes = paint(base.image, config, labels)
        for e in c.enhancements:
            mask = brush_mask(base.shape, np.asarray(e["mask_points"], float), e["radius"])
            strokes = enhance(base.image, strokes, mask, e["levels"], config)
        return strokes

    return cache_of(base).get_or_make(("strokes", state_hash(state)), make)
