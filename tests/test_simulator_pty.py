"""Whole plots over a real pseudo-terminal: the streamer (pyserial) against the simulated board.

The simulator runs 100x faster than the wall clock; the host side runs for real.
"""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest

from brushgraph.commands.plot_simulate import simulator_for
from devices.gcode import to_gcode
from devices.jobs import FileJobLog, StoreJobLog
from devices.plan import build_plan
from devices.profiles import load_profile
from devices.run import Paused, Progress
from devices.streamer import Controls, stream
from devices.strokes import strokes_to_json
from simulators.grbl import Faults
from simulators.pty import PtyPlotter
from tests.devices_support import compare_drawing, painted_strokes

SPEED = 100.0


@pytest.fixture(scope="module")
def pen_plan():
    prof = load_profile("pen-z")
    plan = build_plan(painted_strokes("chelsea"), prof)
    return plan, to_gcode(plan)


def store_log(tmp_path):
    from events.store import Store

    store = Store(f"sqlite:///{tmp_path / 'events.db'}")
    created = store.create_document(image=b"not really an image", params={}, state_hash="s0")
    return StoreJobLog(store, created.document.doc_id)


def test_full_plot_of_a_painting_matches_the_plan(pen_plan, tmp_path):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    log = store_log(tmp_path)
    with PtyPlotter(sim, speed=SPEED) as pty:
        result, job = stream(plan, prog, pty.device_path, log=log, progress_interval=0.05)
    assert result.status == "finished", result
    assert sim.errors == [] and sim.alarms == [] and sim.dropped_bytes == 0
    assert sim.max_rx_used <= 127
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1  # every drawn segment lies on a planned one
    assert cmp["missing"] <= 0.1  # nothing planned is left undrawn
    assert np.allclose(cmp["ratios"], 1.0, atol=0.01)  # each path drawn exactly once
    assert sim.pos[2] == plan.profile.z_up  # and the pen ends up
    types = [e["type"] for e in log.job(job)]
    assert types[0] == "plot.started" and types[-1] == "plot.finished"
    assert "plot.progress" in types
    assert log.job(job)[-1]["payload"]["status"] == "finished"
    # the last progress names the last step's last line
    last = [e for e in log.job(job) if e["type"] == "plot.progress"][-1]["payload"]
    assert last["line"] == prog.step_lines[-1][1]


@pytest.mark.parametrize("seed", [1, 2])
def test_disconnect_at_a_random_line_resumes_to_a_complete_drawing(pen_plan, tmp_path, seed):
    plan, prog = pen_plan
    rng = np.random.default_rng(seed)
    drop = int(rng.integers(prog.header_lines + 20, len(prog.lines) - 20))
    sim = simulator_for(plan.profile, Faults(drop_after_line=drop + 3))  # +3: reset, banner...
    log = FileJobLog(tmp_path / "jobs.jsonl")
    with PtyPlotter(sim, speed=SPEED, link_path=tmp_path / "grbl") as pty:
        first, job = stream(plan, prog, pty.device_path, log=log)
        assert first.status == "disconnected", first
        assert pty.drops == 1
        start = log.resume_point(job, [last for _, last in prog.step_lines])
        assert 0 < start < len(plan.steps)
        second, job2 = stream(plan, prog, pty.device_path, log=log, start_step=start)
    assert second.status == "finished", second
    assert sim.errors == [] and sim.dropped_bytes == 0
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1
    ratios = cmp["ratios"]
    assert (ratios >= 0.99).all()  # complete
    assert (ratios > 1.01).sum() <= 1  # at most the interrupted stroke drawn twice
    stopped = log.job(job)[-1]["payload"]
    assert stopped["status"] == "aborted" and stopped["reason"].startswith("disconnected")
    assert log.job(job2)[0]["payload"]["resume_from_line"] == prog.step_lines[start][0]


@pytest.mark.parametrize(
    "faults, status, message",
    [
        (
            Faults(error_on_line=60),
            "error",
            "error:20 Unsupported or invalid g-code command found in block.",
        ),
        (Faults(alarm_on_line=60), "alarm", "ALARM:1 Hard limit triggered."),
    ],
)
def test_error_and_alarm_stop_the_job_with_the_firmware_message(
    pen_plan, tmp_path, faults, status, message
):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile, faults)
    log = store_log(tmp_path)
    with PtyPlotter(sim, speed=SPEED) as pty:
        result, job = stream(plan, prog, pty.device_path, log=log)
    assert result.status == status and result.reason.startswith(message)
    finished = log.job(job)[-1]
    assert finished["type"] == "plot.finished"
    assert finished["payload"]["status"] == "error"
    assert finished["payload"]["reason"].startswith(message)
    assert sim.pos[2] == plan.profile.z_up  # the pen was lifted after the stop
    assert not sim.alarm  # and the board unlocked


def test_a_path_off_the_bed_is_refused_before_the_port_is_opened(tmp_path):
    import json

    f = tmp_path / "strokes.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    sim = simulator_for(load_profile("pen-z"))
    with PtyPlotter(sim, speed=SPEED) as pty:
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "brushgraph",
                "plot",
                str(f),
                "--profile",
                "pen-z",
                "--scale",
                "10",
                "--port",
                pty.device_path,
                "--job-log",
                str(tmp_path / "j.jsonl"),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2
        assert "leaves the bed of profile 'pen-z'" in proc.stderr
        assert "nothing was sent" in proc.stderr
        assert pty.bytes_from_host == 0 and sim.lines_received == 0
    assert not (tmp_path / "j.jsonl").exists()


def test_pause_lifts_the_pen_before_stopping(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    controls = Controls()
    seen: list = []
    paused = threading.Event()
    resumed_at = {}

    def on_event(ev):
        seen.append(ev)
        if isinstance(ev, Progress) and ev.step == 10 and not paused.is_set():
            controls.pause()
        if isinstance(ev, Paused):
            with pty.lock:
                resumed_at["z"] = sim.position()[2]
                resumed_at["idle"] = sim.idle
                resumed_at["last"] = sim.segments[-1]
            paused.set()
            controls.resume()

    with PtyPlotter(sim, speed=SPEED) as pty:
        result, _ = stream(plan, prog, pty.device_path, controls=controls, on_event=on_event)
    assert paused.is_set() and result.status == "finished"
    assert resumed_at["idle"] and resumed_at["z"] == plan.profile.z_up
    last = resumed_at["last"]
    assert not last.touch and last.end[2] == plan.profile.z_up  # it stopped right after a lift
    assert any(isinstance(e, Paused) and e.last_finished_step >= 10 for e in seen)
    cmp = compare_drawing(plan, sim)
    assert cmp["missing"] <= 0.1 and cmp["stray"] <= 0.1


def test_plot_over_a_loopback_socket(pen_plan):
    from simulators.tcp import TcpPlotter

    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    with TcpPlotter(sim, speed=SPEED) as link:
        assert link.device_path.startswith("socket://127.0.0.1:")
        result, _ = stream(plan, prog, link.device_path)
    assert result.status == "finished", result
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1 and np.allclose(cmp["ratios"], 1.0)


def test_plot_a_document_and_log_the_job_in_its_event_log(tmp_path, capsys):
    import io

    import skimage.data
    from PIL import Image

    from brushgraph.cli import main
    from events.live_document import LiveDocument
    from events.replay import verify
    from events.store import Store

    img = Image.fromarray(skimage.data.coffee())
    buf = io.BytesIO()
    img.resize((72, 48)).save(buf, format="PNG")
    url = f"sqlite:///{tmp_path / 'docs.db'}"
    store = Store(url)
    _, created = LiveDocument.create(
        store, buf.getvalue(), params={"max_side": 72}, cache_dir=tmp_path / "cache"
    )
    doc = created.document.doc_id
    plot = ["plot", doc, "--store", url, "--profile", "pen-z", "--drawing", "painting"]
    assert main([*plot, "--dry-run"]) == 0
    assert "paths" in capsys.readouterr().out
    sim = simulator_for(load_profile("pen-z"))
    with PtyPlotter(sim, speed=SPEED) as pty:
        code = main([*plot, "--port", pty.device_path])
    assert code == 0
    types = [e.type for e in store.read(doc)]
    assert types[0] == "document.created" and types[1] == "plot.started"
    assert types[-1] == "plot.finished" and "plot.progress" in types
    assert store.read(doc)[-1].payload["status"] == "finished"
    assert sim.drawn_segments()
    report = verify(store, doc, cache_dir=tmp_path / "cache")  # the log still replays, hashes
    assert report.events == len(types)  # checked, with the plot events in it


def test_abort_holds_resets_and_lifts_the_pen(pen_plan, tmp_path):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    controls = Controls()
    log = FileJobLog(tmp_path / "jobs.jsonl")

    def on_event(ev):
        if isinstance(ev, Progress) and ev.step == 5:
            controls.abort("stop for a test")

    with PtyPlotter(sim, speed=SPEED) as pty:
        result, job = stream(
            plan, prog, pty.device_path, log=log, controls=controls, on_event=on_event
        )
    assert result.status == "aborted" and result.reason == "stop for a test"
    assert 5 <= result.last_finished_step < len(plan.steps) - 1
    assert sim.pos[2] == plan.profile.z_up and not sim.alarm
    assert log.job(job)[-1]["payload"] == {
        "job_id": job,
        "status": "aborted",
        "reason": "stop for a test",
    }


def test_simulate_command_prints_a_device_path_and_renders_the_drawing(tmp_path):
    import json
    import signal as sig

    f = tmp_path / "s.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    png = tmp_path / "drawn.png"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "brushgraph",
            "simulate",
            "--profile",
            "pen-z",
            "--speed",
            "200",
            "--link",
            str(tmp_path / "grbl"),
            "--png",
            str(png),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = proc.stdout.readline().strip()
        assert device == str(tmp_path / "grbl")
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "brushgraph",
                "plot",
                str(f),
                "--profile",
                "pen-z",
                "--port",
                device,
                "--job-log",
                str(tmp_path / "j.jsonl"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 0, out.stderr
        assert "finished" in out.stdout
    finally:
        proc.send_signal(sig.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "0 bytes dropped" in err
    from PIL import Image

    im = np.asarray(Image.open(png).convert("L"))
    assert im.shape == (800, 1200) and (im < 100).mean() > 0.01  # lines were drawn


def test_cli_resumes_a_dropped_job_and_refuses_a_changed_plan(tmp_path, capsys):
    import json

    from brushgraph.cli import main

    f = tmp_path / "s.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    jobs = tmp_path / "jobs.jsonl"
    args = [str(f), "--profile", "pen-z", "--job-log", str(jobs)]
    sim = simulator_for(load_profile("pen-z"), Faults(drop_after_line=400))
    with PtyPlotter(sim, speed=SPEED, link_path=tmp_path / "grbl") as pty:
        assert main(["plot", *args, "--port", pty.device_path]) == 1
        (job,) = FileJobLog(jobs).jobs()
        assert f"--resume {job}" in capsys.readouterr().err
        # a different placement is a different program: refused, nothing sent
        sent = pty.bytes_from_host
        changed = ["plot", *args, "--port", pty.device_path, "--resume", job, "--scale", "1"]
        assert main(changed) == 2
        assert "plotted different G-code" in capsys.readouterr().err
        assert pty.bytes_from_host == sent
        assert main(["plot", *args, "--port", pty.device_path, "--resume", job]) == 0
    plan = build_plan(painted_strokes("chelsea"), load_profile("pen-z"))
    cmp = compare_drawing(plan, sim)
    assert cmp["missing"] <= 0.1 and cmp["stray"] <= 0.1 and (cmp["ratios"] > 1.01).sum() <= 1


def test_brush_plotter_resumes_with_homing_after_a_drop(tmp_path):
    prof = load_profile("brush-z")
    plan = build_plan(painted_strokes("chelsea"), prof)
    prog = to_gcode(plan)
    sim = simulator_for(prof, Faults(drop_after_line=len(prog.lines) // 2))
    log = FileJobLog(tmp_path / "jobs.jsonl")
    with PtyPlotter(sim, speed=400.0, link_path=tmp_path / "grbl") as pty:
        first, job = stream(plan, prog, pty.device_path, log=log)
        assert first.status == "disconnected"
        start = log.resume_point(job, [last for _, last in prog.step_lines])
        second, _ = stream(plan, prog, pty.device_path, log=log, start_step=start)
    assert second.status == "finished", second
    assert sim.errors == [] and sim.dropped_bytes == 0
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1
    assert (cmp["ratios"] >= 0.99).all() and (cmp["ratios"] > 1.01).sum() <= 1
    # back at the work origin, brush up (the board's position is in machine space)
    assert [p - o for p, o in zip(sim.pos, prof.work_offset, strict=True)] == [0.0, 0.0, prof.z_up]


def test_a_board_that_never_greets_ends_the_logged_job_as_an_error(pen_plan, tmp_path):
    """A port with no GRBL behind it (a pty nothing answers on): the streamer gives up after
    banner_timeout with a PortError naming the port, and the job is logged as ended, not left
    looking like it is still running."""
    import os

    from devices.streamer import PortError

    plan, prog = pen_plan
    log = FileJobLog(tmp_path / "jobs.jsonl")
    master, slave = os.openpty()
    try:
        with pytest.raises(PortError, match="no GRBL banner from .* within 0.3 s"):
            stream(plan, prog, os.ttyname(slave), log=log, banner_timeout=0.3)
    finally:
        os.close(master)
        os.close(slave)
    (job,) = log.jobs()
    events = log.job(job)
    assert [e["type"] for e in events] == ["plot.started", "plot.finished"]
    assert events[0]["payload"]["options"] == {"mode": "count", "start_step": 0, "dialect": "grbl"}
    assert events[-1]["payload"]["status"] == "error"
