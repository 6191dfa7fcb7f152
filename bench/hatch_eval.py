"""Hatching for one pen against the photo and against ``hatched``: ``python -m bench.hatch_eval``.

Each image is placed on the pen-z canvas (devices.geometry.fit_placement); the strokes are drawn
at 4 px/mm, supersampled twice, as round-capped lines of the pen's width (OpenCV, anti-aliased),
independently of any preview; photo and drawing are blurred by a Gaussian of sigma = 1 mm and
compared in luminance (SSIM, PSNR, data range 1). Drawn length and estimated time come from
the plan and program the plotter would get (devices.plan.build_plan, the adapter's estimate).
``hatched`` (PyPI) runs in its own environment (``HATCHED_PYTHON``, default
/tmp/hatched-venv/bin/python) at 0.8 mm pitch; it is skipped when that is missing.

Options: ``--images coffee,chelsea,...`` (skimage names or paths), ``--bsds N`` (first N of
../shared/data/bsds500-val), ``--no-hatched``, ``--sheet OUT.png`` (photo | ours | hatched).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data
from PIL import Image, ImageDraw
from skimage.io import imread
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from devices.adapter import adapter_for
from devices.geometry import fit_placement
from devices.plan import build_plan
from devices.preview import as_plotted
from devices.profiles import load_profile
from engine.hardcopy.hatch import PlotPace, hatch_strokes, luminance
from engine.painting.strokes import Stroke, StrokeList

PX_PER_MM = 4
SIGMA_MM = 1.0
PEN_MM = 0.5
HATCHED_PITCH_MM = 0.8
BSDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-val" / "images"
HATCHED_PYTHON = os.environ.get("HATCHED_PYTHON", "/tmp/hatched-venv/bin/python")
HATCHED_CODE = """
import json, sys
import hatched
mls = hatched.hatch(sys.argv[1], hatch_pitch=float(sys.argv[2]), show_plot=False, save_svg=False)
json.dump([list(g.coords) for g in mls.geoms], open(sys.argv[3], "w"))
"""


# The pen-z plots' pace, fitted (least squares, 12 hatchings of 4 images, errors under 30 s) to
# the adapter's estimate: 0.97 of the draw feed, 0.50 s a path, 0.104 s a run.
DRAW_EFFICIENCY = 0.97
S_PER_PATH = 0.50
S_PER_RUN = 0.104
TIME_LIMIT_S = 58 * 60


def pace_for(profile) -> PlotPace:
    mm_per_s = profile.feed_draw / 60 * DRAW_EFFICIENCY
    return PlotPace(TIME_LIMIT_S, mm_per_s, S_PER_PATH, S_PER_RUN)


def load(name: str) -> tuple[str, np.ndarray]:
    if hasattr(skimage.data, name):
        return name, getattr(skimage.data, name)()[..., :3]
    return Path(name).stem, imread(name)[..., :3]


def render(strokes: StrokeList, mm_per_px: float, size: tuple[int, int]) -> np.ndarray:
    """Luminance (h, w) float in 0..1 of black round-capped lines on white at 4 px/mm, drawn
    from the strokes with PIL (4x supersampled), independently of the preview."""
    ss = 4
    k = PX_PER_MM * ss * mm_per_px  # supersampled px per image px
    img = Image.new("L", (size[0] * ss, size[1] * ss), 255)
    draw = ImageDraw.Draw(img)
    for s in strokes:
        width = max(int(round(float(s.widths[0]) * k)), 1)
        pts = [tuple(p) for p in (s.points * k).tolist()]
        if len(pts) > 1:
            draw.line(pts, fill=0, width=width, joint="curve")
        r = width / 2
        for x, y in (pts[0], pts[-1]):
            draw.ellipse([x - r, y - r, x + r, y + r], fill=0)
    small = img.resize(size, Image.Resampling.BOX)
    return np.asarray(small, np.float64) / 255.0


def preview(strokes: StrokeList, profile):
    """The as-plotted luminance from the program (devices.preview), its drawn km, travel km,
    path count and estimated seconds."""
    plan = build_plan(strokes, profile)
    adapter = adapter_for(profile)
    program = adapter.emit(plan)
    seconds = adapter.estimate(program)
    lum = luminance(as_plotted(plan, program, PX_PER_MM))
    figures = (plan.stats["drawn_mm"] / 1000, plan.stats["travel_mm"] / 1000, len(plan.paths))
    return lum, (*figures, seconds)


def score(photo: np.ndarray, drawn: np.ndarray) -> tuple[float, float]:
    s = SIGMA_MM * PX_PER_MM
    a = cv2.GaussianBlur(photo, (0, 0), s)
    b = cv2.GaussianBlur(drawn, (0, 0), s)
    return (
        float(structural_similarity(a, b, data_range=1.0)),
        float(peak_signal_noise_ratio(a, b, data_range=1.0)),
    )


def hatched_strokes(image: np.ndarray, mm_per_px: float) -> StrokeList | None:
    if not Path(HATCHED_PYTHON).exists():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.png", Path(tmp) / "out.json"
        cv2.imwrite(str(src), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        pitch_px = HATCHED_PITCH_MM / mm_per_px
        subprocess.run(
            [HATCHED_PYTHON, "-c", HATCHED_CODE, str(src), str(pitch_px), str(out)],
            check=True,
            capture_output=True,
        )
        lines = json.loads(out.read_text())
    h, w = image.shape[:2]
    width = PEN_MM / mm_per_px
    strokes = tuple(
        Stroke.make(np.clip(np.asarray(c), 0, [w, h]), np.full(len(c), width), (0, 0, 0))
        for c in lines
        if len(c) >= 2
    )
    return StrokeList(w, h, (255, 255, 255), strokes)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", default="coffee,chelsea,astronaut")
    ap.add_argument("--bsds", type=int, default=0)
    ap.add_argument("--no-hatched", action="store_true")
    ap.add_argument("--sheet", default="")
    args = ap.parse_args()
    names = [n for n in args.images.split(",") if n]
    names += [str(p) for p in sorted(BSDS.glob("*.jpg"))[: args.bsds]]
    profile = load_profile("pen-z")
    print(
        "image         SSIM  PSNR (PIL: SSIM  PSNR)  drawn_m travel_m paths   min  hatch_s"
        " | hatched SSIM  PSNR drawn_m   min"
    )
    tiles = []
    for name in names:
        label, image = load(name)
        h, w = image.shape[:2]
        mm_per_px = fit_placement(w, h, profile).scale
        size = (int(round(w * mm_per_px * PX_PER_MM)), int(round(h * mm_per_px * PX_PER_MM)))
        photo = cv2.resize(luminance(image), size, interpolation=cv2.INTER_AREA)
        t0 = time.perf_counter()
        ours = hatch_strokes(image, mm_per_px, PEN_MM, pace=pace_for(profile))
        t_hatch = time.perf_counter() - t0
        drawn, (m, travel, paths, sec) = preview(ours, profile)
        drawn = cv2.resize(drawn, size, interpolation=cv2.INTER_AREA)
        ssim, psnr = score(photo, drawn)
        pil_ssim, pil_psnr = score(photo, render(ours, mm_per_px, size))
        line = (
            f"{label:12s} {ssim:.3f} {psnr:5.2f}      {pil_ssim:.3f} {pil_psnr:5.2f}  "
            f"{m:7.1f} {travel:8.1f} {paths:5d} {sec / 60:5.1f} {t_hatch:7.2f}"
        )
        row = [photo, drawn]
        theirs = None if args.no_hatched else hatched_strokes(image, mm_per_px)
        if theirs is not None:
            their_drawn, (hm, _, _, hsec) = preview(theirs, profile)
            their_drawn = cv2.resize(their_drawn, size, interpolation=cv2.INTER_AREA)
            hs, hp = score(photo, their_drawn)
            line += f" |       {hs:.3f} {hp:5.2f} {hm:7.1f} {hsec / 60:5.1f}"
            row.append(their_drawn)
        print(line, flush=True)
        if args.sheet:
            tiles.append(np.hstack(row))
    if args.sheet and tiles:
        wmax = max(t.shape[1] for t in tiles)
        tiles = [np.pad(t, ((0, 8), (0, wmax - t.shape[1])), constant_values=1.0) for t in tiles]
        cv2.imwrite(args.sheet, np.round(np.vstack(tiles) * 255).astype(np.uint8))
    return 0


if __name__ == "__main__":
    sys.exit(main())
