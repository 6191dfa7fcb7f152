"""GRBL behaviours measured on the co-simulated board: how late a pause lands, and the time
estimate of a homing machine (its $H cycle included) against the board's clock.

    .venv/bin/python -m bench.bench_grbl_fidelity
"""

from __future__ import annotations

from bench.bench_devices import cosimulate
from brushgraph.commands.plot_simulate import simulator_for
from devices.estimate import estimate_seconds, homing_seconds
from devices.gcode import to_gcode
from devices.plan import build_plan
from devices.profiles import load_profile
from devices.run import Paused, PlotRun, Progress

MOMENTS = (5, 20, 40, 60, 80, 100)  # the step after which a pause is asked


def pause_lateness(profile_name: str) -> list[int]:
    """For each moment: the steps finished past the one finished when the pause was asked."""
    from bench.device_inputs import painted_strokes

    prof = load_profile(profile_name)
    plan = build_plan(painted_strokes("chelsea"), prof)
    prog = to_gcode(plan)
    late = []
    for at in MOMENTS:
        run, sim = PlotRun(plan, prog), simulator_for(prof)
        seen: dict = {}

        def on_event(ev, t, run=run, seen=seen, at=at):
            if isinstance(ev, Progress) and ev.step == at and "asked" not in seen:
                seen["asked"] = ev.step
                run.pause()
            if isinstance(ev, Paused) and "paused" not in seen:
                seen["paused"] = ev.last_finished_step
                run.resume()

        cosimulate(run, sim, on_event=on_event)
        late.append(seen["paused"] - seen["asked"])
    return late


def homing_estimate(image: str = "chelsea", scale: float = 0.06) -> tuple[float, float, float]:
    """(estimate, simulated, homing cycle) seconds for brush-z."""
    from bench.device_inputs import painted_strokes

    prof = load_profile("brush-z")
    plan = build_plan(painted_strokes(image, scale), prof)
    prog = to_gcode(plan)
    simulated = cosimulate(PlotRun(plan, prog), simulator_for(prof))
    homed = tuple(-prof.homing_pulloff - o for o in prof.work_offset)
    return estimate_seconds(prog, prof), simulated, homing_seconds(prof, (0, 0, 0), homed)


def main() -> int:
    failed = False
    for name in ("pen-z", "pen-servo"):
        late = pause_lateness(name)
        print(f"{name} chelsea: a pause asked after step k lands after step k + {late}")
        failed |= max(late) > 3
    est, sim, cycle = homing_estimate()
    print(
        f"brush-z chelsea 0.06: estimate {est:.1f} s (homing cycle {cycle:.1f} s of it), "
        f"simulated board {sim:.1f} s ({100 * (est / sim - 1):+.2f}%)"
    )
    failed |= abs(est / sim - 1) > 0.05
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
