"""The simulator's recorded tool path as a PNG (a top view of the bed, machine y up)."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

from simulators.toolpath import Contact, Segment


def render_path(
    segments: list[Segment],
    bed: tuple[float, float],
    path: str | Path,
    px_per_mm: float = 4.0,
    contact: Contact | None = None,
    pen_mm: float = 0.5,
    width_per_depth: float = 2.0,
    travel: bool = True,
) -> Path:
    """Draw ``segments`` on a ``bed`` = (width, height) mm canvas and save a PNG.

    Segments on the paper are black; with ``contact.paper_z``, a segment below the paper is as
    wide as ``pen_mm + width_per_depth * depth`` (a brush pressed deeper paints wider). Pen-up
    travel is drawn thin and light when ``travel`` is set.
    """
    contact = contact or Contact()
    w, h = bed
    img = Image.new("RGB", (max(1, round(w * px_per_mm)), max(1, round(h * px_per_mm))), "white")
    draw = ImageDraw.Draw(img)

    def px(p):
        return (p[0] * px_per_mm, (h - p[1]) * px_per_mm)

    for s in segments:
        if s.start[:2] == s.end[:2]:
            continue
        if s.touch:
            depth = max(0.0, contact.paper_z - min(s.start[2], s.end[2]))
            width = pen_mm + (width_per_depth * depth if contact.servo_down is None else 0)
            draw.line(
                [px(s.start), px(s.end)], fill=(20, 20, 20), width=max(1, round(width * px_per_mm))
            )
        elif travel:
            draw.line([px(s.start), px(s.end)], fill=(150, 190, 230), width=1)
    path = Path(path)
    img.save(path)
    return path
