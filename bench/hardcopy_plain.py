"""An independent plain renderer of G-code for the hard-copy benchmark.

It reads the G-code *text* (not ``devices``' move records or medium model) and draws what a
pen or brush would leave with PIL: each segment an ``ImageDraw`` polygon (its body) and two
discs (round caps), drawn four times finer and box-averaged down, opaque, in the ink of the
current pen (``(pen N ...)`` comments before each ``M0``) or the paint of the last well dipped
in. PIL fills every pixel a shape touches, so shapes are drawn half a (fine) pixel inside their
edge; this errs light: on a flat hatched grey it is about 6 grey levels lighter than the
limit both renderers approach at finer pixels. It shares no code with ``devices.medium`` or
``devices.preview``, so the preview cannot flatter itself: where the two disagree, one is wrong.
"""

from __future__ import annotations

import re

import numpy as np
from PIL import Image, ImageDraw

_WORD = re.compile(r"([A-Z])([-+]?[0-9.]+)")
_PEN = re.compile(r"\(pen (\d+)")


def render_gcode(
    lines, profile, placement, px_per_mm: float = 4.0, supersample: int = 4
) -> np.ndarray:
    """(H, W, 3) uint8: the marks of G-code ``lines`` over the drawing's area in image
    orientation (``placement`` undone), at ``px_per_mm``. Drawn ``supersample`` times finer
    and averaged down (PIL does not anti-alias: at 4 px/mm its shapes would be off by up to
    1/8 mm, a quarter of a pen line)."""
    iw, ih = placement.image_size
    out_size = (
        max(1, round(iw * placement.scale * px_per_mm)),
        max(1, round(ih * placement.scale * px_per_mm)),
    )
    px_per_mm = px_per_mm * supersample
    k = placement.scale * px_per_mm
    size = (out_size[0] * supersample, out_size[1] * supersample)
    img = Image.new("RGB", size, tuple(profile.paper))
    draw = ImageDraw.Draw(img)

    def to_px(x: float, y: float) -> tuple[float, float]:
        # image px from machine mm, inverting placement.apply
        u, v = (
            (x - placement.offset[0]) / placement.scale,
            (y - placement.offset[1]) / placement.scale,
        )
        px, py = (iw - v, ih - u) if placement.rotate else (u, ih - v)
        return px * k, py * k

    def capsule(p: np.ndarray, q: np.ndarray, w: float, colour) -> None:
        # PIL fills the pixels a shape's outline touches, half a pixel beyond it on each
        # side, so the outline is drawn half a pixel inside the true edge
        r = max(w / 2 - 0.5, 0.0)
        d = q - p
        n = np.hypot(*d)
        if n > 1e-9:
            off = np.array([-d[1], d[0]]) / n * r
            draw.polygon(
                [tuple(p + off), tuple(q + off), tuple(q - off), tuple(p - off)], fill=colour
            )
        for cx, cy in (p, q):
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour)

    def mark(a, b, width_mm: float, colour, end_width_mm: float | None = None) -> None:
        """A round-capped line from a to b (mm); a brush's width goes linearly from
        ``width_mm`` to ``end_width_mm``, drawn in pieces 1 px of width apart."""
        w0 = width_mm * px_per_mm
        w1 = w0 if end_width_mm is None else end_width_mm * px_per_mm
        pa, pb = np.array(to_px(*a)), np.array(to_px(*b))
        n = max(1, int(abs(w1 - w0)))
        for i in range(n):
            w = w0 + (w1 - w0) * (i + 0.5) / n
            capsule(pa + (pb - pa) * i / n, pa + (pb - pa) * (i + 1) / n, w, colour)

    brush = profile.kind == "brush"
    wells = {(round(w.x, 2), round(w.y, 2)): w.colour for w in profile.wells}
    rinse = (
        None if profile.rinse is None else (round(profile.rinse[0], 2), round(profile.rinse[1], 2))
    )
    depth = np.array(profile.depth_z[::-1])
    widths = np.array(profile.width_mm[::-1])
    pen = profile.pens[0] if profile.pens else None
    x = y = 0.0
    z = profile.z_up
    servo_down = False
    paint = None
    for line in lines:
        m = _PEN.match(line)
        if m:
            pen = profile.pens[int(m.group(1)) - 1]
            continue
        words = dict(_WORD.findall(line))
        if line.startswith("M3S"):
            servo_down = int(float(words["S"])) == profile.servo_down
            continue
        if not (line.startswith("G0") or line.startswith("G1")):
            continue
        nx, ny, nz = (float(words.get(a, v)) for a, v in (("X", x), ("Y", y), ("Z", z)))
        if brush:
            at = (round(nx, 2), round(ny, 2))
            if nz <= profile.dip_z + 1e-6 and (at in wells or at == rinse):
                paint = wells.get(at)  # a rinse leaves the brush clean
            elif paint is not None and nz < 0 and (z < 0 or (nx, ny) != (x, y)):
                w0, w1 = np.interp([min(z, -1e-9), nz], depth, widths)
                mark((x, y), (nx, ny), float(w0), paint, float(w1))
            elif paint is not None and nz < 0:
                mark((nx, ny), (nx, ny), float(np.interp(nz, depth, widths)), paint)
        elif profile.lift == "servo":
            if servo_down:
                mark((x, y), (nx, ny), pen.width, pen.colour)
        elif nz <= profile.z_down + 1e-9:
            mark(
                (x, y) if z <= profile.z_down + 1e-9 else (nx, ny), (nx, ny), pen.width, pen.colour
            )
        x, y, z = nx, ny, nz
    return np.asarray(img.resize(out_size, Image.Resampling.BOX))
