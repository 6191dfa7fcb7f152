"""Grouping tokens into strokes (thesis 6.2-6.4).

A grouping is a :class:`Groups`: strokes as ordered runs of token indices, each token maybe
reversed. ``group_moments`` is the
Prim-like merge of token moments with the 45 degree test, then orphan attachment;
``group_cones`` merges chains whose end cones (7 px) reach each other. Tokens of different
segments are only joined when cross-region merging is on and their colours are close (6.4).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from engine.painting import _grouping_kernels
from engine.painting.config import PaintConfig
from engine.painting.tokens import Tokens


@dataclass(frozen=True)
class Groups:
    """Strokes as flat arrays: stroke k is the tokens ``tokens[offsets[k]:offsets[k + 1]]`` in
    order, token i drawn reversed when ``reversed[i]``; strokes ordered by their first token."""

    sizes: np.ndarray
    tokens: np.ndarray
    reversed: np.ndarray

    def __len__(self) -> int:
        return len(self.sizes)


class _Chains:
    """Strokes under construction: ordered token lists with O(1) end lookup."""

    def __init__(self, n: int):
        self.of = list(range(n))
        self.items: dict[int, list[int]] = {t: [t] for t in range(n)}
        self.rev = [False] * n

    def end_of(self, t: int) -> str | None:
        """'head', 'tail', 'both' (single token) or None when t is inside its stroke."""
        s = self.items[self.of[t]]
        if len(s) == 1:
            return "both"
        return "head" if s[0] == t else "tail" if s[-1] == t else None

    def neighbour(self, t: int) -> int | None:
        """The token next to end token t inside its stroke."""
        s = self.items[self.of[t]]
        if len(s) == 1:
            return None
        return s[1] if s[0] == t else s[-2]

    def join(self, a: int, b: int) -> None:
        """Join the stroke ending at a to the stroke starting at b (flipping either as needed)."""
        sa, sb = self.of[a], self.of[b]
        la, lb = self.items.pop(sa), self.items.pop(sb)
        if la[-1] != a:
            la.reverse()
            for t in la:
                self.rev[t] = not self.rev[t]
        if lb[0] != b:
            lb.reverse()
            for t in lb:
                self.rev[t] = not self.rev[t]
        merged = la + lb
        self.items[sa] = merged
        for t in lb:
            self.of[t] = sa

    def strokes(self) -> Groups:
        items = sorted(self.items.values(), key=lambda s: s[0])
        sizes = np.fromiter(map(len, items), np.int64, len(items))
        flat = np.fromiter(itertools.chain.from_iterable(items), np.int64, int(sizes.sum()))
        return Groups(sizes, flat, np.array(self.rev, bool)[flat])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.hypot(v[..., 0], v[..., 1])
    return v / np.where(n > 0, n, 1)[..., None]


def _compatible(tok: Tokens, i: np.ndarray, j: np.ndarray, cfg: PaintConfig) -> np.ndarray:
    same = tok.segment[i] == tok.segment[j]
    if not cfg.cross_region:
        return same
    close = np.abs(tok.colour[i] - tok.colour[j]).mean(1) <= cfg.cross_region_colour
    return same | close


def _outward(tok: Tokens, ch: _Chains, t: int, toward: np.ndarray) -> np.ndarray:
    """Direction in which stroke end token t continues: away from its stroke neighbour, or
    along its own major axis (signed to face ``toward``) when it is alone."""
    nb = ch.neighbour(t)
    if nb is not None:
        return _unit(tok.pos[t] - tok.pos[nb])
    a = tok.axis[t]
    return a if np.dot(a, toward - tok.pos[t]) >= 0 else -a


def group_moments(tok: Tokens, cfg: PaintConfig) -> Groups:
    """Prim-like merge of tokens by weighted moments, then orphan attachment (thesis 6.2).

    Edges join tokens whose centroids are within a distance tolerance (half their lengths plus
    ``merge_gap`` plus a quarter of their widths); cost = normalised distance + orientation
    difference + colour difference. In rising cost order a merge succeeds when both tokens end
    their strokes, the stroke directions at both ends point at the other token within
    ``merge_angle`` and make an angle under ``merge_angle`` with each other.
    """
    regular = np.flatnonzero(~tok.orphan)
    cos_merge = np.cos(np.radians(cfg.merge_angle))
    i = j = np.zeros(0, np.int64)
    if len(regular) > 1:
        i, j, d = _pairs(
            tok.pos[regular],
            tok.length[regular]
            + cfg.merge_gap
            + (1.0 if cfg.cross_region else 0.5) * tok.width[regular],
            None if cfg.cross_region else tok.segment[regular],
        )
        i, j = regular[i], regular[j]
        tol = 0.5 * (tok.length[i] + tok.length[j]) + cfg.merge_gap
        tol += 0.25 * (tok.width[i] + tok.width[j])
        # Across a segment boundary each ridge stops half a width short of it (thesis 6.4).
        tol += np.where(tok.segment[i] != tok.segment[j], 0.5 * (tok.width[i] + tok.width[j]), 0)
        ok = (d <= tol) & (d > 0.25) & _compatible(tok, i, j, cfg)
        i, j, d, tol = i[ok], j[ok], d[ok], tol[ok]
        dtheta = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", tok.axis[i], tok.axis[j])), 0, 1))
        dcol = np.abs(tok.colour[i] - tok.colour[j]).mean(1) / 255.0
        cost = d / tol + dtheta / (np.pi / 2) + 4 * dcol
        # Pairs whose own axes already fail the 45 degree test are never tried (most pairs; the
        # test below uses the stroke's direction once a token is inside a stroke).
        u = (tok.pos[j] - tok.pos[i]) / d[:, None]
        ai, aj = tok.axis[i], tok.axis[j]
        fits = np.abs(np.einsum("ij,ij->i", ai, u)) >= cos_merge
        fits &= np.abs(np.einsum("ij,ij->i", aj, u)) >= cos_merge
        fits &= np.cos(dtheta) >= cos_merge
        order = np.lexsort((j, i, cost))
        order = order[fits[order]]
        i, j = i[order], j[order]
    st = _merged(len(tok), i, j, tok, cos_merge)
    _attach_orphans(tok, st, cfg)
    _absorb_orphans(tok, st)
    return st.groups()


@dataclass
class _Linked:
    """Strokes under construction as linked lists of tokens (arrays over tokens): ``of`` the
    stroke (root id) of each token, ``head``/``tail``/``size`` per root (size 0: gone),
    ``nxt``/``prv`` links, ``rev`` draw reversed; ``roots`` the live strokes in the order
    the Prim-like merge leaves them (untouched ones first, then by their last join)."""

    of: np.ndarray
    head: np.ndarray
    tail: np.ndarray
    size: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray
    rev: np.ndarray
    roots: np.ndarray

    def groups(self) -> Groups:
        """The strokes ordered by their first token."""
        alive = np.flatnonzero(self.size > 0)
        order = alive[np.argsort(self.head[alive], kind="stable")]
        flat = _grouping_kernels.walk_strokes(order, self.head, self.size, self.nxt)
        return Groups(self.size[order].astype(np.int64), flat, self.rev[flat])


def _merged(n: int, i: np.ndarray, j: np.ndarray, tok: Tokens, cos_merge: float) -> _Linked:
    """Run the merge over the candidate pairs (i, j) in order (a compiled loop on linked
    lists)."""
    of, head, tail, size, nxt, prv, rev, joined = _grouping_kernels.merge_moments(
        np.ascontiguousarray(i, np.int64), np.ascontiguousarray(j, np.int64),
        np.ascontiguousarray(tok.pos, np.float64), np.ascontiguousarray(tok.axis, np.float64),
        float(cos_merge), n,
    )  # fmt: skip
    alive = size > 0
    ids = np.arange(n)
    once = alive & (joined >= 0)
    roots = np.concatenate([ids[alive & (joined == -1)], ids[once][np.argsort(joined[once])]])
    return _Linked(of, head, tail, size, nxt, prv, rev, roots)


def _absorb_orphans(tok: Tokens, st: _Linked) -> None:
    """Drop orphans still alone whose dab would lie (all but two pixels) inside the body of a token
    of another stroke of the same segment: it would repaint paint already laid. These are mostly
    ridge points of boundary noise, which the thesis notes the medial axis is very sensitive
    to; its residual orphans are painted, here they are dropped (an economy)."""
    alive = np.flatnonzero(st.size > 0)
    lone_arr = st.head[alive[(st.size[alive] == 1) & tok.orphan[st.head[alive]]]]
    body = np.flatnonzero(~tok.orphan)
    if len(lone_arr) == 0 or len(body) == 0:
        return
    tree = cKDTree(tok.pos[body])
    dist, k = tree.query(tok.pos[lone_arr], k=min(4, len(body)))
    dist, k = dist.reshape(len(lone_arr), -1), k.reshape(len(lone_arr), -1)
    near = body[k]
    reach = 0.5 * tok.width[near] + 0.5 * tok.width[lone_arr][:, None] + 2.0
    inside = (dist <= reach) & (tok.segment[near] == tok.segment[lone_arr][:, None])
    st.size[st.of[lone_arr[inside.any(1)]]] = 0


def _ball(queries: np.ndarray, radius: np.ndarray, targets: np.ndarray):
    """(query, target) index pairs with |query - target| <= radius[query], by query then
    target (the cKDTree ball query, without a Python list per query)."""
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    cell = float(max(np.median(radius), 2.0)) if len(radius) else 1.0
    q, t = queries.astype(np.float64), targets.astype(np.float64)
    one_group = np.zeros(max(len(q), len(t)), np.int64)
    return _grouping_kernels.ball_pairs(
        np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1]), radius,
        np.ascontiguousarray(t[:, 0]), np.ascontiguousarray(t[:, 1]), cell,
        one_group, one_group, np.zeros(0),
    )  # fmt: skip


def _pairs(
    pos: np.ndarray, reach: np.ndarray, group: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All index pairs i < j with |pos_i - pos_j| <= max(reach_i, reach_j) (and the same
    ``group``, when given), ordered by (i, j), and their distances."""
    if len(pos) < 2:
        e = np.zeros(0, np.int64)
        return e, e, np.zeros(0)
    reach = np.ascontiguousarray(reach, dtype=np.float64)
    g = np.zeros(len(pos), np.int64) if group is None else np.asarray(group, np.int64)
    p = pos.astype(np.float64)
    cell = float(max(np.median(reach), 2.0))
    x, y = np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])
    g = np.ascontiguousarray(g)
    a, b = _grouping_kernels.ball_pairs(x, y, reach, x, y, cell, g, g, reach)
    i, j = np.minimum(a, b), np.maximum(a, b)
    order = np.argsort(i * len(pos) + j, kind="stable")
    i, j = i[order], j[order]
    return i, j, np.hypot(*(p[i] - p[j]).T)


def _attach_orphans(tok: Tokens, st: _Linked, cfg: PaintConfig) -> None:
    """Attach orphans lying in the 45 degree cone at a stroke end, out to twice the hypotenuse of
    the end token's semi-axes (thesis 6.2). Repeated while attachments happen: an attached
    orphan becomes the stroke's end, facing on from the old end with the old end's reach; each
    pass gives an end at most one orphan, cheapest first."""
    orphans = np.flatnonzero(tok.orphan)
    if len(orphans) == 0 or len(orphans) == len(tok):
        return
    cos_cone = np.cos(np.radians(cfg.merge_angle / 2))
    free = np.zeros(len(tok), bool)
    free[orphans] = True
    # Ends in the strokes' order: a lone regular token has two (along and against its axis),
    # a longer stroke its head and tail, facing away from their neighbours.
    roots = st.roots[st.size[st.roots] > 0]
    h, t, sz = st.head[roots], st.tail[roots], st.size[roots]
    lone = (sz == 1) & ~tok.orphan[h]
    multi = sz > 1
    keep = lone | multi
    h, t, lone = h[keep], t[keep], lone[keep]
    nb_h = np.where(lone, h, st.nxt[h])
    nb_t = np.where(lone, t, st.prv[t])
    e_arr = np.stack([h, t], 1).ravel()
    d_lone = np.stack([tok.axis[h], -tok.axis[h]], 1)
    d_multi = np.stack([tok.pos[h] - tok.pos[nb_h], tok.pos[t] - tok.pos[nb_t]], 1)
    end_dir = np.where(lone[:, None, None], d_lone, d_multi).reshape(-1, 2)
    if len(e_arr) == 0:
        return
    v = _unit(end_dir.astype(np.float64))
    reach = 2 * np.hypot(tok.length[e_arr] / 2, tok.width[e_arr] / 2)
    axis = np.ascontiguousarray(tok.axis, np.float64)
    for _ in range(16):
        k_end, hit = _ball(tok.pos[e_arr], reach, tok.pos[orphans])
        if len(k_end) == 0:
            return
        o = orphans[hit]
        e = e_arr[k_end]
        dv = tok.pos[o] - tok.pos[e]
        dist = np.hypot(dv[:, 0], dv[:, 1])
        cos = np.einsum("ij,ij->i", v[k_end], dv) / np.where(dist > 0, dist, 1)
        ok = free[o] & (dist > 0.25) & (cos >= cos_cone) & _compatible(tok, e, o, cfg)
        if not ok.any():
            return
        k_end, o, e, dist = k_end[ok], o[ok], e[ok], dist[ok]
        dcol = np.abs(tok.colour[o] - tok.colour[e]).mean(1) / 255.0
        cost = dist / reach[k_end] + 4 * dcol
        # Each end takes at most one orphan per pass: its three cheapest are enough to try.
        by_end = np.lexsort((o, cost, k_end))
        first = np.r_[0, np.flatnonzero(np.diff(k_end[by_end])) + 1]
        rank = np.arange(len(by_end)) - np.repeat(first, np.diff(np.r_[first, len(by_end)]))
        top = by_end[rank < 3]
        k_end, o, e, cost = k_end[top], o[top], e[top], cost[top]
        new_o, new_k = _grouping_kernels.attach_pass(
            np.lexsort((o, k_end, cost)).astype(np.int64), o.astype(np.int64),
            e.astype(np.int64), k_end.astype(np.int64), free, len(e_arr), st.of, st.head,
            st.tail, st.size, st.nxt, st.prv, v, axis,
        )  # fmt: skip
        if len(new_o) == 0:
            return
        new_v = tok.pos[new_o] - tok.pos[e_arr[new_k]]
        e_arr = new_o
        v = _unit(new_v.astype(np.float64))
        reach = reach[new_k]


def group_cones(tok: Tokens, cfg: PaintConfig) -> Groups:
    """Merge chain tokens whose end cones reach each other (thesis 6.3).

    A cone opens at each end of a chain along its outward direction, ``cone_angle`` degrees to
    either side, out to ``cone_length`` px. Two ends join when each lies in the other's cone;
    candidate joins are taken nearest first. Orphans inside a free end's cone are attached.
    """
    n = len(tok)
    ch = _Chains(n)
    regular = np.flatnonzero(~tok.orphan)
    cos_c = np.cos(np.radians(cfg.cone_angle))
    # End points: 2k = start of token k, 2k + 1 = end of token k.
    ep = np.empty((2 * n, 2))
    ep[0::2], ep[1::2] = tok.start, tok.end
    ed = np.empty((2 * n, 2))
    ed[0::2], ed[1::2] = tok.start_dir, tok.end_dir
    ends = np.concatenate([2 * regular, 2 * regular + 1])
    ends.sort()
    free_end = {int(e): True for e in ends}
    if len(ends) > 1:
        # Width at each end: across a segment boundary the cones reach past the half widths by
        # which both ridges stop short of it (thesis 6.4).
        ew = np.empty(2 * n)
        ew[0::2] = tok.widths[tok.offsets[:-1]]
        ew[1::2] = tok.widths[tok.offsets[1:] - 1]
        extra = ew[ends] if cfg.cross_region else np.zeros(len(ends))
        i, j, d = _pairs(ep[ends], cfg.cone_length + extra)
        i, j = ends[i], ends[j]
        reach = cfg.cone_length + np.where(
            tok.segment[i // 2] != tok.segment[j // 2], 0.5 * (ew[i] + ew[j]), 0
        )
        ok = (i // 2 != j // 2) & (d > 0) & (d <= reach) & _compatible(tok, i // 2, j // 2, cfg)
        i, j, d = i[ok], j[ok], d[ok]
        u = _unit(ep[j] - ep[i])
        ok = (np.einsum("ij,ij->i", ed[i], u) >= cos_c) & (
            np.einsum("ij,ij->i", ed[j], -u) >= cos_c
        )
        i, j, d = i[ok], j[ok], d[ok]
        for k in np.lexsort((j, i, d)):
            a, b = int(i[k]), int(j[k])
            ta, tb = a // 2, b // 2
            if not (free_end[a] and free_end[b]) or ch.of[ta] == ch.of[tb]:
                continue
            # A lone chain is oriented by the end that joins: that end must meet the other.
            if len(ch.items[ch.of[ta]]) == 1:
                ch.rev[ta] = a % 2 == 0
            if len(ch.items[ch.of[tb]]) == 1:
                ch.rev[tb] = b % 2 == 1
            ch.join(ta, tb)
            free_end[a] = free_end[b] = False
    orphans = np.flatnonzero(tok.orphan)
    if len(orphans) and len(regular):
        tree = cKDTree(tok.pos[orphans])
        cands = []
        for e in ends:
            if not free_end[int(e)]:
                continue
            for k in tree.query_ball_point(ep[e], cfg.cone_length):
                o = int(orphans[k])
                if not _compatible(tok, np.array([e // 2]), np.array([o]), cfg)[0]:
                    continue
                dv = tok.pos[o] - ep[e]
                dist = float(np.hypot(*dv))
                if dist > 0 and np.dot(ed[e], dv) / dist >= cos_c:
                    cands.append((dist, int(e), o))
        cands.sort()
        taken: set[int] = set()
        for _d, e, o in cands:
            if o in taken or not free_end[e]:
                continue
            t = e // 2
            items = ch.items[ch.of[t]]
            # The token's start end (even e) is the stroke's front unless the token is flipped.
            at_start = items[0] == t and ((e % 2 == 0) != ch.rev[t])
            ch.items.pop(ch.of[o])
            ch.of[o] = ch.of[t]
            if at_start:
                items.insert(0, o)
            else:
                items.append(o)
            taken.add(o)
            free_end[e] = False
    return ch.strokes()


def group_none(tok: Tokens) -> Groups:
    """Every token its own stroke (the ungrouped case of the thesis's Figure 6.2)."""
    n = len(tok)
    return Groups(np.ones(n, np.int64), np.arange(n, dtype=np.int64), np.zeros(n, bool))
