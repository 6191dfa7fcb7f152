"""The vector drawing's visible edges as pen paths.

A document's drawing is its contour graph at its threshold and edits: each visible edge is
fitted with cubic Béziers once (:mod:`engine.svg`), so an edge two regions share is one curve,
drawn once. :func:`outline_strokes` turns those curves into pen strokes;
:func:`outline_strokes_from_svg` does the same from an SVG written by ``brushgraph vectorize``,
whose region paths repeat every shared edge (once for each side): a curve met twice, in either
direction, is drawn once, and curves meeting end to end where nothing else meets are joined
into one stroke. The image frame is not drawn.
"""

from __future__ import annotations

import io
import math
import re

import numpy as np

from engine.bezier import fit_polylines
from engine.core import Base, State, content_graph, state_faces
from engine.errors import InputError
from engine.painting.strokes import Stroke, StrokeList, reach_px
from engine.svg import DEFAULT_TOLERANCE, visible_chains

FLATTEN_MM = 0.5  # longest step of a flattened curve on paper (chord error <= 0.03 mm at r 1 mm)
_KEY_DECIMALS = 2  # px: curves equal to 1/100 px are the same curve (the SVG's own precision)


def _check(mm_per_px: float, pen_width_mm: float) -> None:
    for name, v in (("mm_per_px", mm_per_px), ("pen_width_mm", pen_width_mm)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")


def flatten(ctrl: np.ndarray, step: float, most: int | None = None) -> np.ndarray:
    """Points (M, 2) along consecutive cubic segments ``ctrl`` (S, 4, 2) (a line has P1 = P0
    and P2 = P3), at most about ``step`` apart, first and last control points included; at
    most ``most`` points per segment (None: no limit), so that a control point far off the
    canvas cannot ask for more points than memory holds."""
    pts = [ctrl[:1, 0]]
    for p0, p1, p2, p3 in ctrl:
        reach = np.hypot(*(p1 - p0)) + np.hypot(*(p2 - p1)) + np.hypot(*(p3 - p2))
        straight = np.allclose(p1, p0) and np.allclose(p2, p3)
        n = 1 if straight else max(int(math.ceil(reach / step)), 1)
        if most is not None:
            n = min(n, most)
        t = (np.arange(1, n + 1) / n)[:, None]
        s = 1 - t
        pts.append(s**3 * p0 + 3 * s * s * t * p1 + 3 * s * t * t * p2 + t**3 * p3)
    return np.concatenate(pts)


def _stroke_list(chains: list[np.ndarray], size, mm_per_px, pen_width_mm, pen_colour):
    w, h = size
    width = round(pen_width_mm / mm_per_px, 3)
    step = FLATTEN_MM / mm_per_px
    # a curve drawn on the canvas is shorter than four times its perimeter; the points of
    # one that leaves it are clipped to it anyway
    most = int(math.ceil(4.0 * (w + h) / step)) + 1
    colour = tuple(int(np.clip(round(float(c)), 0, 255)) for c in pen_colour)
    strokes = []
    for k, ctrl in enumerate(chains):
        flat = flatten(ctrl, step, most)
        xy = np.clip(np.round(flat, 3), [0.0, 0.0], [float(w), float(h)]) + 0.0
        strokes.append(Stroke.trusted(xy, np.full(len(xy), width), colour, 0, k))
    return StrokeList(int(w), int(h), (255, 255, 255), tuple(strokes))


def outline_strokes(
    base: Base,
    state: State,
    mm_per_px: float,
    pen_width_mm: float,
    pen_colour=(0, 0, 0),
    tolerance: float = DEFAULT_TOLERANCE,
) -> StrokeList:
    """The visible edges of a document's drawing as pen strokes.

    One stroke (a polyline in image px, x right, y down) per visible chain (edges joined where
    no third edge meets), its fitted curve (``tolerance`` px, as the SVG export) flattened to
    steps of at most 0.5 mm on paper; widths ``pen_width_mm / mm_per_px``; ``segment`` the
    chain's index. Edges on the image frame are left out.
    """
    _check(mm_per_px, pen_width_mm)
    f = state_faces(base, state)
    graph = content_graph(base, state.content)
    chains = visible_chains(graph, f, state.content.geometry)
    fit = fit_polylines(chains.pts, chains.offsets, chains.closed, tolerance, chains.is_frame)
    inner = np.flatnonzero(~chains.is_frame).tolist()
    so = fit.seg_offsets
    ctrl = [fit.ctrl[so[c] : so[c + 1]] for c in inner if so[c + 1] > so[c]]
    h, w = graph.shape
    return _stroke_list(ctrl, (w, h), mm_per_px, pen_width_mm, pen_colour)


_ROOT = re.compile(r"<svg\b[^>]*>", re.S)
_ATTR = re.compile(r'\b(width|height|viewBox)="([^"]*)"')
_PATH_D = re.compile(r'<path\b[^>]*?\bd="([^"]*)"')
_OWN_D = re.compile(r"[MLCZ0-9 .\-]*")
_TOKEN = re.compile(r"[MLCZ]|-?\d+(?:\.\d+)?")
_ARITY = {"M": 2, "L": 2, "C": 6, "Z": 0}


def _own_segments(svg_text: str):
    """:func:`_svg_segments` for the SVGs brushgraph writes (:func:`engine.svg.to_svg`: a
    viewBox of integer units 1/UNITS_PER_PX px, no transforms, absolute M, L, C and Z only),
    read directly, ten times faster than a general parser; None for any other SVG."""
    root = _ROOT.search(svg_text)
    if root is None or "transform" in svg_text:
        return None
    attrs = dict(_ATTR.findall(root.group(0)))
    try:
        w, h = float(attrs["width"]), float(attrs["height"])
        box = [float(v) for v in attrs["viewBox"].split()]
    except (KeyError, ValueError):
        return None
    if len(box) != 4 or box[:2] != [0.0, 0.0] or w <= 0 or h <= 0:
        return None
    unit = box[2] / w
    if unit <= 0 or abs(box[3] / h - unit) > 1e-9 * unit:
        return None
    ds = _PATH_D.findall(svg_text)
    if not all(_OWN_D.fullmatch(d) for d in ds):
        return None
    out = []
    for d in ds:
        tokens = _TOKEN.findall(d)
        cmd, i, start, here = "M", 0, None, None
        while i < len(tokens):
            if tokens[i] in _ARITY:
                cmd = tokens[i]
                i += 1
            if cmd == "Z":
                if here is not None and start is not None and here != start:
                    out.append([here, here, start, start])
                here = start
                continue
            v = [float(x) for x in tokens[i : i + _ARITY[cmd]]]
            if len(v) < _ARITY[cmd]:
                return None
            i += _ARITY[cmd]
            pts = [complex(v[k], v[k + 1]) / unit for k in range(0, len(v), 2)]
            if cmd == "M":
                start = here = pts[0]
                cmd = "L"  # coordinates after a moveto are linetos
            elif here is not None:
                c = [here, here, pts[0], pts[0]] if cmd == "L" else [here, *pts]
                if c[0] != c[3] or c[1] != c[0] or c[2] != c[0]:
                    out.append(c)
                here = pts[-1]
    z = np.array(out, np.complex128).reshape(-1, 4)
    return np.stack([z.real, z.imag], axis=-1), (w, h)


def _svg_segments(svg_text: str):
    """Every drawn segment of an SVG's paths as cubic control points (N, 4, 2) in px (the
    document's width/height units, transforms applied), and the canvas size."""
    own = _own_segments(svg_text)
    if own is not None:
        return own
    try:
        import svgelements  # only reading an SVG needs it
    except ImportError:  # pragma: no cover - a dependency
        raise InputError("reading an SVG needs the svgelements package") from None
    try:
        doc = svgelements.SVG.parse(io.StringIO(svg_text))
    except Exception as exc:  # any parse failure is a bad file
        raise InputError(f"not a readable SVG: {exc}") from None
    w, h = doc.width, doc.height
    if not (isinstance(w, (int, float)) and isinstance(h, (int, float)) and w > 0 and h > 0):
        raise InputError("the SVG needs a positive width and height")
    out = []
    for element in doc.elements():
        if not isinstance(element, svgelements.Path):
            continue
        for seg in element.segments():
            if isinstance(seg, svgelements.Move) or seg.start is None:
                continue
            p0, p3 = complex(*seg.start), complex(*seg.end)
            if isinstance(seg, svgelements.CubicBezier):
                p1, p2 = complex(*seg.control1), complex(*seg.control2)
            elif isinstance(seg, svgelements.QuadraticBezier):
                q = complex(*seg.control)
                p1, p2 = p0 + 2 / 3 * (q - p0), p3 + 2 / 3 * (q - p3)
            elif isinstance(seg, (svgelements.Line, svgelements.Close)):
                p1, p2 = p0, p3
            else:  # arcs: as cubics, svgelements's own approximation
                for c in seg.as_cubic_curves():
                    out.append([complex(*c.start), complex(*c.control1)])
                    out[-1] += [complex(*c.control2), complex(*c.end)]
                continue
            if p0 != p3 or p1 != p0 or p2 != p0:
                out.append([p0, p1, p2, p3])
    z = np.array(out, np.complex128).reshape(-1, 4)
    return np.stack([z.real, z.imag], axis=-1), (float(w), float(h))


def _on_frame(ctrl: np.ndarray, size) -> np.ndarray:
    """(N,) bool: segments lying along one side of the canvas."""
    w, h = size
    x, y = ctrl[..., 0], ctrl[..., 1]
    eps = 10.0**-_KEY_DECIMALS
    return (
        np.all(np.abs(x) < eps, axis=1)
        | np.all(np.abs(x - w) < eps, axis=1)
        | np.all(np.abs(y) < eps, axis=1)
        | np.all(np.abs(y - h) < eps, axis=1)
    )


def _unique(ctrl: np.ndarray) -> np.ndarray:
    """The segments once each: a segment and its reverse are the same curve."""
    if len(ctrl) == 0:
        return ctrl
    q = np.round(ctrl, _KEY_DECIMALS).reshape(len(ctrl), 8)
    r = np.round(ctrl[:, ::-1], _KEY_DECIMALS).reshape(len(ctrl), 8)
    # the key is the lexicographically smaller of the two directions
    diff = r - q
    first = np.argmax(diff != 0, axis=1)
    key = np.where((diff[np.arange(len(q)), first] < 0)[:, None], r, q)
    _, idx = np.unique(key, axis=0, return_index=True)
    return ctrl[np.sort(idx)]


def _join(ctrl: np.ndarray) -> list[np.ndarray]:
    """Chain segments that meet end to end where no third one meets: (S_k, 4, 2) per chain."""
    n = len(ctrl)
    if n == 0:
        return []
    ends = np.round(np.concatenate([ctrl[:, 0], ctrl[:, 3]]), _KEY_DECIMALS)
    _, node = np.unique(ends, axis=0, return_inverse=True)
    node = node.reshape(-1)
    start, end = node[:n], node[n:]
    at: dict[int, list[int]] = {}
    for i in range(n):
        at.setdefault(int(start[i]), []).append(i)
        at.setdefault(int(end[i]), []).append(i)
    used = np.zeros(n, bool)

    def walk(i: int, from_node: int) -> list[tuple[int, bool]]:
        """Segments after segment i, leaving it through the end other than ``from_node``."""
        out = []
        while True:
            node_out = int(end[i]) if int(start[i]) == from_node else int(start[i])
            nxt = [j for j in at[node_out] if not used[j]]
            if len(at[node_out]) != 2 or not nxt:
                return out
            j = nxt[0]
            used[j] = True
            out.append((j, int(end[j]) == node_out))
            i, from_node = j, node_out

    chains = []
    for i in range(n):
        if used[i]:
            continue
        used[i] = True
        forward = walk(i, int(start[i]))
        backward = walk(i, int(end[i]))
        # backward segments leave seg i's start: reverse them to run into it
        seq = [(j, not rev) for j, rev in reversed(backward)] + [(i, False)] + forward
        parts = [ctrl[j, ::-1] if rev else ctrl[j] for j, rev in seq]
        chains.append(np.stack(parts))
    return chains


def _check_reach(ctrl: np.ndarray, size: tuple[float, float]) -> None:
    """Refuse control points (S, 4, 2) that are not finite or lie beyond the reach a stroke
    list's points have (:func:`engine.painting.strokes.reach_px`): a curve that far out draws
    nothing a plotter could show, and one far beyond asks for more points than memory holds."""
    if not len(ctrl):
        return
    limit = reach_px(size[0], size[1])
    points = ctrl.reshape(-1, 2)
    bad = ~np.isfinite(points).all(axis=1) | (np.abs(points) > limit).any(axis=1)
    if bad.any():
        x, y = points[bad][0]
        raise InputError(
            f"a path's coordinates are out of range: ({x:.3g}, {y:.3g}) lies beyond {limit:g} px"
            " of the drawing"
        )


def outline_strokes_from_svg(
    svg_text: str, mm_per_px: float, pen_width_mm: float, pen_colour=(0, 0, 0)
) -> StrokeList:
    """The edges of an SVG drawing (``brushgraph vectorize``'s region paths) as pen strokes.

    Coordinates are the SVG's width x height px (its viewBox scaled to them). Every curve is
    drawn once however many paths repeat it; curves meeting end to end where nothing else meets
    make one stroke; segments along the canvas frame are left out. Widths
    ``pen_width_mm / mm_per_px``. Raises InputError for text that is not a readable SVG.
    """
    _check(mm_per_px, pen_width_mm)
    ctrl, size = _svg_segments(svg_text)
    _check_reach(ctrl, size)
    ctrl = ctrl[~_on_frame(ctrl, size)] if len(ctrl) else ctrl
    chains = _join(_unique(ctrl))
    w, h = int(round(size[0])), int(round(size[1]))
    return _stroke_list(chains, (w, h), mm_per_px, pen_width_mm, pen_colour)
