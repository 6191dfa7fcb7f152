"""Stroke geometry from grouped tokens, on flat arrays (thesis 7.1)."""

from __future__ import annotations

import numpy as np

from engine.painting import curves, grouping, tokens
from engine.painting.config import PaintConfig
from engine.painting.flat import Flat
from engine.painting.strokes import Stroke


def build_strokes(
    tok: tokens.Tokens,
    groups: grouping.Groups,
    cfg: PaintConfig,
    layer: int,
    canvas: tuple[int, int] | None = None,
) -> list[Stroke]:
    """:func:`build_flat` as Stroke objects."""
    return build_flat(tok, groups, cfg, layer, canvas).to_strokes()


def build_flat(
    tok: tokens.Tokens,
    groups: grouping.Groups,
    cfg: PaintConfig,
    layer: int,
    canvas: tuple[int, int] | None = None,
) -> Flat:
    """Centre lines, widths and colours of all grouped strokes, computed on flat arrays.

    Moment strokes (thesis 7.1): token centroids are the control polygon of a B-spline, token
    widths its width coefficients, and the polygon is extended at both ends; a stroke of one
    token spans that token's major axis. Cone strokes (and ungrouped ones) use the ridge points
    directly. A stroke of a lone orphan point is a dab: one point, a disc of its width.
    canvas: (H, W) px; centre lines are clipped to [0, W] x [0, H] (an extended end stops at
    the edge: machines refuse points off their bed). Returns the strokes in painting order.
    """
    n = len(groups)
    if n == 0:
        return Flat.empty()
    sizes, flat, rev = groups.sizes, groups.tokens, groups.reversed
    g_off, gid, _ = curves.ragged(sizes)
    wts = tok.weight[flat]
    colour = np.stack([np.bincount(gid, wts * tok.colour[flat, c], n) for c in range(3)], 1)
    colour /= np.bincount(gid, wts, n)[:, None]
    first_tok = flat[g_off[:-1]]
    segment = tok.segment[first_tok]
    dab = (sizes == 1) & tok.orphan[first_tok]
    parts = []  # (stroke indices, points, widths, offsets)
    if cfg.grouping == "moments":
        spl = np.flatnonzero(~dab)
        parts.append((spl, *_moment_curves(tok, flat, g_off, sizes, spl, cfg)))
    else:
        counts = np.diff(tok.offsets)
        starts = tok.offsets[:-1]
        all_xy, all_w = tok.xy, tok.widths
        _, tid, j = curves.ragged(counts[flat])
        t = flat[tid]
        src = np.where(rev[tid], starts[t] + counts[t] - 1 - j, starts[t] + j)
        per = np.bincount(gid[tid], minlength=n)
        dab |= per == 1
        keep = ~dab
        sel = np.repeat(keep, per)
        off = np.concatenate([[0], np.cumsum(per[keep])])
        parts.append((np.flatnonzero(keep), all_xy[src][sel], all_w[src][sel], off))
    d = np.flatnonzero(dab)
    if len(d):
        # A dab is a touch of the brush: one point, which the renderer draws as a disc of the
        # width and a plotter as a dot (a stroke as long as it is wide tapers to a lens
        # covering about half of that disc, leaving bare canvas around every lone orphan).
        c, w = tok.pos[first_tok[d]], tok.width[first_tok[d]]
        parts.append((d, c.copy(), w.copy(), np.arange(len(d) + 1)))
    broad = np.zeros(n)  # the painting-order keys: widest width, first point
    head = np.zeros((n, 2))
    made = []
    for which, pts, wid, off in parts:
        if len(which) == 0:
            continue
        if canvas is not None:
            pts = np.clip(pts, 0.0, [float(canvas[1]), float(canvas[0])])
        pts, wid = curves.widest_first_all(pts, brush_widths(wid, cfg), off)
        pts = np.round(pts, 3) + 0.0
        wid = np.round(wid, 3) + 0.0
        # Python's round of each stroke's widest width (to 0.1 px, as painters sort brushes).
        broad[which] = [round(v, 1) for v in np.maximum.reduceat(wid, off[:-1]).tolist()]
        head[which] = pts[off[:-1]]
        rgb = np.clip(np.round(colour[which]), 0, 255).astype(np.int64)
        k = len(which)
        made.append(
            (
                which,
                Flat(
                    pts, wid, off.astype(np.int64), rgb, np.full(k, layer, np.int64), segment[which]
                ),
            )
        )
    which = np.concatenate([w for w, _ in made])
    flat = made[0][1]
    for _, f in made[1:]:
        flat = flat.then(f)
    pos = np.empty(n, np.int64)
    pos[which] = np.arange(n)
    return flat.take(pos[stroke_order(broad, segment, head)])


def stroke_order(broad: np.ndarray, segment: np.ndarray, head: np.ndarray) -> np.ndarray:
    """Painting order: broad strokes first, details over them (block in, then refine); ties
    broken by segment and position so the order is total and deterministic."""
    return np.lexsort((head[:, 1], head[:, 0], segment, -broad))


def painting_order(strokes: list[Stroke]) -> list[Stroke]:
    """Strokes sorted as :func:`build_strokes` returns them (by their widest width to 0.1 px,
    widest first, then segment, then first point)."""
    if not strokes:
        return strokes
    n_pts = np.array([len(s.points) for s in strokes], np.int64)
    off = np.concatenate([[0], np.cumsum(n_pts)[:-1]])
    wmax = np.maximum.reduceat(np.concatenate([s.widths for s in strokes]), off)
    broad = np.array([round(v, 1) for v in wmax.tolist()])
    head = np.array([s.points[0] for s in strokes])
    segment = np.array([s.segment for s in strokes], np.int64)
    return [strokes[i] for i in stroke_order(broad, segment, head).tolist()]


def brush_widths(widths: np.ndarray, cfg: PaintConfig) -> np.ndarray:
    """Brush width for medial widths (px): ``width_scale`` times wider, but at most
    ``max_overlap`` px wider on each side (a broad brush 1.5 times a 200 px segment would
    spill 50 px over its neighbours)."""
    return np.minimum(widths * cfg.width_scale, widths + 2 * cfg.max_overlap)


def _moment_curves(tok, flat, g_off, sizes, which, cfg):
    """Control polygons of the moment strokes ``which`` (indices of groups), extended at both
    ends and sampled as B-splines. Returns points, widths, offsets in the order of ``which``."""
    sz = sizes[which]
    first = g_off[which]
    single = sz == 1
    # Control points per stroke: one token -> 5 (its major axis, extended); k tokens -> k + 2.
    n_ctrl = np.where(single, 5, sz + 2)
    _, cid, cj = curves.ragged(n_ctrl)
    # Multi-token strokes: centroids, with the extension points added after.
    inner = np.clip(cj - 1, 0, sz[cid] - 1)
    t = flat[first[cid] + inner]
    ctrl = tok.pos[t].copy()
    cw = tok.width[t].copy()
    t0 = flat[first]
    t1 = flat[first + sz - 1]
    t0b = flat[first + np.minimum(1, sz - 1)]
    t1b = flat[first + np.maximum(sz - 2, 0)]
    # Extension (thesis 7.1): direction of the end pair, out past the end token's reach plus
    # half its width (a ridge ends about half a width from the segment's end).
    d0 = tok.pos[t0] - tok.pos[t0b]
    d1 = tok.pos[t1] - tok.pos[t1b]
    d0 = np.where(single[:, None], -tok.axis[t0], d0)
    d1 = np.where(single[:, None], tok.axis[t1], d1)
    d0 /= np.maximum(np.hypot(d0[:, 0], d0[:, 1]), 1e-9)[:, None]
    d1 /= np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-9)[:, None]
    # The brush's round tip spends its first half width growing, so the end points go out by
    # the brush's half width past where the ridge ends: the tip then covers the segment's end
    # instead of stopping short of it (BENCHMARKS.md, Painting, appendix).
    head_reach = tok.length[t0] / 2 + brush_widths(tok.width[t0], cfg) / 2
    tail_reach = tok.length[t1] / 2 + brush_widths(tok.width[t1], cfg) / 2
    head = tok.pos[t0] + d0 * head_reach[:, None]
    tail = tok.pos[t1] + d1 * tail_reach[:, None]
    is_head = cj == 0
    is_tail = cj == n_ctrl[cid] - 1
    ctrl[is_head] = head[cid[is_head]]
    ctrl[is_tail] = tail[cid[is_tail]]
    # One-token strokes: head, -L/2, centre, +L/2, tail along the major axis.
    s1 = single[cid] & ~is_head & ~is_tail
    frac = (cj[s1] - 2) / 2.0  # -0.5, 0, 0.5
    tt = t[s1]
    ctrl[s1] = tok.pos[tt] + tok.axis[tt] * (tok.length[tt] * frac)[:, None]
    return curves.bspline_strokes(ctrl, cw, n_ctrl, cfg.sample_step)
