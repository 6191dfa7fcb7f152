"""``brushgraph vectorize`` and ``brushgraph inspect``: image → contour graph → SVG.

The engine is imported by the commands, not here: every ``brushgraph`` command builds this
module's parsers, and loading the engine takes seconds.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from brushgraph.cli import (
    UserError,
    add_max_side_argument,
    as_option_error,
    check_not_the_input,
    check_output_path,
)
from engine.defaults import DEFAULT_LAMBDA, DEFAULT_PRESET, PRESET_SUMMARIES
from engine.limits import MAX_MAX_SIDE, MIN_MAX_SIDE

if TYPE_CHECKING:
    from engine.core import PrepareParams


class Stages:
    """Prints each stage and how long it took, on stderr."""

    def __init__(self, quiet: bool = False) -> None:
        self.quiet = quiet
        self.timings: dict[str, float] = {}
        self._stage: str | None = None
        self._t = 0.0

    def __call__(self, stage: str) -> None:
        self.done()
        self._stage, self._t = stage, time.perf_counter()
        if not self.quiet:
            print(f"  {stage} …", end="", file=sys.stderr, flush=True)

    def done(self) -> None:
        if self._stage is None:
            return
        dt = time.perf_counter() - self._t
        self.timings[self._stage] = dt
        if not self.quiet:
            print(f" {dt * 1000:.0f} ms", file=sys.stderr, flush=True)
        self._stage = None


def _add_input_args(p) -> None:
    p.add_argument("image", help="input image (PNG, JPEG, TIFF, WebP)")
    add_max_side_argument(p)
    p.add_argument(
        "--edges",
        choices=("builtin", "se", "learned"),
        default="builtin",
        help="edge detector: built-in (default), Structured Edges (needs --se-model) or the "
        "shipped learned CNN",
    )
    p.add_argument("--se-model", metavar="PATH", help="Structured Edges model file (model.yml.gz)")
    p.add_argument(
        "--quality",
        choices=("fast", "best"),
        default="fast",
        help="best: a 0.7x-scale hierarchy averaged in; at one λ it gives as many regions"
        " as fast or more, scores below fast on BSDS500 and takes 1-2x its CPU; fast is"
        " better (figures: BENCHMARKS.md, Boundary quality)",
    )
    p.add_argument(
        "--min-region",
        type=int,
        metavar="PX",
        help="smallest leaf region in pixels (default: 0.02%% of the image); lower keeps "
        "finer detail for the brushes",
    )


def register(sub) -> None:
    p = sub.add_parser("vectorize", help="turn an image into an SVG of closed regions")
    _add_input_args(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT.svg", help="SVG file to write")
    p.add_argument(
        "--preset",
        choices=tuple(PRESET_SUMMARIES),
        default=DEFAULT_PRESET,
        help=f"a set of drawing options (default {DEFAULT_PRESET}): "
        + "; ".join(f"{k}: {v}" for k, v in PRESET_SUMMARIES.items()),
    )
    level = p.add_mutually_exclusive_group()
    level.add_argument(
        "--threshold",
        type=float,
        metavar="λ",
        help="global edge threshold in [0, 1], instead of the preset's; higher gives fewer "
        f"regions (the web editor starts at {DEFAULT_LAMBDA})",
    )
    level.add_argument(
        "--detail",
        type=float,
        metavar="D",
        help="detail level in [0, 1] instead of λ: 1 draws every leaf region, 0 almost none, "
        "and equal steps change the number of paths by equal factors (about N**D of the N "
        "leaves, merged where the photo allows; the web editor's Detail slider uses the same "
        "scale)",
    )
    p.add_argument("--outline", action="store_true", help="write outlines only, no fills")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_vectorize)

    q = sub.add_parser("inspect", help="stage timings and hierarchy statistics of an image")
    _add_input_args(q)
    q.add_argument("--ucm", metavar="OUT.png", help="write the ultrametric contour map (16-bit)")
    q.add_argument("--edges-map", metavar="OUT.png", help="write the raw edge map (16-bit)")
    q.set_defaults(func=run_inspect)


#: The PrepareParams fields the image commands set, by the option that sets each.
PREPARE_OPTIONS = {
    "max_side": "--max-side",
    "edges": "--edges",
    "se_model": "--se-model",
    "min_region": "--min-region",
    "quality": "--quality",
}


def _params(args) -> PrepareParams:
    from engine.core import PrepareParams
    from engine.errors import InputError

    if args.edges == "se" and not args.se_model:
        raise UserError("--edges se needs --se-model PATH (a Structured Edges model.yml.gz)")
    if not MIN_MAX_SIDE <= args.max_side <= MAX_MAX_SIDE:
        raise UserError(
            f"--max-side must be in {MIN_MAX_SIDE}..{MAX_MAX_SIDE}, got {args.max_side}"
        )
    try:
        return PrepareParams(
            max_side=args.max_side,
            edges=args.edges,
            se_model=args.se_model,
            min_region=args.min_region,
            quality=args.quality,
        )
    except InputError as exc:
        raise as_option_error(exc, PREPARE_OPTIONS) from None


def _prepare(args, stages: Stages):
    from engine.core import prepare
    from engine.image import load_image
    from engine.jit_cache import PREPARE_MODULES, first_run_notice

    params = _params(args)
    stages("read")
    image = load_image(args.image, max_side=params.max_side)
    notice = first_run_notice("contour-graph", PREPARE_MODULES)
    if notice and not stages.quiet:
        stages.done()
        print(f"  {notice}", file=sys.stderr, flush=True)
    base = prepare(image, params, progress=stages)
    stages.done()
    return base


def run_vectorize(args) -> int:
    from engine.core import apply_event, initial_state, render_svg, state_faces
    from engine.presets import detail_keep, preset, svg_options

    for name in ("threshold", "detail"):
        value = getattr(args, name)
        if value is not None and not 0.0 <= value <= 1.0:
            raise UserError(f"--{name} must be in [0, 1], got {value}")
    check_output_path(args.output, "SVG", (".svg",))
    out = Path(args.output)
    chosen = preset(args.preset)
    stages = Stages(args.quiet)
    base = _prepare(args, stages)
    lam = chosen.lam if args.threshold is None else args.threshold
    options = svg_options(chosen)
    options["outline"] = options["outline"] or args.outline
    if args.detail is not None:
        lam = 0.0
        options["keep"] = detail_keep(base.n_leaves, args.detail)
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    stages("svg")
    svg = render_svg(base, state, **options)
    out.write_text(svg)
    stages.done()
    f = state_faces(base, state)
    regions = f"{f.n_regions} regions"
    if options["keep"] < 1 and not options["outline"]:
        drawn = svg.count(' fill="#') + svg.count(' fill="url(')
        if drawn < f.n_regions:
            regions = f"{drawn} paths drawn (merged by fit from {f.n_regions} regions)"
        else:
            regions = f"{drawn} paths drawn for {f.n_regions} regions"
    h, w = base.shape
    print(
        f"{out}: {w}x{h}, {regions}, {int(f.visible.sum())} edges, "
        f"λ={lam:.4g}, preset {args.preset}{' (outlines only)' if options['outline'] else ''}"
    )
    return 0


def run_inspect(args) -> int:
    import numpy as np
    from PIL import Image

    from engine.core import apply_event, initial_state, state_faces
    from engine.edges import thin
    from engine.ucm import to_uint16, ucm_image

    check_output_path(args.ucm, "contour map", (".png",))
    check_output_path(args.edges_map, "edge map", (".png",))
    check_not_the_input(args.image, {"--ucm": args.ucm, "--edges-map": args.edges_map})
    stages = Stages(False)
    base = _prepare(args, stages)
    h, w = base.shape
    g = base.graph
    print(f"image: {args.image} at {w}x{h}")
    print("stages: " + ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in stages.timings.items()))
    print(f"leaf regions: {base.n_leaves}")
    print(
        f"contour graph: {g.n_nodes} junctions, {g.n_edges} edges ({int(g.is_frame.sum())} frame)"
    )
    state = initial_state(base)
    print("regions by threshold:")
    for lam in (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0):
        st, _, _ = apply_event(base, state, "threshold.set", {"lambda": lam})
        f = state_faces(base, st)
        print(f"  λ={lam:<5} {f.n_regions:>7} regions {int(f.visible.sum()):>7} visible edges")
    if args.ucm:
        Image.fromarray(to_uint16(ucm_image(base.hierarchy))).save(args.ucm)
        print(f"ultrametric contour map: {args.ucm}")
    if args.edges_map:
        Image.fromarray(to_uint16(np.asarray(thin(base.strength)))).save(args.edges_map)
        print(f"edge map: {args.edges_map}")
    return 0
