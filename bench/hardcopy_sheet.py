"""The hard-copy contact sheet: photo | on-screen painting | as plotted, brush | as plotted, pen.

Run: ``.venv/bin/python -m bench.hardcopy_sheet [-o docs/hardcopy_contact_sheet.png]
[--images coffee,chelsea,astronaut] [--width 360]``

Each row is one image; each tile is scaled to ``--width`` px. "As plotted" is the preview of
the G-code ``brushgraph plot IMAGE --profile brush-z`` / ``pen-z`` would send (the drawing for
the tool, rendered from the program's moves); a caption gives SSIM / PSNR (blurred 1 mm, as in
``bench.bench_hardcopy``), the estimated plot time and the drawn length.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import skimage.data
from PIL import Image, ImageDraw

from bench.bench_hardcopy import photo_at, score, seen
from devices.hardcopy import tool_copy
from devices.profiles import load_profile
from engine.image import resize_to_max_side

CAPTION = 18


def tile(img: np.ndarray, width: int, caption: str) -> Image.Image:
    h = round(img.shape[0] * width / img.shape[1])
    small = cv2.resize(img, (width, h), interpolation=cv2.INTER_AREA)
    out = Image.new("RGB", (width, h + CAPTION), (255, 255, 255))
    out.paste(Image.fromarray(small), (0, 0))
    ImageDraw.Draw(out).text((4, h + 3), caption, fill=(0, 0, 0))
    return out


def row(name: str, width: int) -> list[Image.Image]:
    from engine.painting import PaintConfig, paint, render

    img = resize_to_max_side(getattr(skimage.data, name)(), 1024)
    tiles = [tile(img, width, f"{name}: photo")]
    cfg = PaintConfig()
    tiles.append(tile(render(paint(img, cfg), cfg), width, "on-screen painting"))
    for profile in ("brush-z", "pen-z"):
        prof = load_profile(profile)
        copy = tool_copy(img, prof)
        preview = copy.preview()
        lum = prof.kind == "pen"
        ssim, psnr = score(preview, seen(photo_at(img, preview.shape[1::-1]), lum), lum)
        st = copy.plan.stats
        tiles.append(
            tile(
                preview,
                width,
                f"as plotted, {profile}: {ssim:.2f} / {psnr:.1f} dB, "
                f"{copy.seconds / 60:.0f} min, {st['drawn_mm'] / 1000:.0f} m",
            )
        )
    return tiles


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default="docs/hardcopy_contact_sheet.png")
    ap.add_argument("--images", default="coffee,chelsea,astronaut")
    ap.add_argument("--width", type=int, default=360)
    args = ap.parse_args()
    rows = [row(n, args.width) for n in args.images.split(",")]
    heights = [max(t.height for t in r) for r in rows]
    sheet = Image.new("RGB", (4 * args.width + 15, sum(heights) + 5 * len(rows)), (255,) * 3)
    y = 0
    for r, h in zip(rows, heights, strict=True):
        for i, t in enumerate(r):
            sheet.paste(t, (i * (args.width + 5), y))
        y += h + 5
    sheet.save(args.output, optimize=True)
    print(f"wrote {args.output} ({sheet.width}x{sheet.height})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
