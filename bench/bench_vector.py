"""Vector drawing against vtracer, the same rasterizer for both (issue 24).

On skimage coffee, chelsea, astronaut and rocket and the 20 images of
``../shared/data/bsds500-val`` (when present), each at its own size: brushgraph's SVG at each
λ (every region of the cut, with gradient fills) and each preset, and vtracer's (defaults,
colour), both rendered by resvg (anti-aliased, on white, at the photo's size) and scored
against the photo: paths (filled regions; for the outline and lineart drawings their stroked
lines; "el", every path element, the seam layer's stroked ones included), bytes, PSNR (dB,
RGB) and SSIM (colour, skimage, channel axis); also at the finest λ whose cut has at most half
of vtracer's paths (``½ vtracer``), and the default preset's drawing with the leaves merged
by fit to half of vtracer's paths, texture blobs included (the detail level, ``--detail``;
``detail ½ vt``); and what the web editor downloads from its Detail slider (``slider d``): the
document at the λ the slider sends at position d (:func:`events.live.detail.scale_lambdas`)
exported with the default preset by the export route's own function
(:func:`events.live.exports.svg`: the leaves merged by fit to the position's level), at
positions :data:`SLIDER_POSITIONS` and at the finest step whose drawing may have at most half
of vtracer's paths (``slider ½ vt``). Then the issue's targets, per image:

- "slider": some λ has SSIM ≥ vtracer's with at most half of vtracer's paths;
- "detail": the same for the detail level's drawing at half of vtracer's paths;
- "export": the same for the slider's download (some position of the slider);
- "default": the default preset has PSNR ≥ vtracer's with at most a quarter of its paths.

    .venv/bin/python -m bench.bench_vector [--images coffee,rocket,101085] [--bsds N]
        [--lambdas 0,0.05,0.1,0.3,0.5] [--presets photo,poster] [--no-vtracer] [--json OUT]
    .venv/bin/python -m bench.bench_vector --seams --images coffee,chelsea,astronaut,rocket

Times: prepare and SVG export (wall, after one warm-up export) of each image.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import time
from pathlib import Path

import numpy as np
import skimage.data
from PIL import Image
from skimage.metrics import structural_similarity

from bench.svg_raster import psnr, rasterize, seam_error
from engine.core import (
    PrepareParams,
    apply_event,
    initial_state,
    prepare,
    render_svg,
    state_faces,
)
from engine.presets import DEFAULT_PRESET, PRESETS, regions_lambda, svg_options
from engine.regions import region_colours, region_label_image
from events.live import exports
from events.live.detail import SLIDER_STEPS, detail_scale

SKIMAGE = ("coffee", "chelsea", "astronaut", "rocket")
BSDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-val" / "images"
LAMBDAS = (0.0, 0.05, 0.1, 0.3, 0.5)
# Detail slider positions (1 the fine end, every leaf) whose download is scored
SLIDER_POSITIONS = (1.0, 0.9, 0.8, 0.7)


def load(name: str) -> np.ndarray:
    """(H, W, 3) uint8: a skimage.data picture by name, else a BSDS500 image by id."""
    if name in SKIMAGE:
        img = getattr(skimage.data, name)()
    else:
        img = np.asarray(Image.open(BSDS / f"{name}.jpg").convert("RGB"))
    return np.ascontiguousarray(img[:, :, :3])


def score(svg: str, photo: np.ndarray) -> dict:
    h, w = photo.shape[:2]
    got = rasterize(svg, w, h, crisp=False)
    fills = len(re.findall(r'<path[^>]* fill="(?:#|url)', svg))
    return {
        "paths": fills or svg.count("<path"),  # filled regions, else the stroked lines
        "elements": svg.count("<path"),
        "bytes": len(svg.encode()),
        "psnr": round(psnr(got, photo), 2),
        "ssim": round(float(structural_similarity(got, photo, channel_axis=2, data_range=255)), 4),
    }


def run_vtracer(photo: np.ndarray) -> str:
    import vtracer

    buf = io.BytesIO()
    Image.fromarray(photo).save(buf, format="PNG")
    return vtracer.convert_raw_image_to_svg(buf.getvalue(), img_format="png")


def bench_image(name: str, lambdas, presets, with_vtracer: bool, edges: str = "builtin") -> dict:
    photo = load(name)
    t0 = time.perf_counter()
    base = prepare(photo, PrepareParams(max_side=max(photo.shape[:2]), edges=edges))
    row = {"image": name, "size": list(photo.shape[:2]), "prepare_s": time.perf_counter() - t0}
    state0 = initial_state(base)

    def draw(lam: float, **options) -> tuple[str, float]:
        state, _, _ = apply_event(base, state0, "threshold.set", {"lambda": lam})
        render_svg(base, state, **options)
        t = time.perf_counter()
        svg = render_svg(base, state, **options)
        return svg, time.perf_counter() - t

    row["lambdas"] = {}
    for lam in lambdas:
        svg, dt = draw(lam, gradients=True)
        row["lambdas"][str(lam)] = {**score(svg, photo), "svg_s": round(dt, 4)}
    row["presets"] = {}
    for p in presets:
        svg, dt = draw(PRESETS[p].lam, **svg_options(PRESETS[p]))
        row["presets"][p] = {**score(svg, photo), "svg_s": round(dt, 4)}
    if with_vtracer:
        t = time.perf_counter()
        svg = run_vtracer(photo)
        row["vtracer"] = {**score(svg, photo), "svg_s": round(time.perf_counter() - t, 3)}
        # the slider's finest λ within half of vtracer's paths
        h = base.hierarchy
        lam = regions_lambda(h.n_leaves, h.altitudes[h.n_leaves :], row["vtracer"]["paths"] // 2)
        svg, dt = draw(lam, gradients=True)
        row["lambdas"][f"{lam:.4f} (½ vtracer)"] = {**score(svg, photo), "svg_s": round(dt, 4)}
        # the detail level with half of vtracer's paths, as --detail draws it: the default
        # preset's options with the leaves merged by fit to that share (and texture blobs)
        keep = min(1.0, (row["vtracer"]["paths"] // 2) / base.n_leaves)
        svg, dt = draw(0.0, **{**svg_options(PRESETS[DEFAULT_PRESET]), "keep": keep})
        row["detail"] = {**score(svg, photo), "svg_s": round(dt, 4), "keep": round(keep, 4)}
    # the web editor's download: the document at the λ the slider sends, as the route draws it
    row["slider"] = {}
    table = detail_scale(base)
    steps = [round(d * SLIDER_STEPS) for d in SLIDER_POSITIONS]
    if with_vtracer:  # the finest step whose drawing may have at most half vtracer's paths
        allowed = [i for i, p in enumerate(table["paths"]) if p <= row["vtracer"]["paths"] // 2]
        steps.append(max(allowed))
    for i in steps:
        lam = table["lambda"][i]
        state, _, _ = apply_event(base, state0, "threshold.set", {"lambda": lam})
        exports.svg(base, state, DEFAULT_PRESET)
        t = time.perf_counter()
        svg = exports.svg(base, state, DEFAULT_PRESET)
        dt = time.perf_counter() - t
        row["slider"][f"{i / SLIDER_STEPS:g}"] = {
            **score(svg, photo),
            "svg_s": round(dt, 4),
            "lambda": lam,
            "budget": table["paths"][i],
        }
    return row


def seams(name: str, lam: float = 0.1) -> dict:
    """Mean seam error (RGB levels, :func:`bench.svg_raster.seam_error`) of the flat drawing at
    ``lam``, with the seam layer and with the bare fills, rendered anti-aliased at 1x and 3x."""
    photo = load(name)
    h, w = photo.shape[:2]
    base = prepare(photo, PrepareParams(max_side=max(h, w)))
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    f = state_faces(base, state)
    colours = region_colours(base.leaf_sum, base.leaf_count, f)
    labels = region_label_image(base.hierarchy.labels, f)
    svg = render_svg(base, state)
    bare = re.sub(r'<g fill="none".*?</g>\n', "", svg, flags=re.S)
    out = {"image": name, "regions": f.n_regions}
    for zoom in (1, 3):
        big = np.repeat(np.repeat(labels, zoom, 0), zoom, 1)
        for key, text in (("layer", svg), ("bare", bare)):
            got = rasterize(text, w * zoom, h * zoom, crisp=False)
            out[f"{key} {zoom}x"] = round(seam_error(got, big, colours), 3)
    return out


def targets(row: dict) -> dict:
    vt = row.get("vtracer")
    if vt is None:
        return {}
    slider = any(
        r["ssim"] >= vt["ssim"] and r["paths"] <= vt["paths"] / 2 for r in row["lambdas"].values()
    )
    d = row["presets"].get(DEFAULT_PRESET)
    default = d is not None and d["psnr"] >= vt["psnr"] and d["paths"] <= vt["paths"] / 4
    m = row["detail"]
    detail = m["ssim"] >= vt["ssim"] and m["paths"] <= vt["paths"] / 2
    export = any(
        r["ssim"] >= vt["ssim"] and r["paths"] <= vt["paths"] / 2 for r in row["slider"].values()
    )
    return {
        "slider": bool(slider),
        "detail": bool(detail),
        "export": bool(export),
        "default": bool(default),
    }


def _line(label: str, r: dict) -> str:
    return (
        f"  {label:<14} {r['paths']:>6} paths {r['elements']:>6} el {r['bytes'] / 1e3:>8.1f} kB "
        f"{r['psnr']:>6.2f} dB SSIM {r['ssim']:.3f}  {r['svg_s'] * 1e3:>6.0f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", help="comma-separated skimage names or BSDS500 ids")
    ap.add_argument("--bsds", type=int, default=20, help="how many BSDS500 images (default 20)")
    ap.add_argument("--lambdas", default=",".join(str(v) for v in LAMBDAS))
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--no-vtracer", action="store_true")
    ap.add_argument("--json", metavar="OUT", help="write every figure as JSON")
    ap.add_argument(
        "--seams", action="store_true", help="only the seam error, with and without the layer"
    )
    ap.add_argument(
        "--edges", choices=("builtin", "learned"), default="builtin", help="the edge detector"
    )
    args = ap.parse_args(argv)
    if args.images:
        names = args.images.split(",")
    else:
        bsds = sorted(p.stem for p in BSDS.glob("*.jpg"))[: args.bsds] if BSDS.is_dir() else []
        names = [*SKIMAGE, *bsds]
    if args.seams:
        for name in names:
            print(seams(name))
        return 0
    lambdas = [float(v) for v in args.lambdas.split(",") if v]
    presets = [p for p in args.presets.split(",") if p]
    rows = []
    for name in names:
        row = bench_image(name, lambdas, presets, not args.no_vtracer, args.edges)
        row["targets"] = targets(row)
        rows.append(row)
        h, w = row["size"]
        print(f"{name} {w}x{h}: prepare {row['prepare_s']:.2f} s  targets {row['targets']}")
        for lam, r in row["lambdas"].items():
            print(_line(f"λ {lam}", r))
        for p, r in row["presets"].items():
            print(_line(f"preset {p}", r))
        for d, r in row.get("slider", {}).items():
            print(_line(f"slider {d} λ{r['lambda']:.3f}", r) + f"  ≤{r['budget']}")
        if "vtracer" in row:
            print(_line("detail ½ vt", row["detail"]))
            print(_line("vtracer", row["vtracer"]))
    if rows and "vtracer" in rows[0]:
        n = len(rows)
        slider = sum(r["targets"]["slider"] for r in rows)
        default = sum(r["targets"]["default"] for r in rows)
        detail = sum(r["targets"]["detail"] for r in rows)
        print(f"\nslider target (some λ: SSIM ≥ vtracer, ≤ ½ its paths): {slider}/{n} images")
        print(f"the same by detail level (leaves merged by fit to ½ its paths): {detail}/{n}")
        export = sum(r["targets"]["export"] for r in rows)
        print(f"the same by the slider's download ({DEFAULT_PRESET} at its level): {export}/{n}")
        print(f"default preset target ({DEFAULT_PRESET}: PSNR ≥ vtracer, ≤ ¼ paths): {default}/{n}")
        best = [max(v["ssim"] for v in r["lambdas"].values()) for r in rows]
        vts = [r["vtracer"]["ssim"] for r in rows]
        print(f"best SSIM over λ {min(best):.3f}-{max(best):.3f}", end="; ")
        print(f"vtracer {min(vts):.3f}-{max(vts):.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
