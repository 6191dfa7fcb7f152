"""Benchmark of the hard copy: what the machine puts on paper against the photo.

Run: ``.venv/bin/python -m bench.bench_hardcopy [--images coffee,chelsea] [--profiles brush-z]
[--no-references]``

For skimage coffee, chelsea, astronaut and the 20 images of ``../shared/data/bsds500-val``
(skipped with a note when missing), and for brush-z (its 7 wells) and pen-z (one 0.5 mm black
pen): the image is drawn for the tool (``devices.hardcopy.tool_copy``, as ``brushgraph plot
IMAGE`` does: drawn again on a smaller budget when its first plan is over 60 min), planned,
emitted as G-code and rendered as plotted at 4 px/mm (``devices.preview``), and compared with
the photo resized to the same canvas size, both blurred by a Gaussian of sigma = 1 mm (the copy seen
from about a metre): SSIM and PSNR in colour for brushes, of luminance for pens. The same G-code
is also drawn by an independent plain renderer (``bench.hardcopy_plain``, PIL polygons and
discs, reading the G-code text) and scored, so the preview cannot flatter itself.

References in the same run: ``painting`` (today's mapping: the on-screen painting plotted with
each stroke in its nearest well / the pen), ``nearest`` (every pixel in its nearest well colour),
``dither`` (Floyd-Steinberg to the wells and the paper, PIL), ``hatched`` (PyPI ``hatched``
0.2.0 at 0.8 mm pitch, run in its own venv, ``$HATCHED_PYTHON`` or /tmp/hatched-venv, through
a subprocess, with ``bench.hatch_eval``'s shims where it raises: note "shimmed"; skipped with a
note when absent), for pens also ``hatch at hatched's m`` (our hatching held to hatched's drawn
length, ``tool_copy(max_length_mm=)``) and ``hatched P mm`` (hatched at the coarsest finer
pitch that draws at least as much as our hatching), ``paper`` (blank paper). Columns: drawn length
and pen-up travel (m), estimated plot time (min), planning time (s: drawing + plan + G-code,
wall clock and CPU of this process; on a loaded machine the CPU time is the fairer one),
``rows`` / ``photo_rows``: the tool drawing's row contrast and the photo's own
(``bench.row_contrast``: fine vertical detail seen from about half a metre, grey levels).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data
from PIL import Image
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from bench.hardcopy_plain import render_gcode
from bench.hatch_eval import HATCHED_PYTHON, finer_hatched, hatched_strokes
from bench.row_contrast import row_contrast
from devices.geometry import fit_placement
from devices.hardcopy import hard_copy, tool_copy
from devices.profiles import load_profile
from devices.strokes import StrokeList
from engine.hardcopy.tone import drawn_length_mm
from engine.image import load_image, resize_to_max_side

PX_PER_MM = 4.0
SIGMA_MM = 1.0
BSDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-val" / "images"
HATCHED_PITCH_MM = 0.8
AT_HATCHED = "hatch at hatched's m"  # our hatching held to hatched's drawn length
LUMA = np.array([0.2125, 0.7154, 0.0721])


def images(names: list[str] | None) -> dict[str, np.ndarray]:
    out = {}
    for name in ("coffee", "chelsea", "astronaut"):
        out[name] = resize_to_max_side(getattr(skimage.data, name)(), 1024)
    if BSDS.is_dir():
        for p in sorted(BSDS.glob("*.jpg")):
            out[p.stem] = load_image(p)
    else:
        print(f"note: {BSDS} is missing: the BSDS500 images are skipped", file=sys.stderr)
    if names:
        missing = [n for n in names if n not in out]
        if missing:
            print(f"note: no image named {', '.join(missing)}", file=sys.stderr)
        out = {n: out[n] for n in names if n in out}
    return out


def seen(img: np.ndarray, luminance: bool) -> np.ndarray:
    """The picture seen from a metre: float, blurred sigma = 1 mm (luminance if asked)."""
    f = img.astype(np.float64)
    if luminance:
        f = f @ LUMA
    s = SIGMA_MM * PX_PER_MM
    return cv2.GaussianBlur(f, (0, 0), s)


def score(copy: np.ndarray, photo_seen: np.ndarray, luminance: bool) -> tuple[float, float]:
    c = seen(copy, luminance)
    kw = {} if luminance else {"channel_axis": 2}
    ssim = structural_similarity(photo_seen, c, data_range=255.0, **kw)
    return float(ssim), float(peak_signal_noise_ratio(photo_seen, c, data_range=255.0))


def photo_at(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    interp = cv2.INTER_AREA if size[0] < img.shape[1] else cv2.INTER_CUBIC
    return cv2.resize(img, size, interpolation=interp)


def plotted(strokes: StrokeList, profile) -> dict:
    """Plan, emit, preview and plain-render ``strokes``; figures of the plan."""
    t = time.perf_counter()
    copy = hard_copy(strokes, profile)
    return figures(copy, time.perf_counter() - t)


def figures(copy, plan_s: float) -> dict:
    """The preview, the plain rendering and the plan's figures of a hard copy."""
    st = copy.plan.stats
    return {
        "preview": copy.preview(PX_PER_MM),
        "plain": render_gcode(copy.program.lines, copy.plan.profile, copy.plan.placement),
        "drawn_m": st["drawn_mm"] / 1000,
        "travel_m": st["travel_mm"] / 1000,
        "reloads": st["reloads"],
        "minutes": copy.seconds / 60,
        "plan_s": plan_s,
        "lines": len(copy.program.lines),
    }


def nearest_well(img: np.ndarray, wells: np.ndarray) -> np.ndarray:
    d = ((img[:, :, None, :].astype(np.float64) - wells[None, None]) ** 2).sum(axis=3)
    return wells[np.argmin(d, axis=2)].astype(np.uint8)


def dither(img: np.ndarray, palette: np.ndarray) -> np.ndarray:
    pal = Image.new("P", (1, 1))
    flat = palette.astype(np.uint8).ravel().tolist()
    pal.putpalette(flat + flat[:3] * (256 - len(palette)))
    q = Image.fromarray(img).quantize(palette=pal, dither=Image.Dither.FLOYDSTEINBERG)
    return np.asarray(q.convert("RGB"))


def accepted(copy) -> str:
    """ "ok" when the simulated GRBL board runs the whole program without an error, else why."""
    from bench.bench_devices import cosimulate
    from brushgraph.commands.plot_simulate import simulator_for
    from devices.run import PlotRun

    sim = simulator_for(copy.plan.profile)
    run = PlotRun(copy.plan, copy.program)
    cosimulate(run, sim)
    if run.result.status != "finished" or sim.errors or sim.dropped_bytes:
        return f"{run.result.status}: {sim.errors[:3]}"
    return "ok"


def run_image(
    name: str,
    img: np.ndarray,
    profile,
    references: bool,
    simulate: bool = False,
    previews: Path | None = None,
) -> list[dict]:
    brush = profile.kind == "brush"
    lum = not brush
    h, w = img.shape[:2]
    placement = fit_placement(w, h, profile)
    k = placement.scale * PX_PER_MM
    size = (max(1, round(w * k)), max(1, round(h * k)))
    photo = photo_at(img, size)
    target = seen(photo, lum)
    rows = []

    def add(method: str, plotted_fig: dict | None, picture: np.ndarray | None = None):
        row = {"image": name, "profile": profile.name, "method": method}
        if plotted_fig is not None:
            row["ssim"], row["psnr"] = score(plotted_fig["preview"], target, lum)
            row["plain_ssim"], row["plain_psnr"] = score(plotted_fig["plain"], target, lum)
            for key in ("drawn_m", "travel_m", "reloads", "minutes", "plan_s", "plan_cpu_s"):
                if key in plotted_fig:
                    row[key] = plotted_fig[key]
        else:
            row["ssim"], row["psnr"] = score(picture, target, lum)
        rows.append(row)
        return row

    t, cpu = time.perf_counter(), time.process_time()
    copy = tool_copy(img, profile)
    fig = figures(copy, time.perf_counter() - t)
    fig["plan_cpu_s"] = time.process_time() - cpu
    row = add("palette" if brush else "hatch", fig)
    # how strongly the rows show from half a metre, and the photo's own fine vertical detail
    row["rows"] = row_contrast(fig["preview"], PX_PER_MM)
    row["photo_rows"] = row_contrast(photo, PX_PER_MM)
    if previews is not None:  # the tool drawing as plotted, and the photo at the same size
        previews.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(previews / f"{name}_{profile.name}.png"), fig["preview"][:, :, ::-1])
        cv2.imwrite(str(previews / f"{name}_photo.png"), photo[:, :, ::-1])
    if simulate:
        row["grbl"] = accepted(copy)
    if not references:
        return rows
    from engine.painting import PaintConfig, paint

    add("painting", plotted(paint(img, PaintConfig()), profile))
    if brush:
        wells = np.array([wl.colour for wl in profile.wells], np.float64)
        add("nearest", None, nearest_well(photo, wells))
        add("dither", None, dither(photo, np.vstack([wells, [profile.paper]])))
    else:
        pen_mm = profile.pens[0].width
        hs, shimmed = hatched_strokes(img, placement.scale, HATCHED_PITCH_MM, pen_mm)
        if hs is None and not Path(HATCHED_PYTHON).exists():
            print("note: hatched is not installed (see the module docstring)", file=sys.stderr)
        elif hs is None:
            print(f"note: hatched drew nothing on {name}", file=sys.stderr)
        else:
            add("hatched", plotted(hs, profile))["note"] = "shimmed" if shimmed else ""
            budget = drawn_length_mm(hs, placement.scale)
            t = time.perf_counter()
            at = tool_copy(img, profile, max_length_mm=budget)
            add(AT_HATCHED, figures(at, time.perf_counter() - t))
            finer = finer_hatched(img, placement.scale, fig["drawn_m"] * 1000, pen_mm)
            if finer is not None:
                pitch, fs, shimmed = finer
                add(f"hatched {pitch:g} mm", plotted(fs, profile))["note"] = (
                    "shimmed" if shimmed else ""
                )
    add("paper", None, np.full_like(photo, 255))
    return rows


COLUMNS = [
    ("image", "{}"),
    ("profile", "{}"),
    ("method", "{}"),
    ("ssim", "{:.3f}"),
    ("psnr", "{:.1f}"),
    ("plain_ssim", "{:.3f}"),
    ("plain_psnr", "{:.1f}"),
    ("drawn_m", "{:.1f}"),
    ("travel_m", "{:.1f}"),
    ("reloads", "{}"),
    ("minutes", "{:.1f}"),
    ("plan_s", "{:.1f}"),
    ("plan_cpu_s", "{:.1f}"),
    ("rows", "{:.1f}"),
    ("photo_rows", "{:.1f}"),
    ("grbl", "{}"),
    ("note", "{}"),
]


def table(rows: list[dict]) -> str:
    head = "| " + " | ".join(c for c, _ in COLUMNS) + " |"
    out = [head, "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = [f.format(r[c]) if c in r else "" for c, f in COLUMNS]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def summary(rows: list[dict]) -> str:
    out = []
    for prof, method, ssim_t, psnr_t in (
        ("brush-z", "palette", 0.85, 22),
        ("pen-z", "hatch", 0.75, 16),
    ):
        mine = [r for r in rows if r["profile"] == prof and r["method"] == method]
        if not mine:
            continue
        ok = [r for r in mine if r["ssim"] >= ssim_t and r["psnr"] >= psnr_t and r["minutes"] <= 60]
        worst = min(mine, key=lambda r: r["ssim"])
        out.append(
            f"{prof} {method}: {len(ok)}/{len(mine)} images meet SSIM >= {ssim_t}, PSNR >= "
            f"{psnr_t} dB, <= 60 min; median SSIM {np.median([r['ssim'] for r in mine]):.3f}, "
            f"PSNR {np.median([r['psnr'] for r in mine]):.1f} dB, worst {worst['image']} "
            f"{worst['ssim']:.3f}; plan <= {max(r['plan_s'] for r in mine):.1f} s wall, "
            f"<= {max(r.get('plan_cpu_s', 0) for r in mine):.1f} s CPU, "
            f"<= {max(r['minutes'] for r in mine):.0f} min"
        )
        if prof == "pen-z":
            out += pen_comparisons([r for r in rows if r["profile"] == prof])
    return "\n".join(out)


def ahead(ours: dict, theirs: dict) -> bool:
    """Ours beats theirs on SSIM and PSNR by the preview and the plain renderer, at no more
    drawn length."""
    return ours["drawn_m"] <= theirs["drawn_m"] and all(
        ours[k] > theirs[k] for k in ("ssim", "psnr", "plain_ssim", "plain_psnr")
    )


def pen_comparisons(rows: list[dict]) -> list[str]:
    """Against ``hatched`` at equal or more drawn length than ours: our hatching held to
    hatched's 0.8 mm length, and our default against hatched at a finer pitch."""
    by = {}
    for r in rows:
        by.setdefault(r["image"], {})[r["method"]] = r
    fine = {
        i: next((r for m, r in d.items() if m.startswith("hatched ")), None) for i, d in by.items()
    }
    at = [(d[AT_HATCHED], d["hatched"]) for d in by.values() if AT_HATCHED in d]
    more = [(by[i]["hatch"], f) for i, f in fine.items() if f is not None and "hatch" in by[i]]
    return [
        f"pen-z hatch held to hatched's drawn length ahead of it on both scores, both renderers: "
        f"{sum(ahead(a, b) for a, b in at)}/{len(at)}",
        f"pen-z hatch ahead of hatched at a finer pitch drawing at least as much: "
        f"{sum(ahead(a, b) for a, b in more)}/{len(more)}",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", help="comma-separated names (coffee, chelsea, astronaut, BSDS ids)")
    ap.add_argument("--profiles", default="brush-z,pen-z", help="comma-separated profile names")
    ap.add_argument("--no-references", action="store_true", help="only the drawing for the tool")
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument(
        "--simulate",
        action="store_true",
        help="also stream each tool drawing's G-code to the simulated GRBL board (slow)",
    )
    ap.add_argument(
        "--previews",
        type=Path,
        help="write each tool drawing's as-plotted preview (NAME_PROFILE.png, 4 px/mm) and the "
        "photo at its size (NAME_photo.png) to this directory",
    )
    args = ap.parse_args()
    imgs = images(args.images.split(",") if args.images else None)
    profiles = [load_profile(p) for p in args.profiles.split(",")]
    rows = []
    for name, img in imgs.items():
        for prof in profiles:
            t = time.perf_counter()
            new = run_image(name, img, prof, not args.no_references, args.simulate, args.previews)
            rows += new
            print(
                f"{name} {prof.name}: {new[0]['method']} SSIM {new[0]['ssim']:.3f} PSNR "
                f"{new[0]['psnr']:.1f} ({time.perf_counter() - t:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    print(table(rows))
    print()
    print(summary(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
