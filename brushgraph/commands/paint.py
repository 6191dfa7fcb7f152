"""``brushgraph paint``: image -> brush strokes (JSON), a rendered PNG, an SVG, a time-lapse.

The painting engine is imported by the command, not here (see ``vectorize``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from brushgraph.cli import (
    UserError,
    add_max_side_argument,
    as_option_error,
    check_max_side,
    check_not_the_input,
    check_output_path,
)
from engine.errors import BrushgraphError, InputError
from engine.jit_cache import PAINT_MODULES, PREPARE_MODULES, first_run_notice
from engine.painting.config import GROUPINGS, SOURCES, UNDERPAINTINGS, PaintConfig


def register(sub) -> None:
    p = sub.add_parser("paint", help="paint an image with few brush strokes (the stroke list)")
    p.add_argument("image", help="input image (PNG, JPEG, TIFF, WebP)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="rendered painting")
    p.add_argument("--strokes", metavar="OUT.json", help="stroke list (docs/strokes.md)")
    p.add_argument("--svg", metavar="OUT.svg", help="SVG of the stroke outlines")
    p.add_argument("--timelapse", metavar="OUT.gif", help="stroke-order time-lapse (.gif/.webp)")
    p.add_argument("--config", metavar="FILE.json", help="paint settings as a JSON object")
    p.add_argument("--levels", type=int, metavar="N", help="grey levels (default 48)")
    p.add_argument("--grouping", choices=GROUPINGS, help="token grouping (default moments)")
    p.add_argument("--source", choices=SOURCES, help="segments: luminance (default) or regions")
    p.add_argument("--underpainting", choices=UNDERPAINTINGS, help="canvas (default blur)")
    p.add_argument("--seed", type=int, metavar="N", help="seed of the brush effects")
    add_max_side_argument(p)
    p.add_argument(
        "--threshold",
        type=float,
        metavar="λ",
        help="with --source regions: the contour graph's global threshold in [0, 1]",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_paint)


#: The paint settings that have an option of their own.
PAINT_OPTIONS = ("levels", "grouping", "source", "underpainting", "seed")


def _config(args) -> PaintConfig:
    """The paint settings: ``--config``'s file (an error names the file), then each option
    given (an error names the option)."""
    payload: dict = {}
    if args.config:
        payload = _config_file(Path(args.config))
    for key in PAINT_OPTIONS:
        value = getattr(args, key)
        if value is not None:
            try:
                PaintConfig.from_payload({key: value})
            except InputError as exc:
                raise as_option_error(exc, {key: "--" + key}) from None
            payload[key] = value
    return PaintConfig.from_payload(payload)


def _config_file(path: Path) -> dict:
    """The settings in the JSON file ``path``, checked."""
    try:
        payload = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a JSON paint config ({exc})") from None
    if not isinstance(payload, dict):
        raise UserError(f"{path}: must hold a JSON object of paint settings")
    try:
        PaintConfig.from_payload(payload)
    except InputError as exc:
        raise UserError(f"{path}: {str(exc).removeprefix('paint config: ')}") from None
    return payload


def run_paint(args) -> int:
    try:
        return _run(args)
    except UserError:
        raise
    except BrushgraphError as exc:  # engine errors are the user's to fix: one line, exit 2
        raise UserError(str(exc)) from None


def _run(args) -> int:
    from PIL import Image

    from engine.image import load_image
    from engine.painting import make_underpainting, paint, render, save_timelapse, strokes_svg

    cfg = _config(args)
    check_output_path(args.output, "painting", (".png",))
    check_output_path(args.strokes, "stroke list", (".json",))
    check_output_path(args.svg, "SVG", (".svg",))
    check_output_path(args.timelapse, "time-lapse", (".gif", ".webp"))
    check_not_the_input(
        args.image,
        {
            "-o": args.output,
            "--strokes": args.strokes,
            "--svg": args.svg,
            "--timelapse": args.timelapse,
        },
    )
    check_max_side(args.max_side)
    if args.threshold is not None:
        if cfg.source != "regions":
            raise UserError("--threshold only applies with --source regions")
        if not 0.0 <= args.threshold <= 1.0:
            raise UserError(f"--threshold must be in [0, 1], got {args.threshold}")
    t0 = time.perf_counter()

    def say(message: str) -> None:
        if not args.quiet:
            print(f"  [{time.perf_counter() - t0:6.2f} s] {message}", file=sys.stderr, flush=True)

    say(f"reading {args.image}")
    image = load_image(args.image, max_side=args.max_side)
    labels = None
    if cfg.source == "regions":
        labels = _contour_regions(image, args, say)
    notice = first_run_notice("painting", PAINT_MODULES)
    if notice:
        say(notice)
    strokes = paint(image, cfg, labels, progress=lambda f, m: say(f"{100 * f:3.0f}% {m}"))
    say("rendering")
    under = make_underpainting(image, strokes, cfg)
    Image.fromarray(render(strokes, cfg, underpainting=under)).save(args.output)
    if args.strokes:
        Path(args.strokes).write_text(json.dumps(strokes.to_json(), separators=(",", ":")))
    if args.svg:
        Path(args.svg).write_text(strokes_svg(strokes, cfg))
    if args.timelapse:
        say("time-lapse")
        save_timelapse(args.timelapse, strokes, cfg, under)
    say("done")
    h, w = image.shape[:2]
    print(f"{args.output}: {w}x{h}, {len(strokes)} strokes, {cfg.levels} levels, {cfg.grouping}")
    return 0


def _contour_regions(image, args, say):
    """Region labels of the contour graph at the given threshold (the vectorization's regions)."""
    from engine.core import (
        PrepareParams,
        apply_event,
        initial_state,
        prepare,
        region_labels,
    )
    from engine.defaults import DEFAULT_LAMBDA

    lam = DEFAULT_LAMBDA if args.threshold is None else args.threshold
    say("contour graph (edges, hierarchy)")
    notice = first_run_notice("contour-graph", PREPARE_MODULES)
    if notice:
        say(notice)
    base = prepare(image, PrepareParams(max_side=args.max_side), progress=lambda s: say(s))
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    return region_labels(base, state)
