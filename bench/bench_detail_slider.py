"""The web editor's Detail slider: does each equal step change the drawing by a similar amount?

For skimage coffee, chelsea, astronaut and rocket at the hub's working size, the slider at
equal steps of its position p in [0, 1] (right: more detail), mapped two ways:

- "even": the slider's table (:func:`events.live.detail.detail_scale`, the λ whose cut has
  about ``n_leaves ** p`` regions), what the web editor sends;
- "raw λ": λ = 1 - p, equal steps of λ itself (what the slider did before).

At each position the document's State after ``threshold.set`` gives its regions and its flat
drawing (each region its mean colour), scored against the photo by PSNR. Per step: the factor
the regions change by, ln(r[i+1] / r[i]), and the PSNR change. "region spread" is the largest
step over the smallest (inf when one step changes nothing): 1 is perfectly even.

    .venv/bin/python -m bench.bench_detail_slider [--images coffee,rocket] [--side 512]
        [--steps 10]
"""

from __future__ import annotations

import argparse

import numpy as np
import skimage.data

from bench.svg_raster import psnr
from engine.core import apply_event, initial_state, prepare, region_labels, state_faces
from engine.image import resize_to_max_side
from engine.regions import region_colours
from events.live.detail import detail_scale

IMAGES = ("coffee", "chelsea", "astronaut", "rocket")


def load(name: str, side: int) -> np.ndarray:
    """(H, W, 3) uint8 skimage picture ``name`` with its longer side ``side``."""
    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return resize_to_max_side(np.ascontiguousarray(img[:, :, :3]), side)


def drawing_at(base, lam: float) -> tuple[int, float]:
    """Regions and PSNR (dB) of the flat drawing of ``base``'s fresh document at ``lam``."""
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    faces = state_faces(base, state)
    colours = region_colours(base.leaf_sum, base.leaf_count, faces)
    return faces.n_regions, psnr(colours[region_labels(base, state)], base.image)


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
            "psnr": list(db),
            "log_factor": np.diff(np.log(regions)),
            "db_step": np.diff(db),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", default=",".join(IMAGES))
    ap.add_argument("--side", type=int, default=512, help="working size (the hub's default)")
    ap.add_argument("--steps", type=int, default=10, help="equal slider steps (divides 200)")
    args = ap.parse_args()
    print(
        "| image | leaves | mapping | regions at each position | largest step ×"
        " | region spread | PSNR (dB) at each position | largest dB step |"
    )
    print("|---|---|---|---|---|---|---|---|")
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
            ]
            print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
