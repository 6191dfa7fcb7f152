"""``brushgraph plot``, ``brushgraph profiles`` and ``brushgraph simulate``.

This module composes ``devices`` (plan, G-code, streaming, jobs) and ``simulators`` (the GRBL
plotter on a pty); the two packages never import each other, only this CLI layer knows both.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from brushgraph.cli import (
    UserError,
    check_max_side,
    check_not_the_input,
    check_output_path,
    positive,
    resolve_db,
)
from devices.jobs import FileJobLog, JobLog, StoreJobLog
from devices.profiles import Profile, all_profiles, load_profile
from engine.errors import BrushgraphError
from simulators.grbl import Faults, GrblSim
from simulators.toolpath import Contact

if TYPE_CHECKING:
    from devices.run import Finished
    from devices.streamer import Controls


def simulator_for(
    profile: Profile, faults: Faults | None = None, line_time: float = 0.0025
) -> GrblSim:
    """A simulated GRBL board set up like the machine of ``profile`` ($ settings, paper, homing)."""
    settings = {
        11: profile.junction_deviation,
        110: profile.feed_travel,
        111: profile.feed_travel,
        112: profile.feed_z,
        120: profile.acceleration,
        121: profile.acceleration,
        122: profile.z_acceleration,
        130: profile.bed_width,
        131: profile.bed_height,
        24: profile.homing_feed,
        25: profile.homing_seek,
        27: profile.homing_pulloff,
    }
    if profile.lift == "servo":
        contact = Contact(servo_down=profile.servo_down)
    elif profile.kind == "brush":
        contact = Contact(paper_z=0.0)
    else:
        contact = Contact(paper_z=profile.z_down)
    sim = GrblSim(
        settings=settings, faults=faults, contact=contact, line_time=line_time,
        homing=profile.homing,
    )  # fmt: skip
    # the operator set the profile's work offset once (GRBL keeps it); the job starts with the
    # tool at the work origin, where the last one ended
    sim.wcs[0] = list(profile.work_offset)
    sim.pos = list(profile.work_offset)
    return sim


def _profile(name: str) -> Profile:
    try:
        return load_profile(name)
    except BrushgraphError as exc:
        raise UserError(str(exc)) from None


def _job_log(args, output_hint: Path) -> JobLog:
    if args.doc:
        from events.store import Store  # only when asked for

        return StoreJobLog(Store(resolve_db(args.db)), args.doc)
    path = Path(args.job_log) if args.job_log else output_hint.with_suffix(".jobs.jsonl")
    return FileJobLog(path)


def _offset(text: str | None):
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


def _say(line: str) -> None:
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


def _hardcopy_api(name: str):
    try:
        from engine import hardcopy

        return getattr(hardcopy, name)
    except ImportError as exc:
        raise UserError(f"{name} is not available in this installation: {exc}") from None


def _input_copy(args, profile: Profile, **plan_options):
    """The hard copy to plot: a stroke list file as it is; an SVG from ``vectorize`` as pen
    outlines; an image or a document drawn for the tool (``--drawing tool``) or as its
    on-screen painting (``--drawing painting``)."""
    from devices.hardcopy import document_copy, hard_copy, mm_per_px, tool_copy
    from devices.strokes import load_strokes, parse_strokes

    src = Path(args.input)
    suffix = src.suffix.lower()
    options = dict(notice=_say, scale=args.scale, **plan_options)
    max_length = _max_length_mm(args, profile)
    if max_length is not None and suffix in (".json", ".svg"):
        raise UserError(f"--max-length bounds the hatching of an image or document, not {src.name}")
    if suffix == ".json":
        strokes = load_strokes(src)
        _say(f"planning {len(strokes.strokes)} strokes for {profile.name}")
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
        outline = _hardcopy_api("outline_strokes_from_svg")
        try:
            strokes = outline(text, mm_per_px(w, h, profile, args.scale), pen.width, pen.colour)
        except ImportError as exc:
            raise UserError(f"reading an SVG needs a package not installed: {exc}") from None
        return hard_copy(strokes, profile, **options)
    if suffix in IMAGE_SUFFIXES or src.is_file():
        from engine.image import load_image

        image = load_image(src, max_side=args.max_side)
        _check_fits_bed(image.shape[1], image.shape[0], profile, args)
        if args.drawing == "painting":
            from engine.painting import PaintConfig, paint

            _say(f"painting {src.name} for the screen")
            _say_if_compiling("painting", "PAINT_MODULES")
            strokes = parse_strokes(paint(image, PaintConfig()).to_json())
            return hard_copy(strokes, profile, **options)
        _say(f"drawing {src.name} for the {profile.kind} of {profile.name}")
        _say_if_compiling("hard-copy", "HARD_COPY_MODULES")
        return tool_copy(
            image, profile, None, args.plot_minutes, max_length_mm=max_length, **options
        )
    _say_if_compiling("contour-graph", "PREPARE_MODULES")
    rep = _replay(args)
    _check_fits_bed(rep.base.shape[1], rep.base.shape[0], profile, args)
    _say(f"drawing document {args.input} for the {profile.kind} of {profile.name}")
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
    p = fit_placement(width, height, profile, args.scale, _offset(args.offset))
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
        _say(notice)


def _write_preview(copy, path: str) -> None:
    from PIL import Image

    try:
        Image.fromarray(copy.preview()).save(path)
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot write the preview {path}: {exc}") from None
    _say(f"wrote the as-plotted preview {path}")


def _check_port(port: str | None) -> None:
    """Refuse a ``--port`` device path that does not exist (a URL is pyserial's to open)."""
    if port and "://" not in port and os.sep in port and not os.path.exists(port):
        raise UserError(
            f"--port {port}: no such device (give a serial port such as /dev/ttyUSB0, "
            "socket://host:port, or the path brushgraph simulate prints)"
        )


def _check_plot_args(args) -> None:
    """What ``plot`` can refuse before the minutes of drawing and planning it would waste."""
    if args.resume and args.dry_run:
        raise UserError("--resume sends the rest of a job to the plotter; --dry-run sends nothing")
    for flag, value in (
        ("--plot-minutes", args.plot_minutes),
        ("--time-budget", args.time_budget),
        ("--scale", args.scale),
    ):
        positive(flag, value)
    check_max_side(args.max_side)
    _offset(args.offset)
    check_output_path(args.output, "G-code")
    check_output_path(args.preview, "preview", (".png",))
    check_output_path(args.job_log, "job log")
    check_not_the_input(
        args.input, {"-o": args.output, "--preview": args.preview, "--job-log": args.job_log}
    )
    if not args.dry_run:
        _check_port(args.port)


def _write_gcode(program, path: str) -> None:
    try:
        Path(path).write_text("\n".join(program.lines) + "\n", encoding="ascii")
    except OSError as exc:
        raise UserError(f"cannot write the G-code {path}: {exc.strerror or exc}") from None


def cmd_plot(args) -> int:
    # planning and streaming imported here: ``profiles`` and ``simulate`` need neither
    from devices.streamer import gcode_sha256

    _check_plot_args(args)
    profile = _profile(args.profile)
    src = Path(args.input)
    try:
        copy = _input_copy(args, profile, offset=_offset(args.offset), time_budget=args.time_budget)
    except BrushgraphError as exc:
        raise UserError(str(exc)) from None
    plan, program, est = copy.plan, copy.program, copy.seconds
    st = plan.stats
    changes = f", {st['pen_changes']} pen changes" if st.get("pen_changes") else ""
    summary = (
        f"{st['strokes']} strokes -> {st['paths']} paths, {st['segments']} segments, "
        f"{len(program.lines)} lines; drawn {st['drawn_mm'] / 1000:.2f} m, pen-up "
        f"{st['travel_mm'] / 1000:.2f} m, {st['reloads']} reloads{changes}; estimated "
        f"{est / 60:.1f} min on {profile.name}"
    )
    if args.output:
        _write_gcode(program, args.output)
    if args.preview:
        _write_preview(copy, args.preview)
    if args.dry_run or not args.port:
        print(summary)
        if not args.dry_run and not args.port:
            print("(no --port given: nothing sent)", file=sys.stderr)
        return 0
    from devices.adapter import adapter_for
    from devices.streamer import Controls

    adapter = adapter_for(profile)
    print(summary, file=sys.stderr)
    log = _job_log(args, Path(args.output) if args.output else src)
    start_step = 0
    if args.resume:
        last_lines = [last for _, last in program.step_lines]
        try:
            start_step = log.resume_point(args.resume, last_lines)
            started = log.job(args.resume)[0]["payload"]
        except BrushgraphError as exc:
            raise UserError(str(exc)) from None
        if started.get("gcode_sha256") != gcode_sha256(program):
            raise UserError(
                f"job {args.resume} plotted different G-code: resume needs the same strokes, "
                "profile and placement options"
            )
        if start_step >= len(plan.steps):
            print(f"job {args.resume} already finished every step")
            return 0
        print(f"resuming {args.resume} at step {start_step + 1}/{len(plan.steps)}", file=sys.stderr)
    controls = Controls()
    restore = _install_signals(controls)
    try:
        result, job_id = adapter.plot(
            plan,
            program,
            args.port,
            start_step=start_step,
            log=log,
            controls=controls,
            mode=args.mode,
            show_progress=True,
        )
    except BrushgraphError as exc:
        raise UserError(str(exc)) from None
    finally:
        restore()
    return _report(result, job_id)


def _report(result: Finished, job_id: str) -> int:
    if result.status == "finished":
        print(f"job {job_id}: finished")
        return 0
    print(f"job {job_id}: {result.status}: {result.reason}", file=sys.stderr)
    print(
        f"resume with --resume {job_id} (from step {result.last_finished_step + 2})",
        file=sys.stderr,
    )
    return 1


def _install_signals(controls: Controls):
    """Ctrl-C, SIGTERM and SIGHUP abort (pen up; a second one ends the stop at once); SIGUSR1
    pauses at the next pen-up, SIGUSR2 resumes. Returns a function that puts the previous
    handlers back."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    handlers = {
        signal.SIGINT: lambda *_: controls.abort("interrupted (Ctrl-C)"),
        signal.SIGTERM: lambda *_: controls.abort("terminated (SIGTERM)"),
        signal.SIGHUP: lambda *_: controls.abort("hung up (SIGHUP)"),
        signal.SIGUSR1: lambda *_: controls.pause(),
        signal.SIGUSR2: lambda *_: controls.resume(),
    }
    previous = {sig: signal.signal(sig, h) for sig, h in handlers.items()}

    def restore():
        for sig, h in previous.items():
            signal.signal(sig, h)

    return restore


def cmd_profiles(args) -> int:
    for p in all_profiles():
        print(p.summary())
    return 0


#: The fastest simulated clock ``simulate`` runs (simulated seconds per wall second): an hour's
#: plot in 0.36 s; beyond it the link's millisecond timings vanish in the clock's rounding.
MAX_SPEED = 10_000.0
#: The longest board-to-host latency ``simulate`` models, s (real adapters: 1 to 16 ms).
MAX_LATENCY = 10.0


def _check_simulate_args(args) -> None:
    positive("--speed", args.speed)
    if args.speed > MAX_SPEED:
        raise UserError(f"--speed must be at most {MAX_SPEED:g}, got {args.speed:g}")
    positive("--baud", args.baud)
    if args.latency is not None and not 0 <= args.latency <= MAX_LATENCY:
        raise UserError(f"--latency must be 0 to {MAX_LATENCY:g} seconds, got {args.latency}")
    for flag in ("drop_after", "error_on", "alarm_on"):
        line = getattr(args, flag)
        if line is not None and line < 1:
            raise UserError(f"--{flag.replace('_', '-')} counts from 1, got {line}")
    check_output_path(args.png, "tool-path PNG", (".png",))
    if args.link:
        _check_link(Path(args.link))


def _check_link(link: Path) -> None:
    """Refuse a ``--link`` path the simulator cannot own: it replaces the path with its symlink
    and removes it on exit, so anything but a symlink there would be lost."""
    if not link.parent.is_dir():
        raise UserError(f"--link {link}: directory {link.parent} does not exist")
    if link.exists() and not link.is_symlink():
        raise UserError(f"--link {link}: a file is there; give a new path for the symlink")


def _simulated_times(segments, now: float) -> str:
    """What the simulated clock was spent on: the span from the first move to the last, how
    much of it the tool moved, and the idle rest (waiting for a host at ``--speed`` times the
    wall clock is simulated time too, but no part of a plot)."""
    if not segments:
        return f"idle all {now:.1f} s simulated"
    span = segments[-1].t1 - segments[0].t0
    moving = sum(s.t1 - s.t0 for s in segments)
    return (
        f"{span:.1f} s from the first move to the last ({moving:.1f} s moving), "
        f"idle the other {max(now - span, 0.0):.1f} s of {now:.1f} s simulated"
    )


def cmd_simulate(args) -> int:
    from simulators.pty import PtyPlotter
    from simulators.render import render_path

    _check_simulate_args(args)
    profile = _profile(args.profile)
    if profile.dialect == "ebb":
        from simulators.ebb_sim import EbbFaults, EbbSim

        # an EBB counts commands; a refusal comes from a command garbled on the wire
        faults = EbbFaults(drop_at_command=args.drop_after, garble_command=args.error_on)
        sim = EbbSim(profile.steps_per_mm, faults)
    elif profile.dialect == "dobot":
        from simulators.dobot_sim import DobotFaults, DobotSim

        # a Dobot counts frames; it answers a frame it cannot take with silence
        faults = DobotFaults(drop_at_frame=args.drop_after, garble_frame=args.error_on)
        arm = profile.arm
        sim = DobotSim(arm.origin, arm.rotation, arm.plane, faults)
    else:
        faults = Faults(
            drop_after_line=args.drop_after,
            error_on_line=args.error_on,
            alarm_on_line=args.alarm_on,
        )
        sim = simulator_for(profile, faults)
    plotter = PtyPlotter(
        sim,
        baud=args.baud,
        latency=profile.latency if args.latency is None else args.latency,
        speed=args.speed,
        link_path=args.link,
    )
    path = plotter.start()
    print(path, flush=True)
    print(f"simulating {profile.name} ({args.speed:g}x time); Ctrl-C to stop", file=sys.stderr)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.2):
            pass
    finally:
        plotter.stop()
    with plotter.lock:
        segs = list(sim.segments)
    drawn = sum(1 for s in segs if s.touch)
    print(
        f"recorded {len(segs)} segments ({drawn} on the paper): "
        f"{_simulated_times(segs, sim.now)}; {sim.dropped_bytes} bytes dropped",
        file=sys.stderr,
    )
    if args.png:
        render_path(segs, (profile.bed_width, profile.bed_height), args.png, contact=sim.contact)
        print(f"wrote {args.png}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot",
        help="plot an image, drawing or stroke list on a GRBL pen or brush plotter",
        description="Draw for the machine's tool, plan, check, preview and stream to a plotter.",
    )
    p.add_argument(
        "input",
        help="an image, a stroke list JSON (brushgraph-strokes), an SVG from vectorize, or a "
        "document id",
    )
    p.add_argument("--profile", required=True, help="machine profile name or .toml path")
    p.add_argument("--port", help="serial port: /dev/ttyUSB0, socket://host:port, a pty")
    p.add_argument("--dry-run", action="store_true", help="print the plan; send nothing")
    p.add_argument("-o", "--output", help="write the G-code here")
    p.add_argument("--preview", metavar="OUT.png", help="write what the machine would plot")
    p.add_argument(
        "--drawing",
        choices=("tool", "painting"),
        default="tool",
        help="for an image or document: draw for the tool (brush: paint in the wells' "
        "colours; pen: hatching plus outlines; default) or plot the on-screen painting",
    )
    p.add_argument(
        "--plot-minutes",
        type=float,
        default=60.0,
        help="plot time the copy is made for (default 60): a brush's painted length, a pen "
        "hatching's lifts",
    )
    p.add_argument(
        "--max-length",
        type=float,
        metavar="METRES",
        help="pen: draw at most this many metres of hatching (light tones go first; default: "
        "full tone within the plot time)",
    )
    p.add_argument("--max-side", type=int, default=1024, help="working size of an image input (px)")
    p.add_argument(
        "--mode",
        choices=("count", "send-response"),
        default="count",
        help="streaming: character counting (default) or send-response",
    )
    p.add_argument("--scale", type=float, help="mm per pixel instead of fitting the canvas")
    p.add_argument("--offset", help="X,Y mm of the drawing's lower-left corner (with --scale)")
    p.add_argument(
        "--time-budget",
        type=float,
        default=None,
        help="cap ordering at this many seconds (makes the plan machine-dependent)",
    )
    p.add_argument("--resume", metavar="JOB_ID", help="continue a stopped job from its log")
    p.add_argument("--job-log", help="JSON-lines job log (default: next to the output)")
    p.add_argument(
        "--db",
        default=os.environ.get("BRUSHGRAPH_DB"),
        metavar="URL",
        help="database URL (sqlite:///...; default $BRUSHGRAPH_DB, else the per-user one "
        "brushgraph new uses): where the document is, and where its job goes",
    )
    p.add_argument("--store", dest="db", help=argparse.SUPPRESS)  # the old spelling of --db
    p.add_argument("--doc", help="document id whose log holds the job (in --db)")
    p.set_defaults(func=cmd_plot)

    q = subparsers.add_parser("profiles", help="list the machine profiles")
    q.set_defaults(func=cmd_profiles)

    s = subparsers.add_parser(
        "simulate",
        help="a simulated machine (GRBL, EBB or Dobot arm, from the profile) on a pseudo-terminal",
    )
    s.add_argument("--profile", required=True, help="machine profile to simulate")
    s.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help=f"simulated seconds per wall second, above 0 and at most {MAX_SPEED:g} (default 1)",
    )
    s.add_argument(
        "--latency",
        type=float,
        help=f"board-to-host link latency, 0 to {MAX_LATENCY:g} s (default: the profile's)",
    )
    s.add_argument("--baud", type=int, default=115200, help="serial speed (default 115200)")
    s.add_argument("--link", help="keep a symlink to the pty here (survives link drops)")
    s.add_argument("--png", help="render the recorded tool path to this PNG on exit")
    s.add_argument("--drop-after", type=int, help="fault: drop the link after line N")
    s.add_argument("--error-on", type=int, help="fault: answer error:20 to line N")
    s.add_argument("--alarm-on", type=int, help="fault: hard-limit alarm on line N")
    s.set_defaults(func=cmd_simulate)
