"""``brushgraph plot`` and ``brushgraph profiles``; ``simulate`` is registered here too.

This CLI layer composes ``devices`` (plan, G-code, streaming, jobs) and ``simulators`` (the GRBL
plotter on a pty); the two packages never import each other, only these modules know both:
:mod:`brushgraph.commands.plot_input` makes the hard copy of each kind of input,
:mod:`brushgraph.commands.plot_simulate` is ``simulate``, and this module checks the options,
writes the G-code and preview and streams the job.
"""

from __future__ import annotations

import argparse
import os
import signal
import stat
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
from brushgraph.commands.plot_input import input_copy, parse_offset, profile_named, say
from brushgraph.commands.plot_simulate import register_simulate
from devices.jobs import FileJobLog, JobLog, StoreJobLog
from devices.profiles import all_profiles
from engine.errors import BrushgraphError

if TYPE_CHECKING:
    from devices.run import Finished
    from devices.streamer import Controls


def _job_log(args, output_hint: Path) -> JobLog:
    if args.doc:
        from events.store import Store  # only when asked for

        return StoreJobLog(Store(resolve_db(args.db)), args.doc)
    path = Path(args.job_log) if args.job_log else output_hint.with_suffix(".jobs.jsonl")
    return FileJobLog(path)


def _write_preview(copy, path: str) -> None:
    from PIL import Image

    try:
        Image.fromarray(copy.preview()).save(path)
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot write the preview {path}: {exc}") from None
    say(f"wrote the as-plotted preview {path}")


PORT_HINT = (
    "give a serial port such as /dev/ttyUSB0, socket://host:port, "
    "or the path brushgraph simulate prints"
)


def _check_port(port: str | None) -> None:
    """Refuse a ``--port`` device path that does not exist, or that is a file or directory
    rather than a device (a URL is pyserial's to open). The device itself is not opened: that
    resets many GRBL boards."""
    if not port or "://" in port or os.sep not in port:
        return
    if not os.path.exists(port):
        raise UserError(f"--port {port}: no such device ({PORT_HINT})")
    if not stat.S_ISCHR(os.stat(port).st_mode):
        kind = "a directory" if os.path.isdir(port) else "a file"
        raise UserError(f"--port {port}: {kind}, not a serial device ({PORT_HINT})")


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
    parse_offset(args.offset)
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
    profile = profile_named(args.profile)
    src = Path(args.input)
    try:
        copy = input_copy(
            args, profile, offset=parse_offset(args.offset), time_budget=args.time_budget
        )
    except BrushgraphError as exc:
        raise UserError(str(exc)) from None
    plan, program, est = copy.plan, copy.program, copy.seconds
    st = plan.stats
    if not st["strokes"]:
        raise UserError(
            f"{src.name}: nothing to draw on {profile.name}: no strokes come out of it (blank, "
            "or no path that can be drawn); nothing was written or sent"
        )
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

    register_simulate(subparsers)
