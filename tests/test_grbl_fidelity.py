"""The streamer against a simulator that behaves as GRBL 1.1h documents, in simulated time.

Each test is a fault real firmware showed: a reset lost after a critical alarm, a pen lift that
alarms, a stop that never completes. ``cosimulate`` runs the host's :class:`PlotRun` and the
simulated board over a modelled serial link (16 ms latency), so no wall clock is involved.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from bench.bench_devices import cosimulate
from brushgraph.commands.plot_simulate import simulator_for
from devices.gcode import to_gcode
from devices.jobs import FileJobLog
from devices.plan import build_plan
from devices.profiles import PROFILE_DIR, ProfileError, load_profile, parse_profile
from devices.run import PlotRun
from devices.strokes import strokes_to_json
from simulators.grbl import BANNER, Faults, GrblSim
from simulators.pty import PtyPlotter
from tests.devices_support import compare_drawing, painted_strokes

BOARD_CHECK = 2  # lines a run sends before the program: $$ and $# (devices.board_check)


@pytest.fixture(scope="module")
def pen_plan():
    plan = build_plan(painted_strokes("chelsea"), load_profile("pen-z"))
    return plan, to_gcode(plan)


def test_a_reset_before_the_critical_alarm_message_is_discarded():
    sim = GrblSim(faults=Faults(alarm_on_line=1, alarm_code=2), critical_delay=0.1)
    sim.take_output()
    sim.receive(b"G0X10\n", 0.0)
    sim.advance(0.05)
    out = b"".join(d for _, d in sim.take_output())
    assert out == b"ALARM:2\r\n"  # and not yet the message
    sim.receive(b"\x18?", 0.05)  # too early: discarded; and no status in the critical loop
    sim.advance(0.2)
    assert sim.discarded_resets == 1
    assert b"".join(d for _, d in sim.take_output()) == b"[MSG:Reset to continue]\r\n"
    sim.receive(b"\x18", 0.3)
    out = b"".join(d for _, d in sim.take_output())
    assert out.startswith(BANNER) and b"'$H'|'$X' to unlock" in out and sim.alarm


def test_a_soft_limit_alarm_mid_job_ends_with_the_pen_up(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile, Faults(alarm_on_line=60, alarm_code=2))
    run = PlotRun(plan, prog)
    cosimulate(run, sim, t_max=600)
    assert run.done, "the stop hung"
    assert run.result.status == "alarm" and run.result.reason.startswith("ALARM:2")
    assert sim.discarded_resets == 0  # the reset waited for [MSG:Reset to continue]
    assert sim.pos[2] == plan.profile.z_up and not sim.alarm


def test_a_reset_lost_anyway_is_sent_again(pen_plan):
    plan, prog = pen_plan
    # the message comes 3 s late and the host gives up waiting for it after 1 s
    sim = simulator_for(plan.profile, Faults(alarm_on_line=60, alarm_code=1))
    sim.critical_delay = 3.0
    run = PlotRun(plan, prog, alarm_message_timeout=1.0, reset_timeout=2.0)
    cosimulate(run, sim, t_max=600)
    assert run.done and run.result.reason.startswith("ALARM:1")
    assert sim.discarded_resets >= 1
    assert sim.pos[2] == plan.profile.z_up and not sim.alarm


def test_a_second_abort_during_the_stop_forces_the_way_out(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile, Faults(alarm_on_line=60, alarm_code=2))
    sim.critical_delay = 1e9  # the board never arms its reset
    run = PlotRun(plan, prog, alarm_message_timeout=1e9)
    original = run._on_event

    def on_event(ev, now):
        original(ev, now)
        if run.stopping and run.result is None:
            run.abort("interrupted (Ctrl-C)")

    run._on_event = on_event
    cosimulate(run, sim, t_max=600)
    assert run.done
    assert run.result.status == "alarm"
    assert "stop forced (interrupted (Ctrl-C))" in run.result.reason
    assert "the pen may be down" in run.result.reason


def test_a_pen_lift_that_alarms_too_ends_the_job_instead_of_hanging(pen_plan):
    plan, prog = pen_plan
    z_up = plan.profile.z_up
    sim = simulator_for(plan.profile)
    # soft limits on a board without a work offset: every move, the pen lifts too, leaves
    # the machine space [-max_travel, 0]; the board check (which refuses this) is off
    sim.settings.update({20: 1.0, 132: z_up - 1.0})
    unchecked = replace(plan.profile, check_board=False)
    run = PlotRun(replace(plan, profile=unchecked), prog)
    cosimulate(run, sim, t_max=600)
    assert run.done, "the stop hung"
    assert run.result.status == "alarm" and run.result.reason.startswith("ALARM:2")
    assert "the pen was not lifted: ALARM:2" in run.result.reason
    assert sim.alarms.count(2) == 2  # the job's move and the lift: nothing tried a third time
    assert sim.discarded_resets == 0


def _abort_when(run: PlotRun, condition) -> None:
    original = run._on_event

    def on_event(ev, now):
        original(ev, now)
        if condition() and not run.stopping:
            run.abort("stop for a test")

    run._on_event = on_event


@pytest.mark.parametrize(
    "faults", [Faults(freeze_on_line=80), Faults(hold_never_completes=True)], ids=str
)
def test_a_stop_that_stalls_ends_in_a_reset_and_the_pen_up(pen_plan, faults):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile, faults)
    run = PlotRun(plan, prog, hold_timeout=10.0, stall_timeout=3.0)
    if faults.freeze_on_line:
        _abort_when(run, lambda: sim.frozen)
    else:
        _abort_when(run, lambda: run.last_finished_step >= 5)
    end = cosimulate(run, sim, t_max=600)
    assert run.done and run.result.status == "aborted", run.result
    assert end < 120  # a bounded wait, not the 600 s limit
    assert sim.pos[2] == plan.profile.z_up and not sim.alarm


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_stop_like_ctrl_c(tmp_path, signum):
    f = tmp_path / "strokes.json"
    f.write_text(json.dumps(strokes_to_json(painted_strokes("chelsea"))))
    jobs = tmp_path / "jobs.jsonl"
    sim = simulator_for(load_profile("pen-z"))
    cmd = [sys.executable, "-m", "brushgraph", "plot", str(f), "--profile", "pen-z"]
    with PtyPlotter(sim, speed=20.0) as pty:
        proc = subprocess.Popen(
            [*cmd, "--port", pty.device_path, "--job-log", str(jobs)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 60
        while sim.lines_received < 150 and time.monotonic() < deadline:
            time.sleep(0.02)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        with pty.lock:
            z = sim.pos[2]
    assert proc.returncode == 1, err
    (job,) = FileJobLog(jobs).jobs()
    last = FileJobLog(jobs).job(job)[-1]
    assert last["type"] == "plot.finished" and last["payload"]["status"] == "aborted"
    assert z == load_profile("pen-z").z_up  # the pen is up


@pytest.mark.parametrize("key", ["draw", "travel", "z"])
def test_a_feed_that_would_be_written_as_f0_is_refused(key):
    data = tomllib.loads((PROFILE_DIR / "pen-z.toml").read_text())
    data["feeds"][key] = 0.0004
    with pytest.raises(ProfileError, match=rf"\[feeds\] {key} must be at least 0.001 mm/min"):
        parse_profile(data, "pen-z.toml")
    data["feeds"][key] = 0.001  # written as F0.001: accepted
    assert parse_profile(data, "pen-z.toml")


def test_a_servo_pen_is_lifted_once_at_the_end_and_the_plot_still_matches():
    plan = build_plan(painted_strokes("chelsea"), load_profile("pen-servo"))
    prog = to_gcode(plan)
    up, down = f"M3S{plan.profile.servo_up}", f"M3S{plan.profile.servo_down}"
    last_down = max(i for i, line in enumerate(prog.lines) if line == down)
    assert prog.lines[last_down:].count(up) == 1
    # and no two lifts in a row anywhere
    servo = [line for line in prog.lines if line in (up, down)]
    assert all(a != b for a, b in zip(servo, servo[1:], strict=False))
    sim = simulator_for(plan.profile)
    run = PlotRun(plan, prog)
    cosimulate(run, sim, t_max=3600)
    assert run.result.status == "finished" and sim.errors == []
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1


def test_status_is_polled_rarely_while_streaming_and_often_while_stopping(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    run = PlotRun(plan, prog)
    sent = []
    original = run.data_to_send

    def data_to_send(now):
        data = original(now)
        sent.append((now, data.count(b"?"), run.stopping))
        return data

    run.data_to_send = data_to_send
    _abort_when(run, lambda: run.last_finished_step >= 40)
    cosimulate(run, sim, t_max=3600)
    assert run.result.status == "aborted"
    streaming = sum(n for _, n, stopping in sent if not stopping)
    t_stop = min(t for t, _, stopping in sent if stopping)
    assert streaming <= t_stop / 2.0 + 3  # one every 2 s, plus the banner's sync
    stopping = sum(n for _, n, s in sent if s)
    assert stopping >= 2  # the feed hold is watched until it completes (within 0.3 s here)


def test_an_error_names_the_line_of_the_gcode_file(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile, Faults(error_on_line=60 + BOARD_CHECK, error_code=20))
    run = PlotRun(plan, prog)
    cosimulate(run, sim, t_max=600)
    assert run.result.status == "error"
    assert run.result.reason == (
        f"error:20 Unsupported or invalid g-code command found in block. "
        f"(G-code line 60: {prog.lines[59]})"
    )
    assert sim.pos[2] == plan.profile.z_up


def test_an_error_in_a_resumed_job_names_the_same_file_line(pen_plan):
    plan, prog = pen_plan
    start = 10
    first = prog.step_lines[start][0]
    # the resumed stream is a preamble, then the file from the step's first line on
    run = PlotRun(plan, prog, start_step=start)
    pre = len(run.lines) - (len(prog.lines) - first)
    sim = simulator_for(plan.profile, Faults(error_on_line=BOARD_CHECK + pre + 5))
    cosimulate(run, sim, t_max=600)
    assert run.result.reason.endswith(f"(G-code line {first + 5}: {prog.lines[first + 4]})")


def _answer(sim: GrblSim, line: str, wait: float = 5.0) -> str:
    """Send one line, run the board ``wait`` s, return what it printed."""
    sim.take_output()
    sim.receive(line.encode() + b"\n", sim.now)
    sim.advance(sim.now + wait)
    return b"".join(d for _, d in sim.take_output()).decode()


@pytest.mark.parametrize(
    "line, reply",
    [
        ("G0X10P5", "error:36"),  # P unused without G4/G10
        ("M3S-5", "error:4"),  # negative S
        ("G1X1F-10", "error:4"),
        ("N10000000G0X1", "error:27"),  # line numbers stop at 9999999
        ("G0X1" + "0" * 76, "error:11"),  # 80 characters: over GRBL's 79
        ("G0 X1" + " " * 80, "ok"),  # spaces do not count
        ("G1F0X5", "error:22"),  # F0 is no feed
        ("G59.1", "error:29"),
        ("G0", "ok"),  # a bare motion mode
        ("G1", "ok"),
        ("G92X0", "ok"),
        ("G10L2P1X5", "ok"),
        ("G10L2X5", "error:28"),
        ("G55", "ok"),
        ("$#", "[G54:0.000,0.000,0.000]"),
        ("$C", "[MSG:Enabled]"),
        ("$J=G91X5", "error:22"),
        ("$J=G91X5M3F100", "error:16"),
        ("G2", "error:26"),  # an arc needs axis words
        ("G2Z1I5F100", "error:32"),  # ... in the plane
        ("G2X10F100", "error:35"),  # ... and an offset or a radius
        ("G2X10Y0I1F100", "error:33"),  # the end is not on the circle
        ("G2X0Y0R5F100", "error:33"),  # a radius arc back to where it starts
        ("G2X0.001Y0I0J0F100", "ok"),  # a circle under the arc tolerance: one chord
        ("G1X5I2F100", "error:36"),  # an arc word without an arc
        ("$20=1", "error:10"),  # soft limits without homing
        ("$0=2", "error:6"),
        ("$110=-5", "error:4"),
        ("$999=1", "error:3"),
    ],
)
def test_the_simulator_answers_as_grbl_documents(line, reply):
    sim = GrblSim()
    assert _answer(sim, line).split("\r\n")[0] == reply


def test_work_offsets_move_the_machine_where_grbl_would():
    sim = GrblSim()
    assert _answer(sim, "G0X10Y10") == "ok\r\n"
    assert _answer(sim, "G92X0Y0") == "ok\r\n"  # here is now work 0,0
    _answer(sim, "G0X5")
    assert sim.pos[:2] == [15.0, 10.0]
    _answer(sim, "G10L2P2X100Y100")
    _answer(sim, "G55G0X1Y2")  # G55 plus the G92 offset
    assert sim.pos[:2] == [111.0, 112.0]
    _answer(sim, "G53G0X3Y4")  # machine coordinates, this block only
    assert sim.pos[:2] == [3.0, 4.0]
    _answer(sim, "G28")  # to the stored G28 position, machine 0,0,0
    assert sim.pos == [0.0, 0.0, 0.0]
    assert "[G55:100.000,100.000,0.000]" in _answer(sim, "$#")
    _answer(sim, "$J=G91X7F600")  # a jog leaves the modal state alone
    assert sim.pos[0] == 7.0 and sim.modal.absolute and sim.modal.motion == 0


def test_program_end_finishes_the_motion_then_resets_the_modes():
    sim = GrblSim()
    for line in ("G91", "G55", "M3S500", "G0X10"):
        assert _answer(sim, line) == "ok\r\n"
    assert sim.modal.spindle_on and not sim.modal.absolute and sim.modal.wcs == 1
    sim.receive(b"G1X20F600\nM2\n", sim.now)
    sim.advance(sim.now + 0.01)

    def oks() -> int:
        return b"".join(data for _, data in sim.take_output()).count(b"ok")

    assert oks() == 1  # the G1's; M2 waits for the motion before it
    sim.advance(sim.now + 5.0)
    assert oks() == 1 and sim.pos[0] == 30.0
    m = sim.modal  # G1 G90 G54 M5, as GRBL's program end leaves them
    assert m.motion == 1 and m.absolute and m.wcs == 0 and not m.spindle_on
    assert _answer(sim, "X1") == "ok\r\n"  # G1 at the kept feed, absolute
    assert sim.pos[0] == 1.0


def test_check_mode_moves_nothing_and_leaving_it_resets():
    sim = GrblSim()
    _answer(sim, "$C")
    assert _answer(sim, "G0X50") == "ok\r\n" and sim.pos == [0.0, 0.0, 0.0]
    assert sim.status_report().startswith("<Check|")
    out = _answer(sim, "$C")
    assert "[MSG:Disabled]" in out and BANNER.decode() in out and not sim.check_mode


def test_a_soft_limit_mid_motion_stops_under_control_before_the_alarm():
    sim = GrblSim(settings={20: 1, 22: 1, 130: 100, 131: 100})
    _answer(sim, "$X")
    sim.take_output()
    sim.receive(b"G1X-90F3000\n", sim.now)  # machine space is [-max_travel, 0]
    sim.advance(sim.now + 0.5)  # cruising at 50 mm/s
    sim.receive(b"G1X-150\n", sim.now)  # this target leaves the travel
    sim.advance(sim.now + 0.01)  # parsed (2.5 ms); braking from 50 mm/s takes 0.1 s
    assert sim.state == "Hold" and sim.alarms == []  # braking first, position kept
    moving_at = sim.now
    sim.advance(sim.now + 5)
    out = sim.take_output()
    alarm_t = next(t for t, d in out if d == b"ALARM:2\r\n")
    assert alarm_t > moving_at and sim.alarms == [2]
    assert sim.segments[-1].t1 == pytest.approx(alarm_t)  # it stopped just as it reported
    assert -90 < sim.pos[0] < 0  # where the hold brought it, inside the travel


@pytest.mark.parametrize(
    "line, sweep",
    [
        ("G3X10Y20I-10J0F600", 0.5 * np.pi),  # counter-clockwise: a quarter
        ("G3X10Y20R10F600", 0.5 * np.pi),
        ("G2X10Y20R-10F600", 1.5 * np.pi),  # a negative R takes the arc over 180 degrees
    ],
)
def test_arcs_are_cut_into_chords_on_the_circle(line, sweep):
    sim = GrblSim()
    _answer(sim, "G0X20Y10")
    assert _answer(sim, line, wait=30) == "ok\r\n"
    assert sim.pos == pytest.approx([10.0, 20.0, 0.0])
    arc = [sg for sg in sim.segments if sg.line == 2]
    ends = np.array([(20.0, 10.0)] + [sg.end[:2] for sg in arc])
    assert len(arc) > 10
    assert np.allclose(np.hypot(ends[:, 0] - 10, ends[:, 1] - 10), 10, atol=1e-6)
    turn = np.unwrap(np.arctan2(ends[:, 1] - 10, ends[:, 0] - 10))
    assert abs(turn[-1] - turn[0]) == pytest.approx(sweep, abs=1e-6)
    # each chord about $12 (0.002 mm) from the arc: GRBL's chord count rounds down
    chord = np.hypot(*np.diff(ends, axis=0).T)
    assert 0.0015 <= (10 - np.sqrt(100 - (chord / 2) ** 2)).max() <= 1.05 * 0.002


@pytest.mark.parametrize("at", [5, 20, 40, 80])
def test_a_pause_lands_after_what_grbls_buffer_holds(pen_plan, at):
    from devices.run import Paused, Progress

    plan, prog = pen_plan
    run, sim = PlotRun(plan, prog), simulator_for(plan.profile)
    seen = {}

    def on_event(ev, t):
        if isinstance(ev, Progress) and ev.step == at and "asked" not in seen:
            seen["asked"] = ev.step
            run.pause()
        if isinstance(ev, Paused) and "paused" not in seen:
            seen["paused"] = ev.last_finished_step
            seen["pen"] = sim.position()[2]
            seen["drawn"] = len(sim.drawn_segments())
            run.resume()

    cosimulate(run, sim, on_event=on_event)
    assert run.result.status == "finished"
    # step ``at`` finished when asked, the next in progress; the lines GRBL's receive buffer
    # already held (a stroke or two of short ones) carry it further; the lines not yet
    # written are taken back (before they were not: 3-4 steps late)
    assert at + 1 <= seen["paused"] <= at + 3
    assert seen["pen"] == plan.profile.z_up
    cmp = compare_drawing(plan, sim)
    assert np.allclose(cmp["ratios"], 1.0, atol=0.01)  # nothing drawn twice or lost


def _plot_on(sim, plan, prog):
    run = PlotRun(plan, prog)
    notices = []

    def on_event(ev, t):
        from devices.run import Notice

        if isinstance(ev, Notice):
            notices.append(ev.text)

    cosimulate(run, sim, on_event=on_event)
    return run.result, notices


def test_a_stale_work_offset_is_refused_before_anything_moves(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    sim.wcs[0] = [12.0, -3.5, 0.0]  # G54 left in EEPROM by an earlier job
    result, _ = _plot_on(sim, plan, prog)
    assert result.status == "error" and result.reason.startswith("nothing sent: ")
    assert "the board's G54 offset is (12, -3.5, 0), the profile's work_offset (0, 0, 0)" in (
        result.reason
    )
    assert "\n" not in result.reason
    assert sim.segments == [] or all(s.start == s.end for s in sim.segments)
    assert sim.lines_received == 2  # $$ and $#, nothing else


def test_board_settings_that_slow_the_job_are_warned(pen_plan):
    plan, prog = pen_plan
    sim = simulator_for(plan.profile)
    sim.settings[110] = 1000.0  # x capped below the profile's travel feed
    sim.settings[120] = 100.0
    result, notices = _plot_on(sim, plan, prog)
    assert result.status == "finished"
    assert any(n.startswith("$110=1000 mm/min caps the profile's") for n in notices)
    assert any(n.startswith("$120=100 mm/s² on x, the profile says") for n in notices)


def test_a_homing_profile_on_a_board_with_homing_off_is_refused():
    prof = load_profile("brush-z")
    plan = build_plan(painted_strokes("chelsea", 0.05), prof)
    sim = simulator_for(prof)
    sim.settings[22] = 0.0
    result, _ = _plot_on(sim, plan, to_gcode(plan))
    assert result.status == "error"
    assert "the profile homes ($H) but the board has homing off ($22=0)" in result.reason
    sim = simulator_for(prof)
    sim.settings[20] = 1.0
    sim.settings[130] = prof.bed_width - 20
    result, _ = _plot_on(sim, plan, to_gcode(plan))
    assert (
        f"soft limits are on and the bed's x (-420 to 0 mm in machine space) leaves "
        f"[-$130, 0] = [{20 - prof.bed_width:g}, 0]"
    ) in result.reason


def test_the_profile_says_where_work_zero_is():
    data = tomllib.loads((PROFILE_DIR / "pen-z.toml").read_text())
    data["machine"]["work_offset"] = [-300.0, -200.0, -40.0]
    prof = parse_profile(data, "offset.toml")
    assert prof.work_offset == (-300.0, -200.0, -40.0)
    plan = build_plan(painted_strokes("chelsea", 0.05), prof)
    sim = simulator_for(prof)
    sim.wcs[0] = [-300.0, -200.0, -40.0]
    result, _ = _plot_on(sim, plan, to_gcode(plan))
    assert result.status == "finished"
    data["machine"]["work_offset"] = [1.0, 2.0]
    with pytest.raises(ProfileError, match=r"offset.toml: \[machine\] work_offset must be"):
        parse_profile(data, "offset.toml")


def test_homing_is_a_cycle_that_takes_grbls_time_and_a_reset_in_it_alarms():
    sim = GrblSim(settings={22: 1.0, 24: 30.0, 25: 600.0, 27: 2.0}, home=(0.0, 0.0, 8.0))
    sim.advance(0.1)
    sim.pos = [50.0, 20.0, 0.0]
    out = _answer(sim, "$H", wait=0.5)
    assert "ok" not in out and sim.state == "Home"
    sim.advance(sim.now + 60)
    out = "".join(d.decode() for _, d in sim.take_output())
    assert "ok" in out and sim.state == "Idle" and sim.pos == [0.0, 0.0, 8.0]
    z, xy = sim.segments[-2:]  # Z up first, then X and Y together
    assert (z.start, z.end) == ((50.0, 20.0, 0.0), (50.0, 20.0, 8.0))
    assert (xy.start, xy.end) == ((50.0, 20.0, 8.0), (0.0, 0.0, 8.0))
    # each group: seek to the switch (pull-off past home) at $25, then 3 pull-offs at $24
    assert z.t1 - z.t0 == pytest.approx((8 + 2) / 10 + 3 * 2 / 0.5)
    assert xy.t1 - xy.t0 == pytest.approx((50 + 2) / 10 + 3 * 2 / 0.5)
    sim.pos = [10.0, 0.0, 0.0]
    _answer(sim, "$H", wait=1.0)
    sim.reset()  # a reset during the cycle
    out = "".join(d.decode() for _, d in sim.take_output())
    assert "ALARM:6" in out and sim.alarm


def test_the_estimate_counts_the_homing_cycle():
    from devices.estimate import homing_seconds

    prof = load_profile("brush-z")
    plan = build_plan(painted_strokes("chelsea", 0.06), prof)
    prog = to_gcode(plan)
    run, sim = PlotRun(plan, prog), simulator_for(prof)
    simulated = cosimulate(run, sim)
    assert run.result.status == "finished"
    from devices.estimate import estimate_seconds

    est = estimate_seconds(prog, prof)
    cycle = homing_seconds(prof, (0, 0, 0), (0, 0, prof.z_up))
    assert cycle > 10  # GRBL's default $24 locates slowly
    assert abs(est - simulated) / simulated < 0.01
    assert abs(est - cycle - simulated) / simulated > 0.02  # without it the estimate is off


def test_a_homing_plot_with_soft_limits_on_stays_in_machine_space():
    prof = load_profile("brush-z")
    plan = build_plan(painted_strokes("chelsea", 0.05), prof)
    prog = to_gcode(plan)
    sim = simulator_for(prof)
    sim.settings.update({20: 1.0, 132: 30.0})  # soft limits: [-420, 0] x [-300, 0] x [-30, 0]
    result, _ = _plot_on(sim, plan, prog)
    assert result.status == "finished", result
    assert sim.alarms == [] and sim.errors == []
    cmp = compare_drawing(plan, sim)
    assert cmp["stray"] <= 0.1 and cmp["missing"] <= 0.1


def test_a_homing_profile_must_put_the_bed_below_machine_zero():
    data = tomllib.loads((PROFILE_DIR / "brush-z.toml").read_text())
    data["machine"]["work_offset"] = [0.0, 0.0, 0.0]
    with pytest.raises(ProfileError) as err:
        parse_profile(data, "b.toml")
    assert str(err.value) == (
        "b.toml: [machine] work_offset [0.0, 0.0, 0.0] puts the bed above machine zero; a "
        "homing GRBL works in [-max_travel, 0] (x <= -420, y <= -300, z <= -8)"
    )
