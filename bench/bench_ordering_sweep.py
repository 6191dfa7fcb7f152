"""Pen-up travel of ``order_paths`` over many plans, for judging a change to the search.

The four plans of :mod:`bench.bench_devices` are too few to tell a better search from a lucky
one: the first descent is deterministic, so each plan's result hangs on the one local optimum
it lands in, and a change of a constant moves single plans by 0.1-0.9 % either way (session
10, BENCHMARKS.md). This sweep orders 20 plans (paintings of ``skimage.data`` images at
several scales, random lines of several sizes) with the product's defaults and reports, per
plan, the paths, the travel and the CPU time; ``--save`` writes them to a JSON file and
``--compare`` reports a saved run against this one (relative travel per plan, the mean, and
on how many plans this run is shorter).

    python -m bench.bench_ordering_sweep --save before.json
    ... change the search ...
    python -m bench.bench_ordering_sweep --compare before.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from bench.bench_devices import line_paths, painting_paths, warm_up
from devices.ordering import order_paths

# (image, scale) of the paintings; scale 0.5 of chelsea, coffee and astronaut are the bench's
PAINTINGS = (
    ("chelsea", 0.4),
    ("chelsea", 0.5),
    ("chelsea", 0.6),
    ("coffee", 0.4),
    ("coffee", 0.5),
    ("coffee", 0.6),
    ("astronaut", 0.4),
    ("astronaut", 0.5),
    ("astronaut", 0.6),
    ("rocket", 0.5),
    ("immunohistochemistry", 0.5),
    ("retina", 0.35),
    ("hubble_deep_field", 0.4),
    ("cat", 0.45),
)
# (paths, seed) of the random short lines in 300 x 200 mm
LINES = ((600, 4), (1200, 5), (2000, 6), (3000, 7), (5000, 8), (10_000, 0))


def plans(quick: bool = False) -> dict[str, list[np.ndarray]]:
    """The sweep's plans by name: lists of (k, 2) paths in mm."""
    out: dict[str, list[np.ndarray]] = {}
    for name, scale in PAINTINGS[:4] if quick else PAINTINGS:
        out[f"{name}@{scale}"] = painting_paths(name, scale)
    for n, seed in LINES[:2] if quick else LINES:
        out[f"lines{n}"] = line_paths(n, seed)
    return out


def sweep(cases: dict[str, list[np.ndarray]]) -> dict[str, dict]:
    """Order every plan as ``order_paths`` does by default (paths reversible, the first path's
    start as the origin, like the bench); per plan: paths, travel mm, greedy travel, CPU s."""
    rows = {}
    for name, paths in cases.items():
        starts = np.array([p[0] for p in paths])
        ends = np.array([p[-1] for p in paths])
        c0 = time.process_time()
        order = order_paths(starts, ends, reversible=True, origin=starts[0])
        cpu = time.process_time() - c0
        rows[name] = {
            "paths": len(paths),
            "travel": round(float(order.travel), 3),
            "greedy": round(float(order.greedy_travel), 3),
            "cpu": round(cpu, 3),
        }
        print(
            f"{name:28s} {len(paths):6d} paths  travel {order.travel:10.1f} mm  "
            f"(greedy {order.greedy_travel:10.1f})  {cpu:5.2f} s CPU",
            flush=True,
        )
    return rows


def compare(rows: dict[str, dict], before: dict[str, dict]) -> None:
    """Print this run's travel against ``before``'s, plan by plan, and the summary."""
    rel = []
    for name, row in rows.items():
        if name not in before:
            continue
        r = row["travel"] / before[name]["travel"] - 1.0
        rel.append(r)
        was = before[name]["cpu"]
        print(f"{name:28s} {100 * r:+7.3f} %  CPU {row['cpu']:5.2f} s (was {was:5.2f})")
    if rel:
        shorter = sum(r < 0 for r in rel)
        longer = sum(r > 0 for r in rel)
        print(
            f"mean {100 * np.mean(rel):+.4f} % over {len(rel)} plans; shorter on {shorter}, "
            f"longer on {longer}, the same on {len(rel) - shorter - longer}"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--save", metavar="FILE.json", help="write the results here")
    ap.add_argument("--compare", metavar="FILE.json", help="a saved run to compare against")
    ap.add_argument("--quick", action="store_true", help="6 plans instead of 20")
    args = ap.parse_args()
    py = platform.python_version()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {py}")
    print(f"warm-up (numba cache load or compile): {warm_up():.1f} s")
    rows = sweep(plans(args.quick))
    total = sum(r["cpu"] for r in rows.values())
    print(f"{len(rows)} plans, {total:.1f} s CPU in order_paths")
    if args.save:
        with open(args.save, "w") as f:
            json.dump(rows, f, indent=1)
    if args.compare:
        with open(args.compare) as f:
            compare(rows, json.load(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
