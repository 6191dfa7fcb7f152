"""Compile every cached numba kernel once, at install (``make setup`` runs ``python -m
brushgraph.warm``), so that a user's first ``vectorize``, ``paint``, ``plot`` or ``serve`` loads
them from numba's cache in about a second instead of compiling for 30-75 s.

Each stage runs the real code on a small synthetic picture, which compiles the same kernels (the
same argument types) as a full-size run. A stage whose kernels are already compiled only loads
them. Stages run in two processes at once (the machine's two cores). A stage that fails is
named and skipped: warming is only a head start.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np


def _picture() -> np.ndarray:
    """A 96×128 RGB picture with flat regions, a disc and a gradient: every stage has edges,
    regions and colours to work on."""
    h, w = 96, 128
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[...] = (np.stack([xx * 2, yy * 2, 255 - xx], axis=2) % 256).astype(np.uint8)
    img[10:50, 10:60] = (200, 40, 40)
    img[(yy - 60) ** 2 + (xx - 90) ** 2 < 400] = (30, 60, 190)
    img[70:90, 20:70] = (240, 230, 210)
    rng = np.random.default_rng(0)
    return np.clip(img.astype(np.int16) + rng.integers(-4, 5, img.shape), 0, 255).astype(np.uint8)


def _prepare_and_brushes() -> None:
    from engine.core import (
        PrepareParams,
        apply_event,
        initial_state,
        prepare,
        render_svg,
    )
    from engine.presets import preset, svg_options

    base = prepare(_picture(), PrepareParams(max_side=128))
    state = initial_state(base)
    stroke = {"points": [[20.0, 30.0], [70.0, 30.0]], "radius": 6.0}
    for event_type, payload in (
        ("split.stroke", stroke),
        ("merge.stroke", stroke),
        ("smooth.stroke", stroke),
        ("freehand.stroke", {**stroke, "mode": "snap"}),
    ):
        state, _, _ = apply_event(base, state, event_type, payload, f"warm-{event_type}")
    render_svg(base, state)
    # the photo preset (vectorize's default) also compiles the gradient and texture kernels
    render_svg(base, state, **svg_options(preset("photo")))


def _painting() -> None:
    from engine.painting import PaintConfig, paint, render
    from engine.painting.rendering import make_underpainting

    img = _picture()
    cfg = PaintConfig()
    strokes = paint(img, cfg)
    render(strokes, cfg, underpainting=make_underpainting(img, strokes, cfg))


def _ordering() -> None:
    from devices.ordering import COMPILE_FROM
    from devices.plan import build_plan
    from devices.profiles import all_profiles
    from engine.painting.strokes import Stroke, StrokeList

    rng = np.random.default_rng(0)
    paths = rng.uniform(0, 400, (COMPILE_FROM + 20, 2, 2))
    strokes = StrokeList(
        400, 400, (255, 255, 255), tuple(Stroke.make(p, np.full(2, 2.0), (0, 0, 0)) for p in paths)
    )
    seen = set()
    for profile in all_profiles():  # reversible pens and one-way brushes take other searches
        if profile.reversible not in seen:
            seen.add(profile.reversible)
            build_plan(strokes, profile)


def _hard_copy() -> None:
    from devices.hardcopy import tool_drawing
    from devices.profiles import all_profiles

    kinds = set()
    for profile in all_profiles():  # a pen's hatching, a brush's palette
        if profile.kind not in kinds:
            kinds.add(profile.kind)
            tool_drawing(_picture(), profile, plot_minutes=1.0)


#: (name, stage), the longest first: with two processes the ordering runs beside the rest.
STAGES: tuple[tuple[str, Callable[[], None]], ...] = (
    ("plot ordering", _ordering),
    ("contour graph and brushes", _prepare_and_brushes),
    ("painting", _painting),
    ("hard copy", _hard_copy),
)


def _timed(stage: Callable[[], None]) -> tuple[float, str | None]:
    """Run ``stage`` (in a worker process): its seconds and, if it failed, why."""
    t0 = time.perf_counter()
    try:
        stage()
    except Exception as exc:  # a head start only: name it, go on
        return time.perf_counter() - t0, f"{type(exc).__name__}: {exc}"
    return time.perf_counter() - t0, None


def main(argv: list[str] | None = None) -> int:
    """Run every stage, two at a time (``--jobs N`` for another number; each stage compiles its
    own kernels, into numba's shared cache), saying what each compiled and how long it took."""
    jobs = 2
    if argv and argv[0] == "--jobs" and len(argv) == 2 and argv[1].isdigit():
        jobs = max(1, int(argv[1]))
    print("brushgraph: compiling the engine's kernels once (a few minutes at most) …", flush=True)
    failed = 0
    context = multiprocessing.get_context("spawn")  # a fresh interpreter per worker
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        running = {pool.submit(_timed, stage): name for name, stage in STAGES}
        for done in as_completed(running):
            seconds, error = done.result()
            if error is None:
                print(f"  {running[done]}: {seconds:.1f} s", flush=True)
            else:
                failed += 1
                print(f"  {running[done]}: skipped ({error})", flush=True)
    print("brushgraph: kernels ready" + (f" ({failed} stage(s) skipped)" if failed else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
