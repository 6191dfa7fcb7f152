"""The as-plotted preview: a program's physical marks (:mod:`devices.medium`) drawn on paper.

``as_plotted(plan, program)`` shows the drawing the way the image was given (its placement on
the bed undone), ``bed_preview(program, profile)`` the profile's canvas in top view. Both render
at ``px_per_mm`` (default 4) with skia: anti-aliased round-capped lines, widths in real mm, a
mark of opacity below 1 composited over what is under it once per touch-down (its own overlaps
do not darken it).
"""

from __future__ import annotations

import numpy as np
import skia

from devices.gcode import Program
from devices.medium import Marks, program_marks
from devices.plan import Plan
from devices.profiles import Profile

PX_PER_MM = 4.0
#: The marks are drawn this many times finer each way, then averaged: skia's anti-aliasing
#: samples a pixel 4 times across a line, so at 4 px/mm a brush row's width came out in
#: 1/16 mm steps (a 0.55 mm mark on a pixel edge drew 0.50 mm wide).
SUPERSAMPLE = 2
_TAPER_STEP = 0.25  # px: a mark whose width changes more than this is drawn as a taper


def render_marks(
    marks: Marks,
    size: tuple[int, int],
    transform: np.ndarray,
    px_per_mm: float,
    paper: tuple[int, int, int] = (255, 255, 255),
) -> np.ndarray:
    """Draw ``marks`` on paper. ``size``: (width, height) px; ``transform``: (2, 3) affine map
    from machine mm to output px (``[u, v] = T @ [x, y, 1]``); widths scale by ``px_per_mm``.
    Drawn ``SUPERSAMPLE`` times finer and box-averaged. Returns (height, width, 3) uint8 RGB."""
    w, h = size
    k = SUPERSAMPLE
    rgba = np.empty((h * k, w * k, 4), np.uint8)
    rgba[..., :3] = paper
    rgba[..., 3] = 255
    if len(marks):
        t = k * np.asarray(transform, np.float64)
        a = marks.start @ t[:, :2].T + t[:, 2]
        b = marks.end @ t[:, :2].T + t[:, 2]
        width = marks.width * (k * px_per_mm)
        surface = skia.Surface(rgba, colorType=skia.kRGBA_8888_ColorType)
        with surface as canvas:
            _draw(canvas, a, b, width, marks)
    if k == 1:
        return np.ascontiguousarray(rgba[..., :3])
    fine = rgba[..., :3].reshape(h, k, w, k, 3).astype(np.float32).mean(axis=(1, 3))
    return np.round(fine).astype(np.uint8)


def _draw(canvas, a, b, width, marks: Marks) -> None:
    paint = skia.Paint(AntiAlias=True, Style=skia.Paint.kStroke_Style)
    paint.setStrokeCap(skia.Paint.kRound_Cap)
    paint.setStrokeJoin(skia.Paint.kRound_Join)
    dot = skia.Paint(AntiAlias=True)
    # A touch-down that is not opaque is drawn in a layer of its own, each mark replacing what
    # the earlier ones put there (kSrc), so its overlapping caps do not darken it; the layer is
    # then composited over the paper.
    starts = np.flatnonzero(np.concatenate([[True], np.diff(marks.run) != 0])).tolist()
    starts.append(len(marks))
    colour = marks.colour.tolist()
    alpha = np.clip(np.round(marks.alpha * 255), 0, 255).astype(int).tolist()
    a_l, b_l, w_l = a.tolist(), b.tolist(), width.tolist()
    for g0, g1 in zip(starts[:-1], starts[1:], strict=True):
        layered = min(alpha[g0:g1]) < 255
        mode = skia.BlendMode.kSrc if layered else skia.BlendMode.kSrcOver
        paint.setBlendMode(mode)
        dot.setBlendMode(mode)
        if layered:
            canvas.saveLayer()
        i = g0
        while i < g1:
            r, g, bl = colour[i]
            argb = skia.ColorSetARGB(alpha[i], r, g, bl)
            paint.setColor(argb)
            dot.setColor(argb)
            j = _constant_stretch(i, g1, a_l, b_l, w_l, colour, alpha)
            if j > i + 1 or (w_l[i][0] == w_l[i][1] and a_l[i] != b_l[i]):
                # one path for a stretch of constant width: anti-aliased once, so the rims
                # of its many short segments do not pile up into a wider line
                path = skia.Path()
                path.moveTo(*a_l[i])
                for k in range(i, j):
                    path.lineTo(*b_l[k])
                paint.setStrokeWidth(w_l[i][0])
                canvas.drawPath(path, paint)
            else:
                _segment(canvas, a_l[i], b_l[i], w_l[i], paint, dot)
            i = j
        if layered:
            canvas.restore()


def _constant_stretch(i, end, a_l, b_l, w_l, colour, alpha) -> int:
    """One past the last mark from ``i`` that continues mark ``i``'s line at its width."""
    w = w_l[i][0]
    if w_l[i][1] != w or a_l[i] == b_l[i]:
        return i + 1
    j = i + 1
    while (
        j < end
        and w_l[j][0] == w
        and w_l[j][1] == w
        and a_l[j] == b_l[j - 1]
        and a_l[j] != b_l[j]
        and colour[j] == colour[i]
        and alpha[j] == alpha[i]
    ):
        j += 1
    return j


def _segment(canvas, a, b, w, paint, dot) -> None:
    """One mark: a disc where it does not move; where its width changes, the exact outline of
    a round brush swept along it (its two end discs joined by their outer tangents), filled as
    one anti-aliased path (short capped pieces would each add their rims); else a capped line."""
    (x0, y0), (x1, y1), (w0, w1) = a, b, w
    if abs(x1 - x0) < 1e-9 and abs(y1 - y0) < 1e-9:
        canvas.drawCircle(x0, y0, max(w0, w1) / 2, dot)
        return
    if abs(w1 - w0) <= _TAPER_STEP:
        paint.setStrokeWidth((w0 + w1) / 2)
        canvas.drawLine(x0, y0, x1, y1, paint)
        return
    canvas.drawPath(taper_outline(a, b, w0 / 2, w1 / 2), dot)


def taper_outline(a, b, r0: float, r1: float) -> skia.Path:
    """The region a round brush covers moving from ``a`` (radius ``r0``) to ``b`` (radius
    ``r1``), px, its radius changing linearly: both end discs and the band between their
    outer tangents (the larger disc alone when it holds the other)."""
    (x0, y0), (x1, y1) = a, b
    dx, dy = x1 - x0, y1 - y0
    d = float(np.hypot(dx, dy))
    path = skia.Path()
    path.setFillType(skia.PathFillType.kWinding)
    if d <= abs(r0 - r1):
        x, y, r = (x0, y0, r0) if r0 >= r1 else (x1, y1, r1)
        path.addCircle(x, y, r, skia.PathDirection.kCW)
        return path
    ux, uy = dx / d, dy / d
    s = (r0 - r1) / d  # the tangents' touch points lean back by asin(s) from the normal
    c = float(np.sqrt(max(1.0 - s * s, 0.0)))
    m = [(ux * s - uy * c, uy * s + ux * c), (ux * s + uy * c, uy * s - ux * c)]
    quad = [
        (x0 + r0 * m[0][0], y0 + r0 * m[0][1]),
        (x1 + r1 * m[0][0], y1 + r1 * m[0][1]),
        (x1 + r1 * m[1][0], y1 + r1 * m[1][1]),
        (x0 + r0 * m[1][0], y0 + r0 * m[1][1]),
    ]
    area = sum(
        xa * yb - xb * ya for (xa, ya), (xb, yb) in zip(quad, quad[1:] + quad[:1], strict=True)
    )
    if area < 0:  # every contour clockwise on screen (y down), so the winding fill is a union
        quad.reverse()
    path.addPoly([skia.Point(*q) for q in quad], True)
    path.addCircle(x0, y0, r0, skia.PathDirection.kCW)
    path.addCircle(x1, y1, r1, skia.PathDirection.kCW)
    return path


def image_transform(placement, px_per_mm: float) -> tuple[np.ndarray, tuple[int, int]]:
    """The (2, 3) mm -> px map that undoes ``placement`` (image orientation, image x right, y
    down, at ``px_per_mm``) and the output size (width, height) px."""
    s = placement.scale
    ox, oy = placement.offset
    iw, ih = placement.image_size
    k = s * px_per_mm
    if placement.rotate:
        t = [[0.0, -px_per_mm, k * iw + px_per_mm * oy], [-px_per_mm, 0.0, k * ih + px_per_mm * ox]]
    else:
        t = [[px_per_mm, 0.0, -px_per_mm * ox], [0.0, -px_per_mm, k * ih + px_per_mm * oy]]
    return np.array(t), (max(1, round(iw * k)), max(1, round(ih * k)))


def bed_transform(area, px_per_mm: float) -> tuple[np.ndarray, tuple[int, int]]:
    """The (2, 3) mm -> px map of a top view of ``area`` (x, y, width, height mm; machine y up,
    so rows run away from the operator upwards) and its size (width, height) px."""
    x0, y0, w, h = area
    t = np.array([[px_per_mm, 0.0, -px_per_mm * x0], [0.0, -px_per_mm, px_per_mm * (y0 + h)]])
    return t, (max(1, round(w * px_per_mm)), max(1, round(h * px_per_mm)))


def as_plotted(plan: Plan, program: Program, px_per_mm: float = PX_PER_MM) -> np.ndarray:
    """What ``program`` puts on paper, over the drawing's area in the image's orientation:
    (H, W, 3) uint8 at ``px_per_mm`` (W, H: the image size times its mm/px times px_per_mm)."""
    t, size = image_transform(plan.placement, px_per_mm)
    marks = program_marks(program, plan.profile)
    return render_marks(marks, size, t, px_per_mm, plan.profile.paper)


def bed_preview(program: Program, profile: Profile, px_per_mm: float = PX_PER_MM) -> np.ndarray:
    """What ``program`` puts on the profile's canvas, top view: (H, W, 3) uint8."""
    t, size = bed_transform(profile.canvas, px_per_mm)
    return render_marks(program_marks(program, profile), size, t, px_per_mm, profile.paper)
