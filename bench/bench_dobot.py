"""Benchmarks for the Dobot Magician adapter: planning time (ordering, emitting and the
workspace check), and the time estimate against the simulated arm in simulated time.

The co-simulation (:func:`bench.bench_ebb.cosimulate_ebb`, which takes any run and simulator
of that driving interface) joins the host's sans-I/O :class:`~devices.dobot_run.DobotRun` to
the simulator's core through a modelled USB link, so the clock is the simulator's.

    .venv/bin/python -m bench.bench_dobot [image]
    .venv/bin/python -m bench.bench_dobot --pty [image] [speed]   # the real host loop on a pty
"""

from __future__ import annotations

import sys
import time

from bench.bench_ebb import cosimulate_ebb
from devices.dobot_adapter import estimate_dobot, to_dobot
from devices.plan import build_plan
from devices.profiles import load_profile
from simulators.dobot_sim import DobotSim

PROFILE = "dobot-magician"


def _sim(prof) -> DobotSim:
    a = prof.arm
    return DobotSim(a.origin, a.rotation, a.plane)


def main(image: str = "coffee") -> int:
    from bench.device_inputs import painted_strokes
    from devices.dobot_run import DobotRun

    prof = load_profile(PROFILE)
    strokes = painted_strokes(image)
    t0 = time.perf_counter()
    plan = build_plan(strokes, prof)
    t1 = time.perf_counter()
    prog = to_dobot(plan)
    t2 = time.perf_counter()
    est = estimate_dobot(prog, prof)
    t3 = time.perf_counter()
    sim = _sim(prof)
    run = DobotRun(plan, prog)
    cosimulate_ebb(run, sim, prof.baud, prof.latency)
    moving = sim.segments[-1].t1
    off = est / moving - 1
    print(
        f"{PROFILE} {image}: {len(plan.paths)} paths, {len(prog.lines)} commands; planning "
        f"{t2 - t0:.2f} s (order {t1 - t0:.2f} + moves and workspace check {t2 - t1:.2f}), "
        f"estimate {est:.1f} s in {t3 - t2:.3f} s, simulated {moving:.1f} s ({100 * off:+.2f}%), "
        f"{run.result.status}, alarms {sorted(sim.alarms)}, dropped frames {sim.dropped_frames}"
    )
    ok = run.result.status == "finished" and not sim.alarms and not sim.dropped_frames
    ok &= drops_redraw_nothing()
    return 0 if ok and abs(off) <= 0.05 and t2 - t0 <= 2.0 else 1


def drops_redraw_nothing(image: str = "chelsea", drops: int = 10, seed: int = 0) -> bool:
    """The link dropped at ``drops`` random frames, each plot resumed on a new connection: on
    the arm's recorded path every stroke is drawn, and none twice but the one a drop cut."""
    from bench.device_inputs import compare_drawing, painted_strokes
    from devices.dobot_run import DobotRun
    from simulators.dobot_sim import DobotFaults

    prof = load_profile(PROFILE)
    plan = build_plan(painted_strokes(image, 0.08), prof)
    prog = to_dobot(plan)
    rng = __import__("numpy").random.default_rng(seed)
    worst = 0
    for _ in range(drops):
        sim = _sim(prof)
        sim.faults = DobotFaults(drop_at_frame=int(rng.integers(20, 2 * len(prog.lines))))
        first = DobotRun(plan, prog)
        cosimulate_ebb(first, sim, prof.baud, prof.latency)
        sim.reconnect()
        if first.result.status == "disconnected":
            rest = DobotRun(plan, prog, first.last_finished_step + 1, first.last_line)
            cosimulate_ebb(rest, sim, prof.baud, prof.latency, start=sim.now)
            assert rest.result.status == "finished", rest.result
        cmp = compare_drawing(plan, sim)
        redrawn = int((cmp["runs"] > 1).sum())
        if (cmp["runs"] < 1).any() or redrawn > 1:
            print(f"drop at frame {sim.faults.drop_at_frame}: runs {cmp['runs'].tolist()}")
            return False
        worst = max(worst, redrawn)
    print(
        f"{PROFILE} {image} (scale 0.08): {drops} drops at random frames, each resumed: every "
        f"stroke drawn, at most {worst} drawn twice (the one a drop cut)"
    )
    return True


def on_pty(image: str = "chelsea", speed: float = 1.0) -> int:
    """The estimate against the simulated arm's clock with the real host loop (pyserial on a
    pty): what the host's own delays cost. At ``speed`` > 1 they are magnified."""
    from bench.device_inputs import painted_strokes
    from devices.dobot_run import stream_dobot
    from simulators.pty import PtyPlotter

    prof = load_profile(PROFILE)
    plan = build_plan(painted_strokes(image, 0.08), prof)
    prog = to_dobot(plan)
    est = estimate_dobot(prog, prof)
    sim = _sim(prof)
    with PtyPlotter(sim, latency=prof.latency, speed=speed) as pty:
        t0 = pty.sim_time()
        result, _ = stream_dobot(plan, prog, pty.device_path)
        t1 = sim.segments[-1].t1
    print(
        f"{PROFILE} {image} (scale 0.08) on a pty at {speed:g}x: {result.status}, estimate "
        f"{est:.1f} s, arm clock {t1 - t0:.1f} s ({100 * (est / (t1 - t0) - 1):+.2f}%)"
    )
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--pty"]:
        raise SystemExit(on_pty(*sys.argv[2:3], *map(float, sys.argv[3:4])))
    raise SystemExit(main(*sys.argv[1:]))
