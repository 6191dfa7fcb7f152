"""Rendering strokes (thesis chapter 7): Filbert brush outlines filled with alpha blending.

The brush tapers on along a circle (a round tip) and off along a parabola; colour is perturbed
per stroke, ridges of drying paint are light and dark bands, and a dry brush stops some of its
bristle bands early. All randomness is seeded from ``config.seed`` and the stroke's index, so a
render is a pure function of its inputs. Drawing is done by skia (anti-aliased path filling with
source-over blending, ~50 ms for 2,000 strokes at 1024 x 683); the outlines are built on flat
arrays and handed to skia in its serialized path format, so no Python loop runs per point.
"""

from __future__ import annotations

import cv2
import numpy as np
import skia

from engine.errors import InputError
from engine.painting import _rendering_kernels
from engine.painting.config import PaintConfig
from engine.painting.strokes import StrokeList


def make_underpainting(image: np.ndarray, strokes: StrokeList, config: PaintConfig) -> np.ndarray:
    """The canvas strokes are painted on (thesis 7.3): the source blurred with a Gaussian of
    ``underpainting_sigma`` px ("blur"), the stroke list's ground colour ("solid") or white
    ("none"). Returns (H, W, 3) uint8 at the strokes' canvas size."""
    h, w = strokes.height, strokes.width
    if config.underpainting == "blur":
        if image.shape[:2] != (h, w):
            image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        if config.underpainting_sigma <= 0:
            return image.copy()
        return cv2.GaussianBlur(image, (0, 0), config.underpainting_sigma)
    colour = strokes.background if config.underpainting == "solid" else (255, 255, 255)
    return np.broadcast_to(np.array(colour, np.uint8), (h, w, 3)).copy()


def outline(
    points: np.ndarray, widths: np.ndarray, taper_off: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre samples, unit normals and half widths of a Filbert stroke.

    Over the first half width the half width grows along a quarter circle (a round tip); over
    the last ``taper_off`` x end width it falls along a parabola to zero (thesis 3, 7.1). The
    tips are sampled densely (their curve), the body about every 2 px (the stroke's own points
    are B-spline samples 2 px apart). Returns centre (n, 2), normal (n, 2), half (n,).
    """
    seg = np.hypot(*np.diff(points, axis=0).T)
    s_in = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s_in[-1])
    if total <= 1e-6:  # a point: draw a disc of its width
        ang = np.linspace(0, np.pi, 13)
        r = max(float(widths.max()) / 2, 0.5)
        centre = points[0] + np.stack([-np.cos(ang) * r, np.zeros_like(ang)], 1)
        normal = np.tile([0.0, 1.0], (len(ang), 1))
        return centre, normal, np.sin(ang) * r
    on, off = max(float(widths[0]) / 2, 1e-3), max(taper_off * float(widths[-1]), 1e-3)
    if on + off > total:
        on, off = on * total / (on + off), off * total / (on + off)
    k = 7 if widths.max() >= 4 else 4
    t = np.linspace(0, 1, k)
    body = max(2, int(np.ceil((total - on - off) / 2.0)) + 1)
    s = np.concatenate(
        [on * (1 - np.cos(t * np.pi / 2)), np.linspace(on, total - off, body)[1:-1],
         total - off * (1 - t) ** 2]
    )  # fmt: skip
    centre = np.stack([np.interp(s, s_in, points[:, 0]), np.interp(s, s_in, points[:, 1])], 1)
    half = np.interp(s, s_in, widths) / 2
    f_on = np.sqrt(np.clip(1 - (1 - np.minimum(s / on, 1)) ** 2, 0, 1))
    f_off = np.sqrt(np.clip((total - s) / off, 0, 1))
    half = half * np.minimum(f_on, f_off)
    # Normals from the centre line itself (not the samples: two tip samples may coincide).
    tan_in = np.gradient(points, axis=0) if len(points) > 1 else np.array([[1.0, 0.0]])
    tangent = np.stack([np.interp(s, s_in, tan_in[:, 0]), np.interp(s, s_in, tan_in[:, 1])], 1)
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    tangent /= np.where(norm > 0, norm, 1)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
    return centre, normal, half


def outlines(
    strokes, scale: float, taper_off: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`outline` for many strokes at once (flat arrays, no Python loop per stroke).

    strokes: a list or tuple of Stroke, or a ``flat.Flat``.

    Returns centre (M, 2), normal (M, 2), half (M,) and offsets (S + 1,) such that stroke i's
    samples are ``offsets[i]:offsets[i + 1]``.
    """
    if len(strokes) == 0:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0), np.zeros(1, np.int64)
    if hasattr(strokes, "offsets"):  # a Flat (the pipeline's strokes as arrays)
        n_pts = np.diff(strokes.offsets)
        pts, wid = strokes.points * scale, strokes.widths * scale
    else:
        n_pts = np.array([len(s.points) for s in strokes], np.int64)
        pts = np.concatenate([s.points for s in strokes]) * scale
        wid = np.concatenate([s.widths for s in strokes]) * scale
    sid = np.repeat(np.arange(len(strokes)), n_pts)
    start = np.concatenate([[0], np.cumsum(n_pts)[:-1]])
    step = np.zeros(len(pts))
    step[1:] = np.hypot(*np.diff(pts, axis=0).T)
    step[start] = 0.0
    cum = np.cumsum(step)
    s_in = cum - cum[start][sid]
    total = s_in[start + n_pts - 1]
    w0, w1 = wid[start], wid[start + n_pts - 1]
    on = np.maximum(w0 / 2, 1e-3)
    off = np.maximum(taper_off * w1, 1e-3)
    over = (on + off) > total
    shrink = np.where(over, total / np.maximum(on + off, 1e-9), 1.0)
    on, off = np.maximum(on * shrink, 1e-9), np.maximum(off * shrink, 1e-9)  # dots: no 0/0
    wmax = np.maximum.reduceat(wid, start)
    k = np.where(wmax >= 4, 7, 4)
    body = np.maximum(2, np.ceil((total - on - off) / 2.0).astype(np.int64) + 1) - 2
    count = 2 * k + body
    dots = total <= 1e-6  # points: a disc
    count[dots] = 13
    offsets = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
    # The samples themselves: a compiled loop per stroke (arc-length interpolation, tapers,
    # tangents), the same arithmetic as :func:`outline`.
    centre, normal, half = _rendering_kernels.outline_samples(
        pts, wid, s_in, start.astype(np.int64), n_pts, total, on, off, k.astype(np.int64),
        body.astype(np.int64), dots, wmax, offsets,
    )  # fmt: skip
    return centre, normal, half, offsets


def _band(centre, normal, half, lo: float, hi: float, upto: int | None = None) -> skia.Path:
    """Closed path between offsets lo*half and hi*half across the stroke (lo < hi)."""
    c, nrm, h = centre[:upto], normal[:upto], half[:upto]
    a = c + nrm * (h * hi)[:, None]
    b = (c + nrm * (h * lo)[:, None])[::-1]
    path = skia.Path()
    path.addPoly([skia.Point(x, y) for x, y in np.vstack([a, b]).tolist()], True)
    return path


def _ragged(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For ragged groups of the given sizes: offsets (S+1,), group id (N,), index in group (N,)."""
    off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    gid = np.repeat(np.arange(len(counts)), counts)
    return off, gid, np.arange(int(off[-1])) - off[gid]


def _ring_index(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of a closed ring per stroke: samples a..b-1 forward, then back (2 n points each).
    Returns (M2,) sample indices (first side, the second side reversed) and ring offsets."""
    n = np.diff(offsets)
    ring_off = np.concatenate([[0], np.cumsum(2 * n)])
    sid = np.repeat(np.arange(len(n)), 2 * n)
    j = np.arange(int(ring_off[-1])) - ring_off[sid]
    back = j >= n[sid]
    idx = np.where(back, offsets[1:][sid] - 1 - (j - n[sid]), offsets[:-1][sid] + j)
    return idx, back, ring_off


def _path_blobs(xy: np.ndarray, offsets: np.ndarray) -> tuple[memoryview, np.ndarray]:
    """Closed polygons (xy (M, 2), polygon i = ``xy[offsets[i]:offsets[i + 1]]``, offsets[0] = 0,
    at least one point each) as skia's
    serialized path format (version 5: a header of version, point, conic and verb counts, the
    float32 points, then the verbs move, line..., close padded to 4 bytes), built with numpy so
    no Python loop runs per point. Returns the buffer and the byte offsets of each path."""
    n = np.diff(offsets).astype(np.int64)
    nverb = n + 1
    size = 16 + 8 * n + (nverb + 3) // 4 * 4
    start = np.concatenate([[0], np.cumsum(size)]).astype(np.int64)
    buf = np.zeros(int(start[-1]), np.uint8)
    words = buf.view(np.int32)
    base = start[:-1] // 4
    words[base] = 5  # serialization version 5, winding fill
    words[base + 1] = n
    words[base + 3] = nverb
    sid = np.repeat(np.arange(len(n)), n)
    at = base[sid] + 4 + 2 * (np.arange(len(sid)) - offsets[:-1][sid])
    floats = buf.view(np.float32)
    floats[at] = xy[: len(at), 0]
    floats[at + 1] = xy[: len(at), 1]
    vsid = np.repeat(np.arange(len(n)), nverb)
    vstart = start[:-1] + 16 + 8 * n
    buf[vstart[vsid] + np.arange(len(vsid)) - np.repeat(np.cumsum(nverb) - nverb, nverb)] = 1
    buf[vstart] = 0  # move
    buf[vstart + n] = 5  # close
    return memoryview(buf), start


def _paths(xy: np.ndarray, offsets: np.ndarray) -> list[skia.Path]:
    """skia paths of closed polygons, read from one serialized buffer."""
    buf, start = _path_blobs(xy, offsets)
    out = []
    for a, b in zip(start[:-1].tolist(), start[1:].tolist(), strict=True):
        path = skia.Path()
        if not path.readFromMemory(buf[a:b]):
            raise InputError("a stroke outline could not be built (non-finite coordinates?)")
        out.append(path)
    return out


def _argb(colours: np.ndarray, alpha: float) -> list[int]:
    """(n, 3) float colours 0-255 and an opacity as skia's packed 0xAARRGGBB ints."""
    c = np.clip(np.round(np.asarray(colours, np.float64)), 0, 255).astype(np.int64)
    a = int(round(float(np.clip(alpha, 0, 1)) * 255))
    return ((a << 24) | (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).tolist()


def _effects(n: int, config: PaintConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-stroke random draws, prefix-stable (stroke i gets the same draws whatever the number
    of strokes, so a time-lapse frame and an enhancement keep earlier strokes' looks).

    The colour jitter is (n, 1), one lightness offset per stroke added to all three channels
    alike: a paint mixed a little lighter or darker, never another hue (a grey photograph stays
    grey; per-channel draws tinted it pink, cyan and yellow)."""
    jitter = np.random.default_rng([config.seed, 0]).uniform(-1, 1, (n, 1))
    dry = np.random.default_rng([config.seed, 1]).random(n) < config.dry_brush
    stops = np.random.default_rng([config.seed, 2]).uniform(0.55, 1.0, (n, 3))
    return jitter * config.colour_jitter * 255, dry, stops


_BRISTLES = ((-1.0, -1 / 3), (-1 / 3, 1 / 3), (1 / 3, 1.0))
_RIDGES = ((0.55, 0.8), (-0.45, -0.2))  # a dark band on one side, a light one on the other


def _draw_all(canvas, strokes, config: PaintConfig, scale: float, on_stroke=None) -> None:
    centre, normal, half, offsets = outlines(strokes, scale, config.taper_off)
    n = len(strokes)
    jitter, dry, stops = _effects(n, config)
    colours = np.array([s.colour for s in strokes], np.float64).reshape(-1, 3) + jitter
    # Every outline and ridge band is built at once on flat arrays (the per-point Python work
    # was most of the render time); dry-brush strokes, rare, build their bands one by one.
    idx, back, ring_off = _ring_index(offsets)
    sign = np.where(back, -1.0, 1.0)
    ring = centre[idx] + normal[idx] * (half[idx] * sign)[:, None]
    bodies = _paths(ring, ring_off)
    body_argb = _argb(colours, config.alpha)
    hmax = np.maximum.reduceat(half, offsets[:-1]) if n else np.zeros(0)
    ridged = (hmax >= 3) & (config.ridge > 0) if n else np.zeros(0, bool)
    bands: list[list[skia.Path]] = []
    if ridged.any():
        sel = np.flatnonzero(ridged)
        sub = np.concatenate([[0], np.cumsum(np.diff(offsets)[sel])])
        _, sid, j = _ragged(np.diff(offsets)[sel])
        take = offsets[sel][sid] + j
        r_idx, r_back, r_off = _ring_index(sub)
        c, nrm, h = centre[take][r_idx], normal[take][r_idx], half[take][r_idx]
        for lo, hi in _RIDGES:
            k = np.where(r_back, lo, hi)
            bands.append(_paths(c + nrm * (h * k)[:, None], r_off))
        dark = colours[sel] * (1 - config.ridge)
        light = colours[sel] + config.ridge * (255 - colours[sel])
        band_argb = [_argb(dark, config.alpha * 0.6), _argb(light, config.alpha * 0.6)]
    band_of = np.full(n, -1, np.int64)
    band_of[np.flatnonzero(ridged)] = np.arange(int(ridged.sum()))
    paint = skia.Paint(AntiAlias=True)
    band_of_l = band_of.tolist()
    dry_l = dry.tolist()
    for i in range(n):
        paint.setColor(body_argb[i])
        if dry_l[i]:  # three bristle bands, each halting at a random point past the middle
            a, b = offsets[i], offsets[i + 1]
            c, nrm, h = centre[a:b], normal[a:b], half[a:b]
            for (lo, hi), stop in zip(_BRISTLES, stops[i], strict=True):
                canvas.drawPath(_band(c, nrm, h, lo, hi, max(3, int((b - a) * stop))), paint)
        else:
            canvas.drawPath(bodies[i], paint)
        k = band_of_l[i]
        if k >= 0:
            for paths, argb in zip(bands, band_argb, strict=True):
                paint.setColor(argb[k])
                canvas.drawPath(paths[k], paint)
        if on_stroke is not None:
            on_stroke(i)


def render(
    strokes: StrokeList,
    config: PaintConfig,
    size: tuple[int, int] | None = None,
    underpainting: np.ndarray | tuple[int, int, int] | None = None,
    *,
    frames: int = 0,
) -> np.ndarray | list[np.ndarray]:
    """Render strokes in order onto an under painting.

    size: (width, height) of the output in px (default: the strokes' canvas); strokes scale with
    it. underpainting: (H, W, 3) uint8 image (resized to ``size`` if needed), an (r, g, b) ground,
    or None for the stroke list's background colour. Returns (H, W, 3) uint8; with ``frames`` > 0
    returns that many snapshots taken at even steps of the stroke order instead (the last is
    the finished painting), for a time-lapse.
    """
    w, h = size if size is not None else (strokes.width, strokes.height)
    if w < 1 or h < 1:
        raise InputError(f"render size must be positive, got {w}x{h}")
    scale = min(w / strokes.width, h / strokes.height)
    rgba = np.empty((h, w, 4), np.uint8)
    rgba[..., 3] = 255
    if underpainting is None:
        rgba[..., :3] = strokes.background
    elif isinstance(underpainting, np.ndarray):
        up = underpainting
        if up.ndim != 3 or up.shape[2] != 3 or up.dtype != np.uint8:
            raise InputError("underpainting must be an (H, W, 3) uint8 image")
        if up.shape[:2] != (h, w):
            up = cv2.resize(up, (w, h), interpolation=cv2.INTER_AREA)
        rgba[..., :3] = up
    else:
        rgba[..., :3] = np.asarray(underpainting, np.uint8)
    surface = skia.Surface(rgba)
    n = len(strokes.strokes)
    marks = set(np.linspace(0, n, frames + 1).round().astype(int)[1:].tolist()) if frames else set()
    shots: list[np.ndarray] = []

    def snapshot(i: int) -> None:
        if i + 1 in marks:
            surface.flushAndSubmit()
            shots.append(rgba[..., :3].copy())

    with surface as canvas:
        _draw_all(canvas, strokes.strokes, config, scale, snapshot if frames else None)
    if frames:
        while len(shots) < frames:  # fewer strokes than frames: hold the last picture
            shots.append(rgba[..., :3].copy())
        return shots
    return np.ascontiguousarray(rgba[..., :3])


def strokes_svg(strokes: StrokeList, config: PaintConfig) -> str:
    """An SVG of the stroke outlines (Filbert taper, no texture effects), one filled path per
    stroke in painting order over a rectangle of the ground colour."""
    w, h = strokes.width, strokes.height
    bg = strokes.background
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
        f'<rect width="{w}" height="{h}" fill="rgb({bg[0]},{bg[1]},{bg[2]})"/>',
        f'<g fill-opacity="{config.alpha:.3f}">',
    ]
    centre, normal, half, offsets = outlines(strokes.strokes, 1.0, config.taper_off)
    left = centre + normal * half[:, None]
    right = centre - normal * half[:, None]
    for i, s in enumerate(strokes.strokes):
        lo, hi = offsets[i], offsets[i + 1]
        pts = np.vstack([left[lo:hi], right[lo:hi][::-1]])
        d = "M" + " L".join(f"{x:.2f} {y:.2f}" for x, y in pts) + " Z"
        r, g, bl = s.colour
        out.append(f'<path fill="rgb({r},{g},{bl})" d="{d}"/>')
    out.append("</g></svg>")
    return "\n".join(out) + "\n"
