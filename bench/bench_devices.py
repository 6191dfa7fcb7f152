"""Benchmarks for devices/: pen-up ordering against vpype, and streaming to the simulator.

Run: ``.venv/bin/python -m bench.bench_devices [--quick]``

1. Ordering: pen-up travel and planning time for 10,000 random short lines in 300 x 200 mm and
   for the stroke lists of the chelsea, coffee and astronaut paintings, against vpype's
   ``linesort`` and ``linesort --two-opt`` on the same lines in the same run. Travel is measured
   the same way for both: the sum of hops between consecutive lines (no origin hop).
2. Streaming: a 300 mm (circumference) circle of 2 / 0.5 / 0.1 mm segments streamed to the
   simulated GRBL at 115200 baud with 16 ms board-to-host latency, character counting against
   send-response, in simulated time (the co-simulation below joins the host's sans-I/O
   protocol to the simulator's core through a modelled link, so minutes of plotting take
   seconds), with the plan's time estimate against the simulated time.
"""

from __future__ import annotations

import argparse
import hashlib
import time
from collections.abc import Callable

import numpy as np

from brushgraph.commands.plot_simulate import simulator_for
from devices.estimate import estimate_seconds
from devices.gcode import to_gcode
from devices.ordering import order_paths
from devices.plan import Plan, PlanPath, Step
from devices.profiles import load_profile
from devices.run import PlotRun
from simulators.grbl import GrblSim

# ---- co-simulation in simulated time --------------------------------------------------------


def cosimulate(
    run: PlotRun,
    sim: GrblSim,
    baud: int = 115200,
    latency: float = 0.016,
    latency_out: float = 0.001,
    t_max: float = 1e6,
    on_event: Callable[[object, float], None] | None = None,
) -> float:
    """Run ``run`` against ``sim`` over a modelled serial link; returns the simulated end time.

    Bytes are serialised at ``baud`` (10 bits a byte) and delivered after ``latency`` (board to
    host) or ``latency_out`` (host to board). The host reacts at once to what it receives and
    wakes every 50 ms for status polls and controls. ``on_event(event, t)`` sees each of the
    run's events (a pen change's pause, say, which it may answer with ``run.resume()``).
    """
    bt = 10.0 / baud
    to_board: list[tuple[float, bytes]] = []
    to_host: list[tuple[float, bytes]] = []
    tx_free = rx_free = 0.0
    t = 0.0
    run.protocol.soft_reset()
    host_wake = 0.0
    while not run.done and t < t_max:
        if t >= host_wake - 1e-12:
            host_wake = t + 0.05
        data = run.data_to_send(t)
        if data:
            start = max(tx_free, t)
            tx_free = start + len(data) * bt
            to_board.append((tx_free + latency_out, data))
        for tt, out in sim.take_output():
            start = max(rx_free, tt)
            rx_free = start + len(out) * bt
            to_host.append((rx_free + latency, out))
        cands = [host_wake]
        if to_board:
            cands.append(to_board[0][0])
        if to_host:
            cands.append(to_host[0][0])
        nxt = sim.next_event()
        if nxt is not None:
            cands.append(max(nxt, t))
        t = max(t, min(cands))
        sim.advance(t)
        while to_board and to_board[0][0] <= t + 1e-12:
            sim.receive(to_board.pop(0)[1], t)
        for tt, out in sim.take_output():
            start = max(rx_free, tt)
            rx_free = start + len(out) * bt
            to_host.append((rx_free + latency, out))
        while to_host and to_host[0][0] <= t + 1e-12:
            run.receive_data(to_host.pop(0)[1], t)
        for ev in run.events():
            if on_event is not None:
                on_event(ev, t)
    return t


def sim_for(profile) -> GrblSim:
    """The simulated board the CLI's ``simulate`` and tests use, set up like ``profile``."""
    return simulator_for(profile)


def circle_plan(profile, seg_mm: float, circumference: float = 300.0) -> Plan:
    r = circumference / (2 * np.pi)
    n = int(round(circumference / seg_mm))
    a = np.linspace(0, 2 * np.pi, n + 1)
    xy = np.column_stack([150 + r * np.cos(a), 100 + r * np.sin(a)])
    paths = [PlanPath(xy, None, (0, 0, 0), -1, (0,))]
    return Plan(profile, paths, [Step("draw", 0)], None, {})


def bench_streaming(quick: bool = False) -> list[dict]:
    prof = load_profile("pen-z")
    rows = []
    for seg in (2.0, 0.5, 0.1):
        plan = circle_plan(prof, seg)
        prog = to_gcode(plan)
        est = estimate_seconds(prog, prof)
        row = {"segment_mm": seg, "lines": len(prog.lines), "estimate_s": est}
        for mode in ("count", "send-response"):
            if quick and mode == "send-response" and seg < 0.5:
                continue
            sim = sim_for(prof)
            run = PlotRun(plan, prog, mode=mode)
            w0 = time.perf_counter()
            t_end = cosimulate(run, sim)
            wall = time.perf_counter() - w0
            assert run.result is not None and run.result.status == "finished", run.result
            assert not sim.errors and sim.dropped_bytes == 0
            row[mode] = t_end
            row[mode + "_wall"] = wall
            drawn = sim.drawn_segments()
            row[mode + "_circle"] = drawn[-1].t1 - drawn[0].t0
        ideal = 300.0 / (prof.feed_draw / 60.0)
        row["ideal_s"] = ideal
        rows.append(row)
    return rows


# ---- ordering against vpype ------------------------------------------------------------------


def random_lines(n: int = 10_000, seed: int = 0):
    rng = np.random.default_rng(seed)
    a = rng.uniform([0, 0], [300, 200], (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    b = np.clip(
        a + np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(1, 10, n)[:, None],
        [0, 0],
        [300, 200],
    )
    return a, b


def hops(entries: np.ndarray, exits: np.ndarray) -> float:
    """Pen-up length between consecutive lines (complex or (N, 2) end points)."""
    return float(np.abs(entries[1:] - exits[:-1]).sum())


def ours(paths: list[np.ndarray]) -> tuple[float, float, float]:
    """Pen-up travel, wall seconds and CPU seconds of our ordering."""
    starts = np.array([p[0] for p in paths])
    ends = np.array([p[-1] for p in paths])
    t0, c0 = time.perf_counter(), time.process_time()
    o = order_paths(starts, ends, reversible=True, origin=starts[0])
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    s = np.where(o.reverse[:, None], ends[o.order], starts[o.order])
    e = np.where(o.reverse[:, None], starts[o.order], ends[o.order])
    return hops(s[:, 0] + 1j * s[:, 1], e[:, 0] + 1j * e[:, 1]), dt, dc


def vpype_sort(paths: list[np.ndarray], two_opt: bool) -> tuple[float, float, float]:
    import vpype as vp
    import vpype_cli

    # vpype drops one-point lines (the painter's dabs): give them as two equal points, so
    # that both sorters visit the same lines (checked below)
    lc = vp.LineCollection([np.resize(p[:, 0] + 1j * p[:, 1], max(2, len(p))) for p in paths])
    doc = vp.Document()
    doc.add(lc, 1)
    t0, c0 = time.perf_counter(), time.process_time()
    out = vpype_cli.execute("linesort --two-opt" if two_opt else "linesort", doc)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    lines = out.layers[1]
    assert len(lines) == len(paths), (len(lines), len(paths))
    entries = np.array([ln[0] for ln in lines])
    exits = np.array([ln[-1] for ln in lines])
    return hops(entries, exits), dt, dc


def line_paths(n: int = 10_000, seed: int = 0) -> list[np.ndarray]:
    """:func:`random_lines` as two-point paths, (2, 2) mm each."""
    a, b = random_lines(n, seed)
    return [np.vstack([p, q]) for p, q in zip(a, b, strict=True)]


def painting_paths(name: str, scale: float = 0.5) -> list[np.ndarray]:
    from skimage import data, transform

    from devices.strokes import parse_strokes
    from engine.painting import PaintConfig, paint

    img = getattr(data, name)()
    img = transform.rescale(img[:, :, :3], scale, channel_axis=2, anti_aliasing=True) * 255
    sl = parse_strokes(paint(img.round().astype(np.uint8), PaintConfig()).to_json())
    prof = load_profile("pen-z")
    from devices.geometry import fit_placement

    pl = fit_placement(sl.width, sl.height, prof)
    return [pl.apply(s.points) for s in sl.strokes]


def warm_up() -> float:
    """Load (or, the first time on a machine, compile) the numba core; returns wall seconds."""
    a, b = random_lines(2000, seed=99)
    t0 = time.perf_counter()
    order_paths(a, b, max_evaluations=1000)
    return time.perf_counter() - t0


def bench_ordering(quick: bool = False) -> list[dict]:
    rows = []
    cases = [("10,000 random lines", line_paths())]
    if not quick:
        for name in ("chelsea", "coffee", "astronaut"):
            cases.append((f"{name} painting", painting_paths(name)))
    for label, paths in cases:
        row = {"case": label, "paths": len(paths)}
        row["ours"], row["ours_s"], row["ours_cpu"] = ours(paths)
        row["vpype"], row["vpype_s"], row["vpype_cpu"] = vpype_sort(paths, False)
        if not (quick and len(paths) > 5000):
            row["vpype_2opt"], row["vpype_2opt_s"], row["vpype_2opt_cpu"] = vpype_sort(paths, True)
        rows.append(row)
    return rows


# vpype's --two-opt on these 10,000 lines at the quietest pace seen (session 12), seconds;
# sessions 5-12 saw 9.9-16.4 s (9.7 s on the lines issue 7 was written with)
QUIET_TWO_OPT_S = 9.9


def pace_line(rows: list[dict]) -> str:
    """The machine's pace in this run (the 2-core VM's speed swings by up to 2x from one minute
    to the next), read off vpype's pure-Python --two-opt on the lines, and our planning times
    scaled to the quietest pace seen."""
    ref = rows[0].get("vpype_2opt_s")
    if ref is None:
        return "   (machine pace: needs the --two-opt run on the lines)"
    k = QUIET_TWO_OPT_S / ref
    scaled = ", ".join(
        f"{r['case'].replace(' painting', '')} {r['ours_s'] * k:.2f} s" for r in rows
    )
    return (
        f"   machine pace: vpype --two-opt took {ref:.1f} s on the lines ({QUIET_TWO_OPT_S} s at "
        f"the quietest seen); our planning scaled to that pace: {scaled}"
    )


def order_rows() -> None:
    """Our ordering alone on the four plans: travel, CPU seconds and the sha1 of the order and
    directions, for comparing two versions of the code in alternating runs (the plans must
    stay the same bit for bit when a change only moves code)."""
    cases = [("lines", line_paths())]
    cases += [(name, painting_paths(name)) for name in ("chelsea", "coffee", "astronaut")]
    for label, paths in cases:
        starts = np.array([p[0] for p in paths])
        ends = np.array([p[-1] for p in paths])
        c0 = time.process_time()
        o = order_paths(starts, ends, reversible=True, origin=starts[0])
        cpu = time.process_time() - c0
        digest = hashlib.sha1(np.asarray(o.order, np.int64).tobytes())
        digest.update(np.asarray(o.reverse, np.uint8).tobytes())
        print(
            f"{label:<10} {len(paths):>6} paths  travel {o.travel:9.1f} mm  CPU {cpu:5.2f} s  "
            f"order sha1 {digest.hexdigest()[:8]}",
            flush=True,
        )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the slow vpype runs")
    ap.add_argument("--orders", action="store_true", help="our ordering alone, with order sha1")
    args = ap.parse_args(argv)
    print(f"numba core loaded in {warm_up():.2f} s (it compiles on a machine's first run)")
    if args.orders:
        order_rows()
        return
    print("== ordering: pen-up travel (mm), planning time wall/CPU (s), same lines, same run ==")
    print("   (issue 7's goal: ours/two-opt <= 0.9 with planning <= 2 s)")
    rows = bench_ordering(args.quick)
    for r in rows:
        line = (
            f"{r['case']:<20} {r['paths']:>6} paths  ours {r['ours']:7.0f} mm "
            f"{r['ours_s']:5.2f}/{r['ours_cpu']:5.2f} s | vpype linesort {r['vpype']:7.0f} mm "
            f"{r['vpype_s']:5.2f}/{r['vpype_cpu']:5.2f} s"
        )
        if "vpype_2opt" in r:
            line += (
                f" | --two-opt {r['vpype_2opt']:7.0f} mm {r['vpype_2opt_s']:6.2f}/"
                f"{r['vpype_2opt_cpu']:6.2f} s | ours/two-opt {r['ours'] / r['vpype_2opt']:.3f}"
            )
        print(line, flush=True)
    print(pace_line(rows))
    print("== streaming: 300 mm circle, 115200 baud, 16 ms latency, simulated time ==")
    for r in bench_streaming(args.quick):
        line = (
            f"segments {r['segment_mm']:>4} mm, {r['lines']:>5} lines: job (circle) "
            f"char-counting {r['count']:6.2f} s ({r['count_circle']:5.2f} s)"
        )
        if "send-response" in r:
            line += (
                f", send-response {r['send-response']:6.2f} s ({r['send-response_circle']:5.2f} s)"
            )
        line += (
            f"; circle at full feed {r['ideal_s']:.2f} s; estimate {r['estimate_s']:.2f} s "
            f"({100 * (r['estimate_s'] / r['count'] - 1):+.1f}% vs simulated job); "
            f"co-simulation {r['count_wall']:.2f} s wall"
        )
        print(line, flush=True)


if __name__ == "__main__":
    main()
