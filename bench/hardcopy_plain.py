"""An independent plain renderer of G-code for the hard-copy benchmark.

It reads the G-code *text* (not ``devices``' move records or medium model) and draws what a
pen or brush would leave with PIL: ``ImageDraw`` lines of whole-pixel width plus a disc at each
end for round caps, opaque, in the ink of the current pen (``(pen N ...)`` comments before each
``M0``) or the paint of the last well dipped in. It shares no code with ``devices.medium`` or
``devices.preview``, so the preview cannot flatter itself: where the two disagree, one is wrong.
"""

from __future__ import annotations

import re

import numpy as np
from PIL import Image, ImageDraw

_WORD = re.compile(r"([A-Z])([-+]?[0-9.]+)")
_PEN = re.compile(r"\(pen (\d+)")


def render_gcode(lines, profile, placement, px_per_mm: float = 4.0) -> np.ndarray:
    """(H, W, 3) uint8: the marks of G-code ``lines`` over the drawing's area in image
    orientation (``placement`` undone), at ``px_per_mm``."""
    iw, ih = placement.image_size
    k = placement.scale * px_per_mm
    size = (max(1, round(iw * k)), max(1, round(ih * k)))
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

    def mark(a, b, width_mm: float, color) -> None:
        w = max(1, round(width_mm * px_per_mm))
        pa, pb = to_px(*a), to_px(*b)
        if pa != pb:
            draw.line([pa, pb], fill=color, width=w)
        r = w / 2
        for cx, cy in (pa, pb):
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color)

    brush = profile.kind == "brush"
    wells = {(round(w.x, 2), round(w.y, 2)): w.color for w in profile.wells}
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
                w = float(np.interp((min(z, 0.0) + nz) / 2, depth, widths))
                mark((x, y), (nx, ny), w, paint)
            elif paint is not None and nz < 0:
                mark((nx, ny), (nx, ny), float(np.interp(nz, depth, widths)), paint)
        elif profile.lift == "servo":
            if servo_down:
                mark((x, y), (nx, ny), pen.width, pen.color)
        elif nz <= profile.z_down + 1e-9:
            mark((x, y) if z <= profile.z_down + 1e-9 else (nx, ny), (nx, ny), pen.width, pen.color)
        x, y, z = nx, ny, nz
    return np.asarray(img)
