"""Hatching for one pen against the photo and against ``hatched``: ``python -m bench.hatch_eval``.

Each image is placed on the pen-z canvas (devices.geometry.fit_placement); each drawing is
rendered at 4 px/mm twice: as plotted, from the program (devices.preview), and independently
from the strokes by PIL (round-capped lines of the pen's width, 4x supersampled); photo and
rendering are blurred by a Gaussian of sigma = 1 mm and compared in luminance (SSIM, PSNR,
data range 1). Drawn length and estimated time come from
the plan and program the plotter would get (devices.plan.build_plan, the adapter's estimate).
``hatched`` (PyPI) runs in its own environment (``HATCHED_PYTHON``, default
/tmp/hatched-venv/bin/python) at 0.8 mm pitch; it is skipped when that is missing. Beside it:
our hatching held to hatched's drawn length on that image (``max_length_mm``), and hatched at
the coarsest finer pitch (``FINER_PITCHES_MM``) that draws at least as much as our default, so
each is compared at equal or more length than ours.

Options: ``--images coffee,chelsea,108082,...`` (skimage names, paths or BSDS stems),
``--bsds N`` (first N of ../shared/data/bsds500-val), ``--no-hatched``, ``--sheet OUT.png``
(photo | ours | ours at hatched's length | hatched), ``--minutes M`` (our hatching's time
limit, default 58)."""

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
from engine.hardcopy.hatch import PlotPace, hatch_strokes
from engine.hardcopy.tone import drawn_length_mm, luminance
from engine.painting.strokes import Stroke, StrokeList

PX_PER_MM = 4
SIGMA_MM = 1.0
PEN_MM = 0.5
HATCHED_PITCH_MM = 0.8
BSDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-val" / "images"
HATCHED_PYTHON = os.environ.get("HATCHED_PYTHON", "/tmp/hatched-venv/bin/python")
FINER_PITCHES_MM = (0.6, 0.5, 0.4, 0.3, 0.25)  # tried in turn until hatched draws as much as we do
# hatched 0.2 raises inside its own hatching on some images (issue 22's "fails on 10 of 23"):
# shapely returns a Point where a hatch line ends on its frame, which its MultiLineString()
# refuses, and a level no pixel is lighter than has no mask (None). The script runs hatched as
# it is first; only if that draws nothing does it run it again with the two shims below (its
# own lines, minus those zero-length points; an empty mask for a level nothing is lighter than).
HATCHED_CODE = """
import json, sys
import hatched
from hatched import hatched as impl
from shapely.geometry import MultiLineString, Polygon

def run():
    m = hatched.hatch(sys.argv[1], hatch_pitch=float(sys.argv[2]), show_plot=False, save_svg=False)
    return [list(g.coords) for g in getattr(m, "geoms", [m])]

def lines_only(geom=None):
    kind = getattr(geom, "geom_type", None)
    if kind == "GeometryCollection":
        geom = [g for g in geom.geoms if g.geom_type == "LineString"]
    elif kind == "LineString":
        geom = [geom]
    return MultiLineString(geom)

lines, shimmed = run(), False
if not lines:
    build_mask = impl._build_mask
    impl._build_mask = lambda contours: build_mask(contours) or Polygon()
    impl.MultiLineString = lines_only
    lines, shimmed = run(), True
json.dump({"lines": lines, "shimmed": shimmed}, open(sys.argv[3], "w"))
"""


# The pen-z plots' pace, fitted (least squares, 12 hatchings of 4 images, errors under 30 s) to
# the adapter's estimate: 0.97 of the draw feed, 0.50 s a path, 0.104 s a run.
DRAW_EFFICIENCY = 0.97
S_PER_PATH = 0.50
S_PER_RUN = 0.104
TIME_LIMIT_S = 58 * 60


def pace_for(profile, seconds: float = TIME_LIMIT_S) -> PlotPace:
    mm_per_s = profile.feed_draw / 60 * DRAW_EFFICIENCY
    return PlotPace(seconds, mm_per_s, S_PER_PATH, S_PER_RUN)


def load(name: str) -> tuple[str, np.ndarray]:
    """An image by skimage.data name, path, or the stem of one of ``BSDS``'s images."""
    if hasattr(skimage.data, name):
        return name, getattr(skimage.data, name)()[..., :3]
    path = Path(name)
    if not path.exists() and (BSDS / f"{name}.jpg").exists():
        path = BSDS / f"{name}.jpg"
    if not path.exists():
        raise SystemExit(f"--images: {name!r} is no skimage.data image, file or {BSDS} stem")
    return path.stem, imread(path)[..., :3]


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


def hatched_strokes(
    image: np.ndarray, mm_per_px: float, pitch_mm: float = HATCHED_PITCH_MM, pen_mm: float = PEN_MM
) -> tuple[StrokeList | None, bool]:
    """``hatched``'s lines for ``image`` at ``pitch_mm`` as strokes of a ``pen_mm`` black pen,
    and whether it needed the shims of ``HATCHED_CODE`` to draw; (None, False) when
    ``HATCHED_PYTHON`` is missing or it draws nothing."""
    if not Path(HATCHED_PYTHON).exists():
        return None, False
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.png", Path(tmp) / "out.json"
        cv2.imwrite(str(src), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        subprocess.run(
            [HATCHED_PYTHON, "-W", "ignore", "-c", HATCHED_CODE, str(src)]
            + [str(pitch_mm / mm_per_px), str(out)],
            check=True,
            capture_output=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        found = json.loads(out.read_text())
    h, w = image.shape[:2]
    width = pen_mm / mm_per_px
    strokes = tuple(
        Stroke.make(np.clip(np.asarray(c, float), 0, [w, h]), np.full(len(c), width), (0, 0, 0))
        for c in found["lines"]
        if len(c) >= 2
    )
    if not strokes:
        return None, False
    return StrokeList(w, h, (255, 255, 255), strokes), bool(found["shimmed"])


def finer_hatched(image: np.ndarray, mm_per_px: float, at_least_mm: float, pen_mm: float = PEN_MM):
    """``hatched`` at the coarsest of ``FINER_PITCHES_MM`` that draws at least ``at_least_mm``
    (else the finest): (pitch mm, strokes, shimmed), or None when it draws nothing."""
    found = None
    for pitch in FINER_PITCHES_MM:
        strokes, shimmed = hatched_strokes(image, mm_per_px, pitch, pen_mm)
        if strokes is None:
            continue
        found = (pitch, strokes, shimmed)
        if drawn_length_mm(strokes, mm_per_px) >= at_least_mm:
            break
    return found


class Scorer:
    """Scores of stroke lists for one image on the pen-z canvas: the as-plotted preview and
    the PIL rendering, each against the photo (luminance, blurred sigma 1 mm)."""

    def __init__(self, image: np.ndarray, profile):
        h, w = image.shape[:2]
        self.profile = profile
        self.mm_per_px = fit_placement(w, h, profile).scale
        k = self.mm_per_px * PX_PER_MM
        self.size = (int(round(w * k)), int(round(h * k)))
        self.photo = cv2.resize(luminance(image), self.size, interpolation=cv2.INTER_AREA)

    def __call__(self, strokes: StrokeList) -> dict:
        drawn, (m, travel, paths, sec) = preview(strokes, self.profile)
        drawn = cv2.resize(drawn, self.size, interpolation=cv2.INTER_AREA)
        ssim, psnr = score(self.photo, drawn)
        pil = score(self.photo, render(strokes, self.mm_per_px, self.size))
        return {
            "ssim": ssim,
            "psnr": psnr,
            "pil_ssim": pil[0],
            "pil_psnr": pil[1],
            "m": m,
            "travel_m": travel,
            "paths": paths,
            "min": sec / 60,
            "picture": drawn,
        }


def _cell(r: dict | None) -> str:
    if r is None:
        return "failed | — | —"
    return (
        f"{r['ssim']:.3f} / {r['psnr']:.2f} | {r['pil_ssim']:.3f} / {r['pil_psnr']:.2f} | "
        f"{r['m']:.1f}"
    )


def ahead(ours: dict, theirs: dict | None) -> bool:
    """Ours beats theirs on SSIM and PSNR by both renderers at no more drawn length."""
    if theirs is None:
        return False
    return (
        ours["m"] <= theirs["m"]
        and ours["ssim"] > theirs["ssim"]
        and ours["psnr"] > theirs["psnr"]
        and ours["pil_ssim"] > theirs["pil_ssim"]
        and ours["pil_psnr"] > theirs["pil_psnr"]
    )


HEAD = (
    "| image | ours: SSIM / PSNR | PIL | m | min | hatched 0.8 mm: SSIM / PSNR | PIL | m "
    "| ours at hatched's m: SSIM / PSNR | PIL | m | min | hatched finer: pitch | SSIM / PSNR "
    "| PIL | m | hatch s |\n|" + "---|" * 18
)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", default="coffee,chelsea,astronaut")
    ap.add_argument("--bsds", type=int, default=0)
    ap.add_argument("--no-hatched", action="store_true")
    ap.add_argument("--sheet", default="", help="photo | ours | ours at hatched's m | hatched")
    ap.add_argument(
        "--minutes", type=float, default=TIME_LIMIT_S / 60, help="our hatching's time limit"
    )
    args = ap.parse_args()
    names = [n for n in args.images.split(",") if n]
    names += [str(p) for p in sorted(BSDS.glob("*.jpg"))[: args.bsds]]
    profile = load_profile("pen-z")
    pace = pace_for(profile, args.minutes * 60)
    print(HEAD)
    tiles, tally = [], {"at_their_m": 0, "their_more_m": 0, "hatched": 0, "shimmed": []}
    for name in names:
        label, image = load(name)
        scorer = Scorer(image, profile)
        t0 = time.perf_counter()
        mine = hatch_strokes(image, scorer.mm_per_px, PEN_MM, pace=pace)
        t_hatch = time.perf_counter() - t0
        ours = scorer(mine)
        row = [scorer.photo, ours["picture"]]
        line = f"| {label} | {_cell(ours)} | {ours['min']:.1f} | "
        theirs, shimmed = (None, False)
        if not args.no_hatched:
            theirs, shimmed = hatched_strokes(image, scorer.mm_per_px)
        if theirs is None:
            line += f"{_cell(None)} | — | — | — | — | — | — | — | — |"
        else:
            tally["hatched"] += 1
            their = scorer(theirs)
            budget = drawn_length_mm(theirs, scorer.mm_per_px)
            mine_at = hatch_strokes(
                image, scorer.mm_per_px, PEN_MM, pace=pace, max_length_mm=budget
            )
            at = scorer(mine_at)
            tally["at_their_m"] += ahead(at, their)
            finer = finer_hatched(image, scorer.mm_per_px, drawn_length_mm(mine, scorer.mm_per_px))
            fine = scorer(finer[1]) if finer else None
            tally["their_more_m"] += fine is not None and ahead(ours, fine)
            shimmed = shimmed or bool(finer and finer[2])
            pitch = f"{finer[0]:g}" if finer else "—"
            line += f"{_cell(their)} | {_cell(at)} | {at['min']:.1f} | {pitch} | {_cell(fine)} |"
            row += [at["picture"], their["picture"]]
        if shimmed:
            tally["shimmed"].append(label)
        print(f"{line} {t_hatch:.2f} |", flush=True)
        if args.sheet:
            tiles.append(np.hstack(row))
    print(
        f"\nours at hatched's drawn length ahead of hatched on SSIM and PSNR, both renderers: "
        f"{tally['at_their_m']}/{tally['hatched']}; ours (default) ahead of hatched at a finer "
        f"pitch drawing at least as much: {tally['their_more_m']}/{tally['hatched']}; hatched "
        f"needed the shims on: {', '.join(tally['shimmed']) or 'none'}"
    )
    if args.sheet and tiles:
        wmax = max(t.shape[1] for t in tiles)
        tiles = [np.pad(t, ((0, 8), (0, wmax - t.shape[1])), constant_values=1.0) for t in tiles]
        cv2.imwrite(args.sheet, np.round(np.vstack(tiles) * 255).astype(np.uint8))
    return 0


if __name__ == "__main__":
    sys.exit(main())
