"""What ``brushgraph plot`` draws from each kind of input, planned for the machine.

A stroke list JSON is planned as it is; an SVG from ``vectorize`` becomes pen outlines; an
image or a stored document is drawn for the profile's tool (``--drawing tool``) or painted as
on screen (``--drawing painting``). A ``--scale`` that puts the drawing off the bed, or a
``--max-length`` that does not apply to the input, is refused before minutes of drawing.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from brushgraph.cli import UserError, resolve_db
from devices.profiles import Profile, load_profile
from engine.errors import BrushgraphError


def profile_named(name: str) -> Profile:
    """The machine profile ``name`` (a name or a .toml path); a UserError naming what is wrong."""
    try:
        return load_profile(name)
    except BrushgraphError as exc:
        raise UserError(str(exc)) from None


def parse_offset(text: str | None) -> tuple[float, float] | None:
    """``--offset X,Y`` as (x, y) mm, None when not given; a UserError when it is not that."""
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        x = y = float("nan")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UserError(f"--offset must be X,Y in mm, got {text!r}")
    return (x, y)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".bmp", ".gif")


def say(line: str) -> None:
    """A progress line for the user, indented, on stderr."""
    print(f"  {line}", file=sys.stderr, flush=True)


def _replay(args):
    """The replayed document ``args.input`` (its Base and State)."""
    from events.replay import replay
    from events.store import DocumentNotFound, Store

    # the database `brushgraph new` put it in when none is named, as every event-log command
    args.db = resolve_db(args.db)
    try:
        store = Store(args.db)
        try:
            store.get_document(args.input)
        except DocumentNotFound:
            raise UserError(
                f"{args.input}: no such file, and no document of that id in {args.db} "
                "(give --db URL for another database)"
            ) from None
        rep = replay(store, args.input)
    except UserError:
        raise
    except (KeyError, BrushgraphError) as exc:
        raise UserError(f"document {args.input}: {exc}") from None
    args.doc = args.input
    return rep


def _svg_size(text: str, name: str) -> tuple[float, float]:
    """The width and height (px) of an SVG's root element."""
    import re

    root = re.search(r"<svg\b[^>]*>", text)
    sizes = [
        re.search(rf'\b{key}="([0-9.]+)(?:px)?"', root.group(0)) if root else None
        for key in ("width", "height")
    ]
    try:
        w, h = (float(size.group(1)) for size in sizes)  # type: ignore[union-attr]
    except (AttributeError, ValueError):
        w = h = 0.0
    if not (0 < w < math.inf and 0 < h < math.inf):
        raise UserError(f"{name}: not an SVG with a width and height in px (from vectorize)")
    return w, h


def _svg_outlines(text: str, name: str, mm_per_px: float, pen):
    """The pen strokes along an SVG's paths; a UserError naming the file ``name`` when its
    text is not a readable SVG or its path data cannot be drawn (e.g. a coordinate so large
    that the curve's length overflows)."""
    import numpy as np

    outline = _hardcopy_api("outline_strokes_from_svg")
    try:
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            return outline(text, mm_per_px, pen.width, pen.colour)
    except ImportError as exc:
        raise UserError(f"reading an SVG needs a package not installed: {exc}") from None
    except BrushgraphError as exc:
        raise UserError(f"{name}: {exc}") from None
    except (OverflowError, ValueError) as exc:
        raise UserError(f"{name}: a path's coordinates are out of range ({exc})") from None


def _hardcopy_api(name: str):
    try:
        from engine import hardcopy

        return getattr(hardcopy, name)
    except ImportError as exc:
        raise UserError(f"{name} is not available in this installation: {exc}") from None


def input_copy(args, profile: Profile, **plan_options):
    """The hard copy to plot: a stroke list file as it is; an SVG from ``vectorize`` as pen
    outlines; an image or a document drawn for the tool (``--drawing tool``) or as its
    on-screen painting (``--drawing painting``)."""
    from devices.hardcopy import document_copy, hard_copy, mm_per_px, tool_copy
    from devices.strokes import load_strokes, parse_strokes

    src = Path(args.input)
    suffix = src.suffix.lower()
    options = dict(notice=say, scale=args.scale, **plan_options)
    max_length = _max_length_mm(args, profile)
    if max_length is not None and suffix in (".json", ".svg"):
        raise UserError(f"--max-length bounds the hatching of an image or document, not {src.name}")
    if suffix == ".json":
        strokes = load_strokes(src)
        say(f"planning {len(strokes.strokes)} strokes for {profile.name}")
        return hard_copy(strokes, profile, **options)
    pen = profile.pens[0] if profile.kind == "pen" else None
    if suffix == ".svg":
        if pen is None:
            raise UserError(f"{src.name}: an SVG drawing is plotted with a pen, not a brush")
        try:
            text = src.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise UserError(f"{src}: cannot read the SVG ({exc})") from None
        w, h = _svg_size(text, src.name)
        _check_fits_bed(w, h, profile, args)
        strokes = _svg_outlines(text, src.name, mm_per_px(w, h, profile, args.scale), pen)
        return hard_copy(strokes, profile, **options)
    if suffix in IMAGE_SUFFIXES or src.is_file():
        from engine.image import load_image

        image = load_image(src, max_side=args.max_side)
        _check_fits_bed(image.shape[1], image.shape[0], profile, args)
        if args.drawing == "painting":
            from engine.painting import PaintConfig, paint

            say(f"painting {src.name} for the screen")
            _say_if_compiling("painting", "PAINT_MODULES")
            strokes = parse_strokes(paint(image, PaintConfig()).to_json())
            return hard_copy(strokes, profile, **options)
        say(f"drawing {src.name} for the {profile.kind} of {profile.name}")
        _say_if_compiling("hard-copy", "HARD_COPY_MODULES")
        return tool_copy(
            image, profile, None, args.plot_minutes, max_length_mm=max_length, **options
        )
    _say_if_compiling("contour-graph", "PREPARE_MODULES")
    rep = _replay(args)
    _check_fits_bed(rep.base.shape[1], rep.base.shape[0], profile, args)
    say(f"drawing document {args.input} for the {profile.kind} of {profile.name}")
    _say_if_compiling("hard-copy", "HARD_COPY_MODULES")
    try:
        return document_copy(
            rep.base,
            rep.state,
            profile,
            args.drawing,
            args.plot_minutes,
            max_length_mm=max_length,
            **options,
        )
    except ImportError as exc:
        raise UserError(f"drawing a document for a pen needs the outlines: {exc}") from None


def _check_fits_bed(width: float, height: float, profile: Profile, args) -> None:
    """Refuse, before drawing for minutes, a ``--scale`` (and ``--offset``) that puts a
    ``width`` x ``height`` px drawing off the profile's bed (a stroke list is checked by the
    plan, at once)."""
    from devices.geometry import fit_placement

    if args.scale is None:
        return
    p = fit_placement(width, height, profile, args.scale, parse_offset(args.offset))
    dw, dh = (height, width) if p.rotate else (width, height)
    (x0, y0), x1, y1 = p.offset, p.offset[0] + p.scale * dw, p.offset[1] + p.scale * dh
    if x0 < 0 or y0 < 0 or x1 > profile.bed_width or y1 > profile.bed_height:
        raise UserError(
            f"--scale {args.scale:g} makes the drawing {x1 - x0:.6g} x {y1 - y0:.6g} mm at "
            f"({x0:.6g}, {y0:.6g}) mm, off the {profile.bed_width:g} x {profile.bed_height:g} mm "
            f"bed of {profile.name}"
        )


def _max_length_mm(args, profile: Profile) -> float | None:
    """``--max-length`` (metres) in mm, None when not given."""
    if args.max_length is None:
        return None
    if not 0 < args.max_length < float("inf"):
        raise UserError(f"--max-length must be a positive number of metres, got {args.max_length}")
    if profile.kind != "pen":
        raise UserError(f"--max-length is for a pen; {profile.name} paints with a brush")
    if args.drawing != "tool":
        raise UserError("--max-length bounds the hatching drawn for a pen (--drawing tool)")
    return args.max_length * 1000.0


def _say_if_compiling(what: str, group: str) -> None:
    """The first-run line when ``what``'s kernels (``engine.jit_cache``'s ``group``) are not
    compiled on this machine yet."""
    from engine import jit_cache

    notice = jit_cache.first_run_notice(what, getattr(jit_cache, group))
    if notice:
        say(notice)
