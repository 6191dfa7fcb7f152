"""Rendering strokes (thesis chapter 7): Filbert brush outlines filled with alpha blending.

The brush tapers on along a circle (a round tip) and off along a parabola; colour is perturbed
per stroke, ridges of drying paint are light and dark bands, and a dry brush stops some of its
bristle bands early. All randomness is seeded from ``config.seed`` and the stroke's index, so a
render is a pure function of its inputs. Drawing is done by skia (anti-aliased path filling with
source-over blending, ~50 ms for 2,000 strokes at 1024 x 683).
"""

from __future__ import annotations

import cv2
import numpy as np
import skia

from engine.errors import InputError
from engine.painting.config import PaintConfig
from engine.painting.strokes import Stroke, StrokeList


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
    color = strokes.background if config.underpainting == "solid" else (255, 255, 255)
    return np.broadcast_to(np.array(color, np.uint8), (h, w, 3)).copy()


def outline(
    points: np.ndarray, widths: np.ndarray, taper_off: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre samples, unit normals and half widths of a Filbert stroke.

    The stroke is resampled about every px along its length; over the first half width the half
    width grows along a quarter circle (round tip), over the last ``taper_off`` x end width it
    falls along a parabola to zero. Returns centre (n, 2), normal (n, 2), half (n,).
    """
    seg = np.hypot(*np.diff(points, axis=0).T)
    s_in = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s_in[-1])
    if total <= 1e-6:  # a point: draw a disc of its width
        ang = np.linspace(0, np.pi, 17)
        r = max(float(widths.max()) / 2, 0.5)
        c = points[0]
        centre = c + np.stack([-np.cos(ang) * r, np.zeros_like(ang)], 1)
        half = np.sin(ang) * r
        normal = np.tile([0.0, 1.0], (len(ang), 1))
        return centre, normal, half
    step = float(np.clip(widths.min() / 6, 0.3, 1.0))
    n = max(3, int(np.ceil(total / step)) + 1)
    s = np.linspace(0, total, n)
    centre = np.stack([np.interp(s, s_in, points[:, 0]), np.interp(s, s_in, points[:, 1])], 1)
    half = np.interp(s, s_in, widths) / 2
    on, off = max(half[0], 1e-3), max(taper_off * widths[-1], 1e-3)
    if on + off > total:
        on, off = on * total / (on + off), off * total / (on + off)
    f_on = np.sqrt(np.clip(1 - (1 - np.minimum(s / on, 1)) ** 2, 0, 1))
    f_off = np.sqrt(np.clip((total - s) / off, 0, 1))
    half = half * np.minimum(f_on, f_off)
    tangent = np.gradient(centre, axis=0)
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    tangent /= np.where(norm > 0, norm, 1)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
    return centre, normal, half


def _band(centre, normal, half, lo: float, hi: float, upto: int | None = None) -> skia.Path:
    """Closed path between offsets lo*half and hi*half across the stroke (lo < hi)."""
    c, nrm, h = centre[:upto], normal[:upto], half[:upto]
    a = c + nrm * (h * hi)[:, None]
    b = (c + nrm * (h * lo)[:, None])[::-1]
    path = skia.Path()
    path.addPoly([skia.Point(float(x), float(y)) for x, y in np.vstack([a, b])], True)
    return path


def _rgba(color: np.ndarray, alpha: float) -> skia.Color4f:
    c = np.clip(color, 0, 255) / 255.0
    return skia.Color4f(float(c[0]), float(c[1]), float(c[2]), float(alpha))


def _draw(canvas: skia.Canvas, stroke: Stroke, index: int, config: PaintConfig, scale: float):
    rng = np.random.default_rng([config.seed, index])
    jitter = rng.uniform(-1, 1, 3) * config.color_jitter * 255
    color = np.asarray(stroke.color, np.float64) + jitter
    centre, normal, half = outline(stroke.points * scale, stroke.widths * scale, config.taper_off)
    paint = skia.Paint(AntiAlias=True, Color=_rgba(color, config.alpha))
    dry = config.dry_brush > 0 and rng.random() < config.dry_brush
    if dry:  # three bristle bands, each halting at a random point past the middle
        for lo, hi in ((-1.0, -1 / 3), (-1 / 3, 1 / 3), (1 / 3, 1.0)):
            stop = max(3, int(len(centre) * rng.uniform(0.55, 1.0)))
            canvas.drawPath(_band(centre, normal, half, lo, hi, stop), paint)
    else:
        canvas.drawPath(_band(centre, normal, half, -1.0, 1.0), paint)
    if config.ridge > 0 and half.max() >= 2:
        dark = color * (1 - config.ridge)
        light = color + config.ridge * (255 - color)
        a = config.alpha * 0.6
        canvas.drawPath(
            _band(centre, normal, half, 0.55, 0.8), skia.Paint(AntiAlias=True, Color=_rgba(dark, a))
        )
        light_paint = skia.Paint(AntiAlias=True, Color=_rgba(light, a))
        canvas.drawPath(_band(centre, normal, half, -0.45, -0.2), light_paint)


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
    with surface as canvas:
        if frames and 0 in marks:
            shots.append(rgba[..., :3].copy())
        for i, stroke in enumerate(strokes.strokes):
            _draw(canvas, stroke, i, config, scale)
            if frames and i + 1 in marks:
                surface.flushAndSubmit()
                shots.append(rgba[..., :3].copy())
    if frames:
        while len(shots) < frames:  # fewer strokes than frames: hold the last picture
            shots.append(rgba[..., :3].copy())
        return shots
    return np.ascontiguousarray(rgba[..., :3])


def render_svg(strokes: StrokeList, config: PaintConfig) -> str:
    """An SVG of the stroke outlines (Filbert taper, no texture effects), one filled path per
    stroke in painting order over a rectangle of the ground colour."""
    w, h = strokes.width, strokes.height
    bg = strokes.background
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
        f'<rect width="{w}" height="{h}" fill="rgb({bg[0]},{bg[1]},{bg[2]})"/>',
        f'<g fill-opacity="{config.alpha:.3f}">',
    ]
    for s in strokes.strokes:
        centre, normal, half = outline(s.points, s.widths, config.taper_off)
        a = centre + normal * half[:, None]
        b = (centre - normal * half[:, None])[::-1]
        pts = np.vstack([a, b])
        d = "M" + " L".join(f"{x:.2f} {y:.2f}" for x, y in pts) + " Z"
        r, g, bl = s.color
        out.append(f'<path fill="rgb({r},{g},{bl})" d="{d}"/>')
    out.append("</g></svg>")
    return "\n".join(out) + "\n"
