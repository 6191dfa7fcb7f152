"""Brush marks from a painted grid: the rows of cells :mod:`engine.hardcopy.palette` chose,
turned into the strokes a brush plotter paints.

Runs of one colour along a row become strokes whose width follows the cells' coverage (a width
step of at least ``step_px`` painted as a step, not a taper); runs whose ends meet in the next
row are joined back and forth into one stroke up to the reload length, narrowing to the finest
mark along each turn; and a stroke takes the part of a further run that fits, using up its dip.
Points are image px, widths full brush widths in px.
"""

from __future__ import annotations

import math

import numpy as np

from engine.painting.strokes import Stroke

#: Largest sideways step, in row pitches, of a back-and-forth stroke turning into the next row.
TURN_PITCHES = 3.0
#: A run that does not fit a stroke whole gives it the part that does only when both parts are at
#: least this share of the reload length (each part is a lift and a plunge on the machine).
FILL_SHARE = 0.05


def layer_strokes(
    label, widths, row_px, col_px, wells, layer, limit_px, size, turn, step_px=float("inf")
):
    """Strokes of one layer: its runs joined back and forth, well by well.

    label: (R, C) int (-1 bare, else well index); widths: (R, C) mark width px; row_px,
    col_px: the grid's pitch across and along rows; turn: (width, taper) px of the turns
    between rows (:func:`_chains`); step_px: the least width step along a run shaped as a
    step (:func:`_run_profile`).
    """
    h, w = size
    runs = _row_runs(label, widths, row_px, col_px, limit_px, w, step_px)
    strokes = []
    for k in range(len(wells)):
        colour = tuple(int(v) for v in wells[k])
        for pts, wid in _chains(runs.get(k, {}), row_px * TURN_PITCHES, limit_px, turn):
            pts[:, 1] = np.minimum(pts[:, 1], h)
            strokes.append(Stroke.make(pts, wid, colour, layer=layer, segment=k))
    return strokes


def _row_runs(label, widths, row_px, col_px, limit_px, w, step_px=float("inf")):
    """Runs of one colour along each row, cut to ``limit_px``: {well: {row: [(pts, wid)]}}.

    A round brush paints past the centre of its last point by its radius, so the ends of a run,
    and the wide side of each width step of at least ``step_px`` along it, are shaped so that
    the paint its round edge puts past a cell boundary equals what it leaves bare before it
    (:func:`_edge_pull`): the area of each cell's mark is what its coverage asks for.
    """
    rows, cols = label.shape
    xs = np.minimum((np.arange(cols) + 0.5) * col_px, w)
    max_cells = max(1, int(limit_px / col_px))
    out: dict[int, dict[int, list]] = {}
    for i in range(rows):
        y = (i + 0.5) * row_px
        lab = label[i]
        cut = np.flatnonzero(np.diff(lab)) + 1
        for a, b in zip(np.r_[0, cut].tolist(), np.r_[cut, cols].tolist(), strict=True):
            k = int(lab[a])
            if k < 0:
                continue
            for c0 in range(a, b, max_cells):
                c1 = min(b, c0 + max_cells)
                # a cut for the reload length is no end: the next piece goes on from there
                x, wd = _run_profile(xs[c0:c1], widths[i, c0:c1], col_px, c0 == a, c1 == b, step_px)
                pts = np.column_stack([x, np.full(len(x), y)])
                out.setdefault(k, {}).setdefault(i, []).append((pts, wd))
    return out


def _edge_pull(r_wide: float, r_narrow: float) -> float:
    """How far short of a cell boundary a round brush of radius ``r_wide`` stops (its centre)
    where the mark narrows to radius ``r_narrow`` there (0: the run ends): its round edge then
    paints past the boundary as much as it leaves bare before it. For a run's end, pi/4 of
    the radius."""
    if r_wide <= r_narrow:
        return 0.0
    u = math.sqrt(r_wide * r_wide - r_narrow * r_narrow)  # where the edge meets r_narrow
    area = (u * r_narrow + r_wide * r_wide * math.asin(u / r_wide)) / 2
    return (area - r_narrow * u) / (r_wide - r_narrow)


def _run_profile(x, wd, col_px, starts, stops, step_px):
    """Points along a run (their x, px) and the mark's widths there, from its cells' centres
    ``x`` (n,) and widths ``wd`` (n,) px. Ends that are the run's own (``starts``, ``stops``)
    are pulled in by :func:`_edge_pull`; a width step of ``step_px`` or more between two cells
    becomes the wide mark pulled back from their boundary and the narrow one starting where
    the wide brush's edge hides it (its centre the radii's difference on), not a taper. A run
    too short for its ends is one touch of the brush, of the area its cells ask for."""
    px, pw = [], []
    n = len(x)
    half = col_px / 2
    for j in range(n):
        xj, wj = float(x[j]), float(wd[j])
        left = j > 0 and wj - wd[j - 1] >= step_px
        right = j + 1 < n and wj - wd[j + 1] >= step_px
        lo = xj - half + _edge_pull(wj / 2, wd[j - 1] / 2) if left else xj
        hi = xj + half - _edge_pull(wj / 2, wd[j + 1] / 2) if right else max(xj, lo)
        lo = min(lo, hi) if not left else lo
        if lo > hi:  # the cell is too short for its steps: its width held at its centre
            left = right = False
            lo = hi = xj
        if left:  # the narrow mark starts where the wide brush's edge hides it
            px.append(lo - (wj - wd[j - 1]) / 2)
            pw.append(float(wd[j - 1]))
        held = sorted({lo, hi, xj} if lo < xj < hi else {lo, hi})
        px += held
        pw += [wj] * len(held)
        if right:
            px.append(hi + (wj - wd[j + 1]) / 2)
            pw.append(float(wd[j + 1]))
    px, pw = np.array(px), np.array(pw)
    order = np.argsort(px, kind="stable")
    px, pw = px[order], pw[order]
    start = float(x[0]) - half + (_edge_pull(wd[0] / 2, 0.0) if starts else 0.0)
    stop = float(x[-1]) + half - (_edge_pull(wd[-1] / 2, 0.0) if stops else 0.0)
    if start >= stop:
        length = float(x[-1] - x[0]) + col_px
        # a disc of the run's painted area, no wider than its widest cell nor narrower than
        # its narrowest (the brush's range)
        area = length * float(np.mean(wd))
        disc = min(max(2 * math.sqrt(area / math.pi), float(wd.min())), float(wd.max()))
        return np.array([(x[0] + x[-1]) / 2]), np.array([disc])
    keep = (px > start) & (px < stop)
    return np.r_[start, px[keep], stop], np.r_[pw[0], pw[keep], pw[-1]]


def _chains(rows: dict[int, list], turn_px: float, limit_px: float, turn=(0.0, 0.0)):
    """Join runs back and forth: a run ending near the start of one in the next row (walked
    the other way) continues into it while the stroke stays within ``limit_px``. A run that
    does not fit whole gives the stroke the part that does (the rest stays for a later
    stroke), so strokes use up their dip of paint instead of leaving it in the brush.
    ``turn``: (width, taper) px: the stroke narrows to ``width`` within ``taper`` of each end
    of a turn (taper 0: it keeps the runs' widths)."""
    rows = {i: list(r) for i, r in rows.items()}
    taken = {i: [False] * len(r) for i, r in rows.items()}
    for i in sorted(rows):
        for q in range(len(rows[i])):
            if taken[i][q]:
                continue
            taken[i][q] = True
            pts, wid = rows[i][q]
            parts_p, parts_w = [pts], [wid]
            length = polyline_length(pts)
            row, rightward = i, True
            while True:
                end = parts_p[-1][-1]
                nxt = rows.get(row + 1)
                if nxt is None:
                    break
                best, best_d = -1, turn_px
                for r, (p2, _) in enumerate(nxt):
                    if taken[row + 1][r]:
                        continue
                    entry = p2[-1] if rightward else p2[0]
                    d = abs(entry[0] - end[0])
                    if d <= best_d:
                        best, best_d = r, d
                if best < 0:
                    break
                p2, w2 = nxt[best]
                if rightward:  # walked right to left
                    p2, w2 = p2[::-1], w2[::-1]
                hop = float(np.hypot(*(p2[0] - end)))
                # (less a tenth of a px: a Stroke keeps its points to 1/1000 px)
                room = limit_px - 0.1 - length - hop
                if polyline_length(p2) > room:
                    if min(room, polyline_length(p2) - room) < FILL_SHARE * limit_px:
                        break  # too little paint left, or too little run left to be a stroke
                    (p2, w2), rest = _cut_run(p2, w2, room)
                    # the rest, in the run's own left-to-right order, starts a later stroke
                    nxt[best] = (rest[0][::-1], rest[1][::-1]) if rightward else rest
                    parts_p, parts_w = _turn(parts_p, parts_w, p2[0], hop, turn)
                    parts_p.append(p2)
                    parts_w.append(w2)
                    break
                taken[row + 1][best] = True
                parts_p, parts_w = _turn(parts_p, parts_w, p2[0], hop, turn)
                parts_p.append(p2)
                parts_w.append(w2)
                length += hop + polyline_length(p2)
                row, rightward = row + 1, not rightward
            yield np.vstack(parts_p), np.concatenate(parts_w)


def _turn(parts_p: list, parts_w: list, start: np.ndarray, hop: float, turn):
    """``parts_p``, ``parts_w`` with the points of a narrow turn from their end to ``start``
    (2,) appended (none when the taper is 0 or the hop too short for two tapers)."""
    width, taper = turn
    if taper <= 0 or hop < 3 * taper:
        return parts_p, parts_w
    end = parts_p[-1][-1]
    t = taper / hop
    pts = np.vstack([end + t * (start - end), start - t * (start - end)])
    return parts_p + [pts], parts_w + [np.array([width, width])]


def _cut_run(pts: np.ndarray, wid: np.ndarray, at: float):
    """A run (points (N, 2) along a row, in walking order, and their widths) cut ``at`` px of
    length from its start: ((pts, wid) before the cut, (pts, wid) after it), the cut point in
    both (their round caps meet there)."""
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    k = int(np.searchsorted(cum, at, side="right"))  # first point past the cut
    t = (at - cum[k - 1]) / max(cum[k] - cum[k - 1], 1e-12)
    cp = pts[k - 1] + t * (pts[k] - pts[k - 1])
    cw = wid[k - 1] + t * (wid[k] - wid[k - 1])
    head = (np.vstack([pts[:k], cp]), np.r_[wid[:k], cw])
    tail = (np.vstack([cp, pts[k:]]), np.r_[cw, wid[k:]])
    return head, tail


def polyline_length(pts: np.ndarray) -> float:
    """The length of the polyline ``pts`` (N, 2), in its own units."""
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
