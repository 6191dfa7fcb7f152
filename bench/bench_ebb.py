"""Benchmarks for the AxiDraw (EBB) adapter: planning time, and the time estimate against the
simulated board in simulated time.

The co-simulation joins the host's sans-I/O :class:`~devices.ebb_run.EbbRun` to the simulator's
core through a modelled USB link (bytes at the profile's baud, ``latency`` board to host, one
USB frame host to board), so a plot of minutes runs in seconds and the clock is the
simulator's, not the test machine's.

    .venv/bin/python -m bench.bench_ebb [image]
"""

from __future__ import annotations

import sys
import time

from devices.ebb_adapter import estimate_ebb, to_ebb
from devices.plan import build_plan
from devices.profiles import load_profile
from simulators.ebb_sim import EbbSim


def cosimulate_ebb(
    run, sim, baud: int, latency: float, latency_out: float = 0.001, start: float = 0.0
) -> float:
    """Run ``run`` against ``sim`` over a modelled link from simulated time ``start`` (s);
    returns the simulated end time (s)."""
    bt = 10.0 / baud
    to_board: list[tuple[float, bytes]] = []
    to_host: list[tuple[float, bytes]] = []
    tx_free = rx_free = t = start

    def collect():
        nonlocal rx_free
        for tt, out in sim.take_output():
            rx_free = max(rx_free, tt) + len(out) * bt
            to_host.append((rx_free + latency, out))

    while not run.done:
        data = run.data_to_send(t)
        if data:
            tx_free = max(tx_free, t) + len(data) * bt
            to_board.append((tx_free + latency_out, data))
        collect()
        cands = [c[0][0] for c in (to_board, to_host) if c]
        nxt = sim.next_event()
        if nxt is not None:
            cands.append(max(nxt, t))
        if not cands:
            break
        t = max(t, min(cands))
        sim.advance(t)
        while to_board and to_board[0][0] <= t + 1e-12:
            sim.receive(to_board.pop(0)[1], t)
        if sim.link_down:
            run.connection_lost("link lost")
            break
        collect()
        while to_host and to_host[0][0] <= t + 1e-12:
            run.receive_data(to_host.pop(0)[1], t)
        run.events()
    return t


def coffee_strokes():
    """The coffee painting's strokes (``brushgraph paint`` on skimage's coffee)."""
    from bench.device_inputs import painted_strokes

    return painted_strokes("coffee")


def main(image: str = "coffee") -> int:
    from bench.device_inputs import painted_strokes
    from devices.ebb_run import EbbRun

    strokes = painted_strokes(image)
    failed = False
    for name in ("axidraw-v3", "axidraw-v3-a3"):
        prof = load_profile(name)
        t0 = time.perf_counter()
        plan = build_plan(strokes, prof)
        t1 = time.perf_counter()
        prog = to_ebb(plan)
        t2 = time.perf_counter()
        est = estimate_ebb(prog, prof)
        t3 = time.perf_counter()
        sim = EbbSim(prof.steps_per_mm)
        simulated = cosimulate_ebb(EbbRun(plan, prog), sim, prof.baud, prof.latency)
        off = est / simulated - 1
        print(
            f"{name} {image}: {len(plan.paths)} paths, {len(prog.lines)} commands; planning "
            f"{t2 - t0:.2f} s (order {t1 - t0:.2f} + EBB moves {t2 - t1:.2f}), estimate "
            f"{est:.1f} s in {t3 - t2:.3f} s, simulated {simulated:.1f} s ({100 * off:+.2f}%), "
            f"board errors {len(sim.errors)}"
        )
        failed |= abs(off) > 0.05 or t2 - t0 > 2.0 or bool(sim.errors)
    return 1 if failed else 0


def on_pty(image: str = "chelsea", speed: float = 1.0) -> int:
    """The estimate against the simulated board's clock with the real host loop (pyserial on a
    pty) instead of the co-simulation: what the host's own delays cost. At ``speed`` > 1 the
    host's delays are magnified, so 1.0 (real time) is the honest setting."""
    from bench.device_inputs import painted_strokes
    from devices.ebb_run import stream_ebb
    from simulators.pty import PtyPlotter

    prof = load_profile("axidraw-v3")
    plan = build_plan(painted_strokes(image), prof)
    prog = to_ebb(plan)
    est = estimate_ebb(prog, prof)
    sim = EbbSim(prof.steps_per_mm)
    with PtyPlotter(sim, latency=prof.latency, speed=speed) as pty:
        t0 = pty.sim_time()
        result, _ = stream_ebb(plan, prog, pty.device_path)
        t1 = max(s.t1 for s in sim.segments)
    print(
        f"axidraw-v3 {image} on a pty at {speed:g}x: {result.status}, estimate {est:.1f} s, "
        f"board clock {t1 - t0:.1f} s ({100 * (est / (t1 - t0) - 1):+.2f}%)"
    )
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--pty"]:
        raise SystemExit(on_pty(*sys.argv[2:3], *map(float, sys.argv[3:4])))
    raise SystemExit(main(*sys.argv[1:]))
