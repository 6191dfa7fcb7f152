"""``brushgraph simulate``: a simulated machine (GRBL, EBB or Dobot arm, as the profile says) on
a pseudo-terminal, to plot to without hardware; :func:`simulator_for` is the GRBL board set up
like a profile's machine, which tests and benchmarks stream to directly;
:func:`simulated_time_spent` is the line ``simulate`` ends with, how its clock was spent.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from brushgraph.cli import UserError, check_output_path, positive
from brushgraph.commands.plot_input import profile_named
from devices.profiles import Profile
from simulators.grbl import Faults, GrblSim
from simulators.toolpath import Contact, Segment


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


def simulated_time_spent(segments: Sequence[Segment], now: float) -> str:
    """One line saying what ``now`` seconds of simulated clock were spent on: the span from the
    first move to the last, how much of it the tool moved (the ``segments``' durations, in s),
    and the idle rest. Waiting for a host at ``--speed`` times the wall clock is simulated time
    too, but no part of a plot, so ``simulate`` reports it apart."""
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
    profile = profile_named(args.profile)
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
        f"{simulated_time_spent(segs, sim.now)}; {sim.dropped_bytes} bytes dropped",
        file=sys.stderr,
    )
    if args.png:
        render_path(segs, (profile.bed_width, profile.bed_height), args.png, contact=sim.contact)
        print(f"wrote {args.png}", file=sys.stderr)
    return 0


def register_simulate(subparsers) -> None:
    """The ``simulate`` sub-command's parser (``plot``'s module registers it)."""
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
