"""Painting benchmark: time, stroke count, PSNR and SSIM against a curved-stroke baseline.

    .venv/bin/python -m bench.bench_painting [--quick] [--sheet docs/painting_contact_sheet.png]

Our painter (engine.painting with its defaults: moment grouping, gap covering, strokes for the
leftovers, colours from the pixels each stroke shows on, pruning below ``min_gain``) runs on
chelsea, coffee and astronaut at longest side 512 and 1024 with 12, 48 and 150 grey levels.
The baseline, written here for the benchmark only, is a compact painter in the manner of
Hertzmann (1998), "Painterly rendering with curved brush strokes of multiple sizes":
coarse-to-fine layers of brush radius R on a grid of spacing R, a stroke started where the
layer's reference (the source blurred by 0.5 R) differs most from the canvas, grown along the
normal of the image gradient in steps of R for at most 16 steps while it improves the canvas,
strokes shuffled within a layer. It runs at several brush sets so its stroke counts span ours.

PSNR rewards blur, so paintings are compared at matched stroke counts, and both are rendered
the same way for the metrics: opaque strokes, no texture effects, on the image's mean colour.
"""

from __future__ import annotations

import argparse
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
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from engine.painting import PaintConfig, Stroke, StrokeList, make_underpainting, paint, render

IMAGES = ("chelsea", "coffee", "astronaut")
LEVELS = (12, 48, 150)
SIDES = (512, 1024)
CLEAN = PaintConfig(alpha=1.0, colour_jitter=0.0, ridge=0.0, dry_brush=0.0, taper_off=0.5)
# Baseline brush sets (radii in px at longest side 512; scaled with the image).
BRUSH_SETS = ((16, 8, 4), (16, 8, 4, 2), (8, 4, 2), (8, 4, 2, 1), (32, 16, 8), (12, 6, 3))


def load(name: str, side: int) -> np.ndarray:
    img = getattr(skimage.data, name)()
    s = side / max(img.shape[:2])
    return cv2.resize(
        img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC
    )


def metrics(out: np.ndarray, img: np.ndarray) -> tuple[float, float]:
    psnr = peak_signal_noise_ratio(img, out, data_range=255)
    ssim = structural_similarity(img, out, channel_axis=2, data_range=255)
    return float(psnr), float(ssim)


def ground(img: np.ndarray) -> tuple[int, int, int]:
    m = img.reshape(-1, 3).mean(0).round().astype(int)
    return (int(m[0]), int(m[1]), int(m[2]))


def hertzmann(img: np.ndarray, radii: tuple[int, ...], threshold: float = 25.0, seed: int = 0):
    """The baseline painter; returns (StrokeList, rendered canvas)."""
    h, w = img.shape[:2]
    rng = np.random.default_rng(seed)
    bg = ground(img)
    canvas = np.empty_like(img)
    canvas[:] = bg
    src = img.astype(np.float64)
    strokes: list[Stroke] = []
    for radius in radii:
        ref = cv2.GaussianBlur(src, (0, 0), max(0.5 * radius, 0.5))
        lum = ref @ np.array([0.299, 0.587, 0.114])
        gx = cv2.Sobel(lum, cv2.CV_64F, 1, 0, ksize=3)
        gy = cv2.Sobel(lum, cv2.CV_64F, 0, 1, ksize=3)
        diff = np.linalg.norm(canvas.astype(np.float64) - ref, axis=2)
        layer: list[Stroke] = []
        grid = max(1, radius)
        for y0 in range(0, h, grid):
            for x0 in range(0, w, grid):
                cell = diff[y0 : y0 + grid, x0 : x0 + grid]
                if cell.mean() <= threshold:
                    continue
                k = int(np.argmax(cell))
                y, x = y0 + k // cell.shape[1], x0 + k % cell.shape[1]
                layer.append(_spline_stroke(x, y, radius, ref, canvas, gx, gy))
        order = rng.permutation(len(layer))
        layer = [layer[i] for i in order]
        strokes += layer
        canvas = render(StrokeList(w, h, bg, tuple(layer)), CLEAN, underpainting=canvas)
    return StrokeList(w, h, bg, tuple(strokes)), canvas


def _spline_stroke(x, y, radius, ref, canvas, gx, gy, min_len=4, max_len=16) -> Stroke:
    h, w = ref.shape[:2]
    colour = ref[y, x]
    pts = [(x + 0.5, y + 0.5)]
    last = (0.0, 0.0)
    fx, fy = float(x), float(y)
    for i in range(1, max_len):
        ix, iy = int(fx), int(fy)
        if i > min_len and (
            np.linalg.norm(ref[iy, ix] - canvas[iy, ix]) < np.linalg.norm(ref[iy, ix] - colour)
        ):
            break
        dx, dy = -gy[iy, ix], gx[iy, ix]
        n = np.hypot(dx, dy)
        if n * radius < 1e-3:
            break
        dx, dy = dx / n, dy / n
        if last[0] * dx + last[1] * dy < 0:
            dx, dy = -dx, -dy
        fx, fy = fx + radius * dx, fy + radius * dy
        if not (0 <= fx < w and 0 <= fy < h):
            break
        last = (dx, dy)
        pts.append((fx + 0.5, fy + 0.5))
    p = np.array(pts)
    if len(p) == 1:
        p = np.array([pts[0], (pts[0][0] + 0.01, pts[0][1])])
    return Stroke.make(p, np.full(len(p), 2.0 * radius), colour)


def run_ours(img: np.ndarray, levels: int):
    """Paint and render; times are (wall, CPU) seconds: on a shared, loaded machine the CPU
    time of this single-threaded work is what an idle machine's wall time would be."""
    cfg = PaintConfig(levels=levels)
    t0, c0 = time.perf_counter(), time.process_time()
    sl = paint(img, cfg)
    t1, c1 = time.perf_counter(), time.process_time()
    styled = render(sl, cfg, underpainting=make_underpainting(img, sl, cfg))
    t2, c2 = time.perf_counter(), time.process_time()
    clean = render(sl, CLEAN, underpainting=ground(img))
    return sl, (t1 - t0, c1 - c0), (t2 - t1, c2 - c1), clean, styled


_FIRST_PAINT = """
import time
c0, t0 = time.process_time(), time.perf_counter()
from bench.bench_painting import load
from engine.painting import PaintConfig, paint
img = load("chelsea", 1024)
c1, t1 = time.process_time(), time.perf_counter()
paint(img, PaintConfig(levels=12))
c2, t2 = time.process_time(), time.perf_counter()
paint(img, PaintConfig(levels=12))
c3, t3 = time.process_time(), time.perf_counter()
print(c2 - c1, t2 - t1, c3 - c2, t3 - t2, c1 - c0)
"""


def first_paint(cold: bool) -> tuple[float, ...]:
    """A fresh process painting chelsea at 1024 px, 12 levels, twice: (cpu, wall) of the first
    paint, then of the second, and the cpu of the imports. ``cold``: with an empty numba cache
    (the kernels compile, as on a machine's very first run); else the cache on disk is used."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        if cold:
            env["NUMBA_CACHE_DIR"] = tmp
        out = subprocess.run(
            [sys.executable, "-c", _FIRST_PAINT], env=env, capture_output=True, text=True,
            check=True, cwd=Path(__file__).resolve().parent.parent,
        )  # fmt: skip
    return tuple(float(v) for v in out.stdout.split())


# (module, function, stage label) wrapped by --stages; stages nest (the coverage pass runs its
# own distance transform, ridge set and thinning, counted in those rows too).
_STAGES = (
    ("engine.painting.segmentation", "segment_luminance", "segmentation (flood fill)"),
    ("engine.painting._axes_kernels", "pack", "packing segments"),
    ("engine.painting.segmentation", "fill_holes", "hole filling"),
    ("engine.painting.segmentation", "expand_shrink", "expand/shrink"),
    ("engine.painting.thinning", "distance_transform", "distance transform"),
    ("engine.painting.thinning", "ridge_set", "ridge set"),
    ("engine.painting.thinning", "thin", "thinning"),
    ("engine.painting.axes", "_cover_residuals", "coverage pass"),
    ("engine.painting.tokens", "trace_chains", "tracing chains"),
    ("engine.painting.axes", "_segment_box_colours", "colour sampling"),
    ("engine.painting.tokens", "make_tokens", "tokens (moments)"),
    ("engine.painting.grouping", "group_moments", "grouping"),
    ("engine.painting.pipeline", "build_flat", "splines + stroke building"),
    ("engine.painting.gaps", "cover_gaps", "gap covering"),
    ("engine.painting.pipeline", "_residual_labels", "leftover pieces (labelling)"),
    ("engine.painting.economy", "layers", "stamping (which stroke shows)"),
    ("engine.painting.economy", "refine", "recolouring + pruning"),
    ("engine.painting.grouping", "_attach_orphans", "  of grouping: orphan attachment"),
)


def stages(name: str, levels: int, side: int = 1024) -> None:
    """Print the CPU time of each pipeline stage of one painting (each function wrapped where
    the pipeline looks it up), after a small warm-up painting."""
    import importlib

    acc: dict[str, float] = {}

    def wrap(mod, fn, label):
        def timed(*a, **k):
            c = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                acc[label] = acc.get(label, 0.0) + time.process_time() - c

        return timed

    mods = [importlib.import_module(m) for m in {m for m, _, _ in _STAGES}] + [
        importlib.import_module(f"engine.painting.{m}")
        for m in ("pipeline", "axes", "build", "gaps", "economy", "grouping")
    ]
    for m, f, label in _STAGES:
        orig = getattr(importlib.import_module(m), f)
        timed = wrap(m, orig, label)
        for mod in mods:  # wherever the pipeline looks the function up
            if getattr(mod, f, None) is orig:
                setattr(mod, f, timed)
    img, cfg = load(name, side), PaintConfig(levels=levels)
    paint(load(name, 128), cfg)
    acc.clear()
    c0, t0 = time.process_time(), time.perf_counter()
    sl = paint(img, cfg)
    c1, t1 = time.process_time(), time.perf_counter()
    render(sl, cfg, underpainting=make_underpainting(img, sl, cfg))
    c2, t2 = time.process_time(), time.perf_counter()
    print(f"{name} {side} px, {levels} levels: {len(sl)} strokes; paint cpu {c1 - c0:.2f} s "
          f"(wall {t1 - t0:.2f}), render cpu {c2 - c1:.2f} s (wall {t2 - t1:.2f})")  # fmt: skip
    for _m, _f, label in _STAGES:
        if label in acc:
            print(f"  {label:30s} {acc[label]:.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="512 only, chelsea only")
    ap.add_argument("--images", nargs="+", choices=IMAGES, help="images to run (default all)")
    ap.add_argument("--sides", nargs="+", type=int, help="longest sides (default 512 1024)")
    ap.add_argument("--no-baseline", action="store_true", help="time our painter only")
    ap.add_argument("--no-jit", action="store_true", help="skip the fresh-process JIT timings")
    ap.add_argument("--levels", nargs="+", type=int, help="grey levels (default 12 48 150)")
    ap.add_argument("--sheet", default="docs/painting_contact_sheet.png", help="contact sheet")
    ap.add_argument("--stages", nargs=2, metavar=("IMAGE", "LEVELS"), help="per-stage cpu times")
    args = ap.parse_args(argv)
    if args.stages:
        stages(args.stages[0], int(args.stages[1]), (args.sides or [1024])[0])
        return 0
    images = IMAGES[:1] if args.quick else tuple(args.images or IMAGES)
    sides = SIDES[:1] if args.quick else tuple(args.sides or SIDES)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    print(f"python {sys.version.split()[0]}; render metrics: opaque clean strokes on mean colour\n")
    rows, base_rows, tiles = [], [], {}
    for name in images:
        for side in sides:
            img = load(name, side)
            for levels in args.levels or LEVELS:
                sl, t_paint, t_render, clean, styled = run_ours(img, levels)
                psnr, ssim = metrics(clean, img)
                rows.append((name, side, levels, len(sl), t_paint, t_render, psnr, ssim))
                print(
                    f"ours      {name:9s} {side:4d} levels {levels:3d}: {len(sl):6d} strokes "
                    f"paint {t_paint[0]:5.2f} s (cpu {t_paint[1]:5.2f}) render "
                    f"{t_render[0]:5.2f} s (cpu {t_render[1]:5.2f})  "
                    f"PSNR {psnr:5.2f} SSIM {ssim:.3f}", flush=True,
                )  # fmt: skip
                if side == 512 and name in ("chelsea", "coffee"):
                    tiles[(name, f"ours {levels} lv, {len(sl)} strokes")] = clean
                    if levels == 48:
                        tiles[(name, f"ours {levels} lv styled (blur under)")] = styled
            for radii in [] if args.no_baseline else BRUSH_SETS:
                scaled = tuple(max(1, round(r * side / 512)) for r in radii)
                t0 = time.perf_counter()
                sl, canvas = hertzmann(img, scaled)
                dt = time.perf_counter() - t0
                psnr, ssim = metrics(canvas, img)
                base_rows.append((name, side, scaled, len(sl), dt, psnr, ssim))
                print(
                    f"baseline  {name:9s} {side:4d} R={scaled}: {len(sl):6d} strokes "
                    f"{dt:5.2f} s  PSNR {psnr:5.2f} SSIM {ssim:.3f}", flush=True,
                )  # fmt: skip
                if side == 512 and name in ("chelsea", "coffee"):
                    tiles[(name, f"baseline R={scaled}, {len(sl)} strokes", len(sl))] = canvas
    if args.no_baseline:
        base_rows = []
    print("\n## matched stroke counts (baseline run with the nearest count)\n")
    print("| image | side | levels | ours strokes | ours PSNR | ours SSIM | baseline R | "
          "baseline strokes | baseline PSNR | baseline SSIM |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, side, levels, n, _tp, _tr, psnr, ssim in rows:
        cands = [b for b in base_rows if b[0] == name and b[1] == side]
        if not cands:
            continue
        b = min(cands, key=lambda b: abs(np.log(b[3] / n)))
        print(f"| {name} | {side} | {levels} | {n} | {psnr:.2f} | {ssim:.3f} | {b[2]} | {b[3]} | "
              f"{b[5]:.2f} | {b[6]:.3f} |")  # fmt: skip
    print("\n## baseline's best PSNR vs ours with at most a quarter of its strokes\n")
    print("| image | side | baseline best PSNR (strokes) | ours best PSNR with <= 1/4 strokes |")
    print("|---|---|---|---|")
    for name in images:
        for side in sides:
            cands = [b for b in base_rows if b[0] == name and b[1] == side]
            if not cands:
                continue
            best = max(cands, key=lambda b: b[5])
            mine = [r for r in rows if r[0] == name and r[1] == side and r[3] <= best[3] / 4]
            ours = max(mine, key=lambda r: r[6]) if mine else None
            o = f"{ours[6]:.2f} ({ours[3]} strokes, {ours[2]} lv)" if ours else "none that few"
            print(f"| {name} | {side} | {best[5]:.2f} ({best[3]}) | {o} |")
    print("\n## time per painting at 1024 (target <= 3 s)\n")
    print("| image | levels | strokes | paint wall (cpu) s | render wall (cpu) s | total cpu s |")
    print("|---|---|---|---|---|---|")
    for name, side, levels, n, tp, tr, _p, _s in rows:
        if side == 1024:
            print(f"| {name} | {levels} | {n} | {tp[0]:.2f} ({tp[1]:.2f}) | {tr[0]:.2f} "
                  f"({tr[1]:.2f}) | {tp[1] + tr[1]:.2f} |")  # fmt: skip
    if 1024 in sides and not args.no_jit:
        print("\n## numba kernels: first paint in a fresh process (chelsea 1024, 12 levels)\n")
        for cold in (True, False):
            c1, w1, c2, w2, imp = first_paint(cold)
            what = "empty cache (kernels compile)" if cold else "cache on disk (kernels load)"
            print(f"{what}: first paint cpu {c1:.2f} s (wall {w1:.2f}), second paint cpu "
                  f"{c2:.2f} s (wall {w2:.2f}); imports cpu {imp:.2f} s")  # fmt: skip
    if tiles and args.sheet:
        _contact_sheet(tiles, rows, Path(args.sheet))
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")
    return 0


def _contact_sheet(tiles: dict, rows, path: Path, tile: int = 256) -> None:
    """Per image: the source; ours at 12/48/150 levels and the baseline run nearest to our 48
    levels' stroke count, all rendered alike (opaque, no effects, on the mean colour); then ours
    at 48 levels as the CLI renders it (effects, over the blurred source)."""
    sheet_rows = []
    for name in ("chelsea", "coffee"):
        src = load(name, 512)
        ours = [(k[1], v) for k, v in tiles.items() if k[0] == name and k[1].startswith("ours")]
        styled = [kv for kv in ours if "styled" in kv[0]]
        ours = [kv for kv in ours if "styled" not in kv[0]]
        n48 = next((r[3] for r in rows if r[0] == name and r[1] == 512 and r[2] == 48), None)
        if n48 is None:
            continue
        base = [(k, v) for k, v in tiles.items() if k[0] == name and k[1].startswith("base")]
        if not ours or not base:
            continue
        bk, bv = min(base, key=lambda kv: abs(np.log(kv[0][2] / n48)))
        cells = [("source", src), *ours, (bk[1], bv), *styled]
        row = []
        for label, im in cells:
            s = tile / max(im.shape[:2])
            small = Image.fromarray(cv2.resize(im, None, fx=s, fy=s, interpolation=cv2.INTER_AREA))
            canvas = Image.new("RGB", (tile, small.height + 16), "white")
            canvas.paste(small, (0, 16))
            ImageDraw.Draw(canvas).text((2, 2), label, fill="black")
            row.append(canvas)
        sheet_rows.append(row)
    if not sheet_rows:
        return
    width = max(sum(c.width for c in r) for r in sheet_rows)
    height = sum(max(c.height for c in r) for r in sheet_rows)
    sheet = Image.new("RGB", (width, height), "white")
    y = 0
    for r in sheet_rows:
        x = 0
        for c in r:
            sheet.paste(c, (x, y))
            x += c.width
        y += max(c.height for c in r)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path, optimize=True)
    print(f"\ncontact sheet: {path} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    raise SystemExit(main())
