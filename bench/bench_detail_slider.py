"""The web editor's Detail slider: does each equal step change the drawing by a similar amount?

For skimage coffee, chelsea, astronaut and rocket at the hub's working size, the slider at
equal steps of its position p in [0, 1] (right: more detail), mapped two ways:

- "even": the slider's table (:func:`events.live.detail.detail_scale`, the λ whose cut has
  about ``n_leaves ** p`` regions), what the web editor sends;
- "raw λ": λ = 1 - p, equal steps of λ itself (what the slider did before).

At each position the document's State after ``threshold.set`` gives its regions and its flat
drawing (each region its mean colour), scored against the photo by PSNR, and the filled paths
of the photo SVG the editor downloads there (:func:`events.live.exports.svg`). Per step: the factor
the regions change by, ln(r[i+1] / r[i]), and the PSNR change. "region spread" is the largest
step over the smallest (inf when one step changes nothing): 1 is perfectly even.

    .venv/bin/python -m bench.bench_detail_slider [--images coffee,rocket] [--side 512]
        [--steps 10]
    .venv/bin/python -m bench.bench_detail_slider --export [--images astronaut] [--side 1024]

``--export``: the time of the photo SVG the web editor downloads at slider positions
(:func:`events.live.exports.svg`, the document at the λ the slider sends there), on skimage
pictures resized to ``--side`` (astronaut 512 px upscaled to 1024 by default): CPU and wall
seconds of the first export at a position (its λ 0 regions not yet cached) and the best of
three after it, with the paths drawn.
"""

from __future__ import annotations

import argparse
import re
import time

import cv2
import numpy as np
import skimage.data

from bench.svg_raster import psnr
from engine.core import (
    PrepareParams,
    apply_event,
    initial_state,
    prepare,
    region_labels,
    render_svg,
    state_faces,
)
from engine.image import resize_to_max_side
from engine.presets import PRESETS, detail_keep, svg_options
from engine.regions import region_colours
from events.live import exports
from events.live.detail import SLIDER_STEPS, detail_scale, slider_position

IMAGES = ("coffee", "chelsea", "astronaut", "rocket")
#: slider positions whose download --export times (0.6: about where a new document's λ 0.5 is)
EXPORT_POSITIONS = (1.0, 0.95, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5)


def load(name: str, side: int) -> np.ndarray:
    """(H, W, 3) uint8 skimage picture ``name`` with its longer side ``side`` (upscaled by
    bicubic interpolation if it is smaller)."""
    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = np.ascontiguousarray(img[:, :, :3])
    h, w = img.shape[:2]
    if max(h, w) < side:
        size = (round(w * side / max(h, w)), round(h * side / max(h, w)))
        return cv2.resize(img, size, interpolation=cv2.INTER_CUBIC)
    return resize_to_max_side(img, side)


def drawing_at(base, lam: float) -> tuple[int, float]:
    """Regions and PSNR (dB) of the flat drawing of ``base``'s fresh document at ``lam``."""
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    faces = state_faces(base, state)
    colours = region_colours(base.leaf_sum, base.leaf_count, faces)
    return faces.n_regions, psnr(colours[region_labels(base, state)], base.image)


def photo_paths(base, lam: float) -> int:
    """Filled paths of the photo SVG the web editor downloads at ``lam`` (regions and blobs)."""
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    return len(re.findall(r'<path[^>]* fill="(?:#|url)', exports.svg(base, state, "photo")))


def spread(steps: np.ndarray) -> float:
    """Largest step over the smallest, of their sizes (inf when one is 0)."""
    a = np.abs(steps)
    return float("inf") if a.min() == 0 else float(a.max() / a.min())


def slider_steps(base, n_steps: int) -> dict[str, dict]:
    """For each mapping: the λ, regions and PSNR at ``n_steps + 1`` equal positions, and the
    per-step region factors (natural log) and PSNR changes."""
    table = detail_scale(base)
    stride = table["steps"] // n_steps
    even = [table["lambda"][i * stride] for i in range(n_steps + 1)]
    raw = [1.0 - i / n_steps for i in range(n_steps + 1)]
    out = {}
    for name, lams in (("even", even), ("raw λ", raw)):
        regions, db = zip(*(drawing_at(base, lam) for lam in lams), strict=True)
        out[name] = {
            "lambda": lams,
            "regions": list(regions),
            "photo_paths": [photo_paths(base, lam) for lam in lams],
            "psnr": list(db),
            "log_factor": np.diff(np.log(regions)),
            "db_step": np.diff(db),
        }
    return out


def timed(fn) -> tuple[float, float, object]:
    """(CPU s, wall s, result) of one call of ``fn``."""
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return time.process_time() - c, time.perf_counter() - w, out


def export_times(name: str, side: int) -> None:
    """Print the photo download's time at :data:`EXPORT_POSITIONS` of ``name`` at ``side``,
    beside the command line's drawing at the same level (``vectorize --detail d``:
    ``render_svg`` of the State at λ 0, keep ``detail_keep``) and the photo preset's own, timed
    alike in the same process (so a busy machine slows all three)."""
    cpu, wall, base = timed(lambda: prepare(load(name, side), PrepareParams(max_side=side)))
    h, w = base.shape
    print(f"{name} {w}x{h}: {base.n_leaves} leaves, prepare {cpu:.2f} s CPU {wall:.2f} s wall")
    print(
        "| position | λ | paths | first CPU s | first wall s | best CPU s | best wall s "
        "| --detail best CPU s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    table = detail_scale(base)
    at_zero, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.0})
    photo = svg_options(PRESETS["photo"])
    for d in EXPORT_POSITIONS:
        lam = table["lambda"][round(d * SLIDER_STEPS)]
        state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
        first = timed(lambda s=state: exports.svg(base, s, "photo"))
        again = [timed(lambda s=state: exports.svg(base, s, "photo")) for _ in range(3)]
        keep = detail_keep(base.n_leaves, slider_position(base, lam))
        cli = [timed(lambda k=keep: render_svg(base, at_zero, **{**photo, "keep": k}))]
        cli += [timed(lambda k=keep: render_svg(base, at_zero, **{**photo, "keep": k}))]
        paths = len(re.findall(r'<path[^>]* fill="(?:#|url)', first[2]))
        best_cpu, best_wall = min(t[0] for t in again), min(t[1] for t in again)
        cells = [f"{d:g}", f"{lam:.4f}", str(paths), f"{first[0]:.3f}", f"{first[1]:.3f}"]
        cells += [f"{best_cpu:.3f}", f"{best_wall:.3f}", f"{min(t[0] for t in cli):.3f}"]
        print("| " + " | ".join(cells) + " |", flush=True)
    preset = [timed(lambda: render_svg(base, at_zero, **photo)) for _ in range(3)]
    print(
        f"photo preset (keep {PRESETS['photo'].keep}): best {min(t[0] for t in preset):.3f} s CPU"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", default=None, help=f"default {','.join(IMAGES)}; astronaut")
    ap.add_argument("--side", type=int, default=None, help="working size (512, the hub's; 1024)")
    ap.add_argument("--steps", type=int, default=10, help="equal slider steps (divides 200)")
    ap.add_argument("--export", action="store_true", help="time the photo download instead")
    args = ap.parse_args()
    if args.export:
        for name in (args.images or "astronaut").split(","):
            export_times(name, args.side or 1024)
        return
    args.images, args.side = args.images or ",".join(IMAGES), args.side or 512
    print(
        "| image | leaves | mapping | regions at each position | largest step ×"
        " | region spread | PSNR (dB) at each position | largest dB step |"
        " photo SVG paths at each position |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.images.split(","):
        base = prepare(load(name, args.side))
        for mapping, r in slider_steps(base, args.steps).items():
            cells = [
                name,
                str(base.n_leaves),
                mapping,
                " ".join(str(n) for n in r["regions"]),
                f"{np.exp(np.abs(r['log_factor']).max()):.1f}",
                f"{spread(r['log_factor']):.2f}",
                " ".join(f"{x:.1f}" for x in r["psnr"]),
                f"{np.abs(r['db_step']).max():.1f}",
                " ".join(str(n) for n in r["photo_paths"]),
            ]
            print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
