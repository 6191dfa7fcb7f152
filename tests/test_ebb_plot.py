"""AxiDraw (EBB) plots end to end: plan -> EBB commands -> pyserial -> the simulated board on a
real pty, and the faults a plot meets: a dropped link, a refused command, pause / resume, a port
that vanishes, an unknown dialect."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from devices.adapter import adapter_for
from devices.ebb_adapter import to_ebb
from devices.jobs import FileJobLog
from devices.plan import build_plan
from devices.profiles import ProfileError, load_profile, parse_profile
from devices.run import Paused, Progress
from devices.streamer import Controls, PortError
from simulators.ebb_sim import EbbFaults, EbbSim
from simulators.pty import PtyPlotter
from tests.devices_support import compare_drawing, painted_strokes

SPEED = 20.0


@pytest.fixture(scope="module")
def axidraw_plan():
    prof = load_profile("axidraw-v3")
    plan = build_plan(painted_strokes("chelsea"), prof)
    return plan, to_ebb(plan)


def plot(plan, prog, port, **kw):
    return adapter_for(plan.profile).plot(plan, prog, port, **kw)


def drawn_runs(sim):
    """Start points of the pen-down runs the board drew."""
    starts, down = [], False
    for seg in sim.segments:
        if seg.touch and not down:
            starts.append(seg.start[:2])
        down = seg.touch
    return np.array(starts)


def test_full_plot_on_a_pty_draws_the_plan_within_a_tenth_of_a_mm(axidraw_plan, tmp_path):
    plan, prog = axidraw_plan
    sim = EbbSim(plan.profile.steps_per_mm)
    log = FileJobLog(tmp_path / "jobs.jsonl")
    with PtyPlotter(sim, latency=plan.profile.latency, speed=SPEED) as pty:
        result, job = plot(plan, prog, pty.device_path, log=log, progress_interval=0.05)
    assert result.status == "finished", result
    assert sim.errors == []
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1
    assert np.allclose(cmp["ratios"], 1.0, atol=0.01)  # every path drawn once, whole
    assert sim.pen_up and sim.position_mm() == (0.0, 0.0)  # home, pen up
    events = log.job(job)
    assert [events[0]["type"], events[-1]["type"]] == ["plot.started", "plot.finished"]
    assert events[-1]["payload"]["status"] == "finished"
    last = [e for e in events if e["type"] == "plot.progress"][-1]["payload"]
    assert last["line"] == prog.step_lines[-1][1]


@pytest.mark.parametrize("seed", [3, 4])
def test_a_dropped_link_resumes_at_the_first_unfinished_stroke(axidraw_plan, tmp_path, seed):
    plan, prog = axidraw_plan
    rng = np.random.default_rng(seed)
    drop = int(rng.integers(prog.header_lines + 50, len(prog.lines) - 50))
    sim = EbbSim(plan.profile.steps_per_mm, EbbFaults(drop_at_command=drop + 1))  # +1: V
    log = FileJobLog(tmp_path / "jobs.jsonl")
    with PtyPlotter(
        sim, latency=plan.profile.latency, speed=SPEED, link_path=tmp_path / "ebb"
    ) as pty:
        first, job = plot(plan, prog, pty.device_path, log=log)
        assert first.status == "disconnected", first
        assert log.job(job)[-1]["payload"]["status"] == "aborted"
        start = log.resume_point(job, [last for _, last in prog.step_lines])
        assert 0 < start < len(plan.steps)
        done_before = len(drawn_runs(sim))
        second, _ = plot(plan, prog, pty.device_path, log=log, start_step=start)
    assert second.status == "finished", second
    runs = drawn_runs(sim)
    starts = np.array([p.xy[0] for p in plan.paths])
    owner = [int(np.argmin(np.linalg.norm(starts - r, axis=1))) for r in runs]
    # each path drawn exactly once, except at most the one the drop cut short
    counts = np.bincount(owner, minlength=len(plan.paths))
    assert (counts >= 1).all()
    assert (counts > 1).sum() <= 1
    assert len(runs) - done_before <= len(plan.paths) - done_before + 1
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1


def test_a_refused_command_stops_with_the_firmware_line_and_the_pen_up(axidraw_plan, tmp_path):
    plan, prog = axidraw_plan
    # the board counts V, the three header commands, QM and QS before the program's first line
    before = 6
    line = next(i for i in range(400, len(prog.lines)) if prog.lines[i].startswith("SM"))
    garble = line + before + 1
    sim = EbbSim(plan.profile.steps_per_mm, EbbFaults(garble_command=garble))
    log = FileJobLog(tmp_path / "jobs.jsonl")
    with PtyPlotter(sim, latency=plan.profile.latency, speed=SPEED) as pty:
        result, job = plot(plan, prog, pty.device_path, log=log)
    assert result.status == "error"
    assert "!8 Err: Unknown command 'XM:'" in result.reason
    assert sim.pen_up and sim.idle
    assert log.job(job)[-1]["payload"]["status"] == "error"
    assert f"(command {line + before}: {prog.lines[line]})" in result.reason
    # the board runs the commands already in flight behind the refused one, then nothing
    assert sim.segments[-1].line <= garble + 3


def test_pause_stops_at_a_pen_up_and_resume_finishes(axidraw_plan):
    plan, prog = axidraw_plan
    sim = EbbSim(plan.profile.steps_per_mm)
    controls = Controls()
    seen = {"paused": None, "pen_up": None}

    def on_event(ev):
        if isinstance(ev, Progress) and ev.step == 5:
            controls.pause()
        if isinstance(ev, Paused):
            seen["paused"] = ev.last_finished_step
            threading.Timer(
                0.3, lambda: (seen.update(pen_up=sim.pen_up), controls.resume())
            ).start()

    with PtyPlotter(sim, latency=plan.profile.latency, speed=SPEED) as pty:
        result, _ = plot(plan, prog, pty.device_path, controls=controls, on_event=on_event)
    assert result.status == "finished"
    assert seen["paused"] is not None and seen["paused"] >= 5 and seen["pen_up"] is True
    assert np.allclose(compare_drawing(plan, sim)["ratios"], 1.0, atol=0.01)


def test_a_port_that_vanishes_mid_job_ends_disconnected_with_a_consistent_log(
    axidraw_plan, tmp_path
):
    plan, prog = axidraw_plan
    sim = EbbSim(plan.profile.steps_per_mm)
    log = FileJobLog(tmp_path / "jobs.jsonl")
    pty = PtyPlotter(sim, latency=plan.profile.latency, speed=SPEED)
    pty.start()

    def vanish(ev):
        if isinstance(ev, Progress) and ev.step == 10:
            pty.stop()  # the device node goes away under the streamer

    result, job = plot(plan, prog, pty.device_path, log=log, on_event=vanish)
    assert result.status == "disconnected"
    assert result.last_finished_step >= 10
    events = log.job(job)
    assert events[-1]["type"] == "plot.finished"
    assert "resume from step" in events[-1]["payload"]["reason"]
    assert log.resume_point(job, [last for _, last in prog.step_lines]) >= 11


def test_no_port_and_no_board_are_one_line_errors(axidraw_plan, tmp_path):
    plan, prog = axidraw_plan
    with pytest.raises(PortError, match="cannot open /nonexistent/ttyACM9"):
        plot(plan, prog, "/nonexistent/ttyACM9")


def test_unknown_dialect_is_a_one_line_profile_error():
    import tomllib
    from pathlib import Path

    from devices.profiles import PROFILE_DIR

    data = tomllib.loads(Path(PROFILE_DIR / "axidraw-v3.toml").read_text())
    data["dialect"] = "hpgl"
    with pytest.raises(ProfileError, match="dialect must be one of grbl, ebb, dobot, got 'hpgl'"):
        parse_profile(data, "axidraw-v3.toml")


def test_ctrl_c_stops_the_motors_at_once_and_lifts_the_pen(axidraw_plan):
    plan, prog = axidraw_plan
    sim = EbbSim(plan.profile.steps_per_mm)
    controls = Controls()

    def on_event(ev):
        if isinstance(ev, Progress) and ev.step == 5:
            controls.abort("interrupted (Ctrl-C)")

    with PtyPlotter(sim, latency=plan.profile.latency, speed=SPEED) as pty:
        result, _ = plot(plan, prog, pty.device_path, controls=controls, on_event=on_event)
    assert result.status == "aborted" and result.reason == "interrupted (Ctrl-C)"
    assert sim.pen_up and sim.idle
    drawn = {s.line for s in sim.segments if s.touch}
    assert max(drawn) < prog.step_lines[12][0] + 6  # stopped within a few steps


def run_cli(*args, cwd):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "brushgraph", *args], capture_output=True, text=True, cwd=cwd
    )


def test_cli_bad_dialect_and_missing_port_are_one_line_errors(tmp_path):
    import json
    from pathlib import Path

    from devices.profiles import PROFILE_DIR
    from devices.strokes import strokes_to_json

    text = Path(PROFILE_DIR / "axidraw-v3.toml").read_text()
    bad = tmp_path / "plotter.toml"
    bad.write_text(text.replace('dialect = "ebb"', 'dialect = "hpgl"'))
    strokes = tmp_path / "s.json"
    strokes.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea", 0.05))))
    out = run_cli("plot", str(strokes), "--profile", str(bad), "--dry-run", cwd=tmp_path)
    assert out.returncode == 2
    assert (
        out.stderr.strip()
        .splitlines()[-1]
        .endswith("plotter.toml: dialect must be one of grbl, ebb, dobot, got 'hpgl'")
    )
    assert "Traceback" not in out.stderr
    out = run_cli(
        "plot", str(strokes), "--profile", "axidraw-v3", "--port", "/nonexistent/ttyACM9",
        "--job-log", str(tmp_path / "jobs.jsonl"), cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "--port /nonexistent/ttyACM9: no such device" in out.stderr.strip().splitlines()[-1]


def test_cli_simulate_plot_drop_and_resume_on_an_axidraw(tmp_path):
    import json
    import re
    import signal as sig
    import subprocess
    import sys

    from devices.strokes import strokes_to_json

    f = tmp_path / "s.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    png, jobs = tmp_path / "drawn.png", tmp_path / "jobs.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "brushgraph", "simulate", "--profile", "axidraw-v3", "--speed",
         str(SPEED), "--link", str(tmp_path / "ebb"), "--drop-after", "900", "--png", str(png)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        device = proc.stdout.readline().strip()
        plot_args = ["plot", str(f), "--profile", "axidraw-v3", "--port", device]
        plot_args += ["--job-log", str(jobs)]
        first = run_cli(*plot_args, cwd=tmp_path)
        assert first.returncode == 1 and "disconnected" in first.stderr
        (job,) = FileJobLog(jobs).jobs()
        second = run_cli(*plot_args, "--resume", job, cwd=tmp_path)
        assert second.returncode == 0, second.stderr
        assert "finished" in second.stdout
    finally:
        proc.send_signal(sig.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and png.exists()
    # as many pen-down moves as one uninterrupted plot makes: nothing drawn twice
    on_paper = int(re.search(r"\((\d+) on the paper\)", err).group(1))
    plan = build_plan(painted_strokes("chelsea"), load_profile("axidraw-v3"))
    prog = to_ebb(plan)
    # the board records a pen-down move per SM drawn and a landing per pen-down
    whole = sum(1 for mv in prog.moves if mv.kind == "feed") + len(plan.paths)
    assert whole <= on_paper <= whole + 40  # at most the stroke the drop cut, drawn again
