"""The EBB pieces on their own: the sans-I/O protocol, host motion planning in motor steps, the
simulator's refusals, and the time estimate against the simulator in simulated time."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.bench_ebb import cosimulate_ebb
from devices.ebb_adapter import estimate_ebb, to_ebb
from devices.ebb_motion import carriage_mm, motor_steps, plan_polyline
from devices.ebb_protocol import (
    Ack,
    Button,
    EbbProtocol,
    EbbProtocolError,
    Error,
    MotionStatus,
    StepPosition,
    Version,
)
from devices.ebb_run import EbbRun
from devices.plan import Plan, PlanPath, Step
from devices.profiles import ProfileError, load_profile
from simulators.ebb_sim import EbbSim

PROFILE = load_profile("axidraw-v3")


# ---- protocol ---------------------------------------------------------------------------


def test_replies_acknowledge_commands_in_order_and_parse():
    p = EbbProtocol(window=8)
    ids = [p.send_command(c) for c in ("V", "SM,100,80,80", "QM", "QS", "QB", "XX")]
    assert p.data_to_send() == b"V\rSM,100,80,80\rQM\rQS\rQB\rXX\r"
    # firmware 2.x ends the QM and QS data lines with \n\r, others with \r\n
    p.receive_data(b"EBBv13_and_above EB Firmware Version 2.8.1\r\nOK\r\nQM,1,1,1,0\n\r")
    p.receive_data(b"-40,12\n\rOK\r\n1\r\nOK\r\n!8 Err: Unknown command 'XX:'\r\n")
    ev = p.events_received()
    assert ev[0] == Version(ids[0], "EBBv13_and_above EB Firmware Version 2.8.1")
    assert ev[1] == Ack(ids[1], "SM,100,80,80")
    assert ev[2] == MotionStatus(ids[2], True, True, True, False) and not ev[2].idle
    assert ev[3:5] == [StepPosition(ids[3], -40, 12), Ack(ids[3], "QS")]
    assert ev[5:7] == [Button(ids[4], True), Ack(ids[4], "QB")]
    assert ev[7] == Error(ids[5], "XX", "!8 Err: Unknown command 'XX:'")
    assert p.in_flight == 0


def test_replies_left_over_from_an_earlier_connection_are_not_taken_for_new_ones():
    p = EbbProtocol()
    v, em = p.send_command("V"), p.send_command("EM,1,1")
    p.data_to_send()
    p.receive_data(b"OK\r\nEBBv13_and_above EB Firmware Version 2.8.1\r\nOK\r\n")
    ev = p.events_received()
    assert [type(e).__name__ for e in ev] == ["Other", "Version", "Ack"]
    assert ev[1].id == v and ev[2] == Ack(em, "EM,1,1")


def test_at_most_a_window_of_commands_is_in_flight():
    p = EbbProtocol(window=3)
    for k in range(5):
        p.send_command(f"SM,10,{k},0")
    assert p.data_to_send().count(b"\r") == 3 and p.data_to_send() == b""
    p.receive_data(b"OK\r")
    p.receive_data(b"\n")
    assert p.data_to_send() == b"SM,10,3,0\r"
    with pytest.raises(EbbProtocolError):
        p.send_command("SM,1,1,1\rSM,1,1,1")


# ---- motion -----------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0, 290), st.floats(0, 210)), min_size=2, max_size=12, unique=True),
    st.floats(5, 220),  # up to the fastest feed a diagonal allows at 80 steps/mm
)
def test_planned_moves_end_on_the_path_end_within_the_board_limits(points, v):
    xy = np.array(points)
    moves = plan_polyline(xy, v, 1000.0, 0.02, 80.0)
    total = np.array([0, 0]) + np.sum([m[1:] for m in moves], axis=0) if moves else np.zeros(2)
    start, end = motor_steps(xy[[0, -1]], 80.0)
    assert (start + total == end).all()  # rounding never accumulates
    for ms, da, db in moves:
        assert ms >= 1
        assert max(abs(da), abs(db)) * 1000 / ms <= 25000
        # never faster than asked, but for rounding: a step per motor, a millisecond of clock
        dx, dy = carriage_mm(np.array([[da, db]]), 80.0)[0]
        assert np.hypot(dx, dy) <= v * (ms + 1) / 1000 + 2 / 80


def test_a_long_line_speeds_up_cruises_and_slows_down():
    moves = plan_polyline(np.array([[0.0, 0.0], [200.0, 0.0]]), 100.0, 1000.0, 0.02, 80.0)
    speeds = np.array([abs(da) / 80 / (ms / 1000) for ms, da, _ in moves])
    assert speeds[0] < 20 and speeds[-1] < 20  # from rest, to rest
    assert speeds.max() == pytest.approx(100.0, rel=0.02)
    peak = int(np.argmax([ms for ms, _, _ in moves]))  # the cruise is one long move
    assert (np.diff(speeds[: peak + 1]) >= -1).all() and (np.diff(speeds[peak:]) <= 1).all()
    # trapezoid time: 0.1 s up, 0.1 s down, 190 mm at 100 mm/s
    assert sum(ms for ms, _, _ in moves) == pytest.approx(2100, abs=3)


def test_corexy_kinematics_round_trip():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [12.5, 7.25]])
    steps = motor_steps(xy, 80.0)
    assert steps[1].tolist() == [800, 800] and steps[2].tolist() == [800, -800]
    assert np.allclose(carriage_mm(steps, 80.0), xy, atol=1 / 80)


def test_feeds_too_fast_for_the_board_are_refused():
    fast = PROFILE.__class__(**{**PROFILE.__dict__, "feed_travel": 20000.0})
    plan = Plan(fast, [PlanPath(np.array([[10.0, 10]]), None, (0, 0, 0), -1, (0,))], [], None)
    with pytest.raises(ProfileError, match="steps/s on a diagonal"):
        to_ebb(plan)


# ---- simulator ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "command, message",
    [
        ("SM,0,10,10", "!8 Err: SM: duration 0 ms outside 1..16777215"),
        ("SM,10,300,0", "!8 Err: SM: axis1 step rate > 25K steps/second"),
        ("SM,10,x,0", "!8 Err: SM: parameters must be integers: 10,x,0"),
        ("SM", "!8 Err: SM takes 2 to 3 parameters, got 0"),
        ("SP,2,100", "!8 Err: SP: value must be 0 or 1, got 2"),
        ("G1X10", "!8 Err: Unknown command 'G1X10:'"),
    ],
)
def test_the_simulator_refuses_malformed_commands(command, message):
    sim = EbbSim()
    sim.receive(command.encode() + b"\r", 0.0)
    sim.advance(1.0)
    out = b"".join(d for _, d in sim.take_output()).decode()
    assert out == message + "\r\n"
    assert sim.segments == [] and (sim.a, sim.b) == (0, 0)


def test_the_simulator_queues_one_move_behind_the_running_one():
    sim = EbbSim(parse_time=0.001)
    sim.receive(b"SM,100,800,800\rSM,100,800,800\rSM,100,800,800\r", 0.0)
    sim.advance(0.05)
    oks = [t for t, d in sim.take_output() if d == b"OK\r\n"]
    assert len(oks) == 2  # the third waits for the slot
    sim.advance(0.5)
    later = [t for t, d in sim.take_output()]
    assert later and later[0] == pytest.approx(0.101, abs=1e-6)  # when the first move ended
    assert sim.position_mm() == (30.0, 0.0)
    assert [round(s.t1 - s.t0, 6) for s in sim.segments] == [0.1, 0.1, 0.1]


# ---- estimate ---------------------------------------------------------------------------


def star_plan(n: int = 40) -> Plan:
    rng = np.random.default_rng(7)
    paths, steps = [], []
    for i in range(n):
        c = rng.uniform([30, 30], [270, 190])
        a = np.linspace(0, 2 * np.pi, int(rng.integers(2, 30)))
        r = rng.uniform(0.5, 25)
        xy = c + r * np.column_stack([np.cos(a), np.sin(a)])
        paths.append(PlanPath(xy, None, (0, 0, 0), -1, (i,)))
        steps.append(Step("draw", i))
    return Plan(PROFILE, paths, steps, None)


@pytest.mark.parametrize("latency", [0.004, 0.016, 0.05])
def test_the_estimate_matches_the_simulated_board(latency):
    prof = PROFILE.__class__(**{**PROFILE.__dict__, "latency": latency})
    plan = star_plan()
    plan.profile = prof
    prog = to_ebb(plan)
    simulated = cosimulate_ebb(EbbRun(plan, prog), EbbSim(80.0), prof.baud, latency)
    assert estimate_ebb(prog, prof) == pytest.approx(simulated, rel=0.05)


def drawn_length_per_path(plan: Plan, segments) -> np.ndarray:
    """Pen-down length (mm) drawn per planned path, each pen-down run given to the path that
    starts nearest its first point."""
    starts = np.array([p.xy[0] for p in plan.paths])
    out = np.zeros(len(plan.paths))
    owner = -1
    down = False
    for s in segments:
        if s.touch and not down:
            owner = int(np.argmin(np.linalg.norm(starts - np.array(s.start[:2]), axis=1)))
        if s.touch:
            out[owner] += float(np.hypot(s.end[0] - s.start[0], s.end[1] - s.start[1]))
        down = s.touch
    return out


def test_resume_after_a_drop_at_ten_random_moments_redraws_no_finished_stroke():
    from simulators.ebb_sim import EbbFaults

    plan = star_plan(30)
    prog = to_ebb(plan)
    planned = np.array([p.length for p in plan.paths])
    rng = np.random.default_rng(11)
    for drop in rng.integers(prog.header_lines + 2, len(prog.lines) - 2, 10):
        sim = EbbSim(80.0, EbbFaults(drop_at_command=int(drop) + 1))  # +1: the V handshake
        first = EbbRun(plan, prog)
        cosimulate_ebb(first, sim, PROFILE.baud, PROFILE.latency)
        assert first.result.status == "disconnected"
        sim.advance(sim.now + 60.0)  # the board runs what it has queued, then rests
        assert sim.idle
        cut = len(sim.segments)
        before = drawn_length_per_path(plan, sim.segments)
        sim.reconnect()
        second = EbbRun(plan, prog, first.last_finished_step + 1, first.last_line)
        cosimulate_ebb(second, sim, PROFILE.baud, PROFILE.latency)
        assert second.result is not None and second.result.status == "finished", drop
        after = drawn_length_per_path(plan, sim.segments[cut:])
        finished = before >= planned - 0.05
        assert after[finished & (planned > 0)].max(initial=0) == 0, f"drop at {drop}: redrawn"
        total = before + after
        assert (total >= planned - 0.05).all()  # and everything is drawn
        assert sim.pen_up and sim.position_mm() == (0.0, 0.0)


def test_the_as_plotted_marks_of_an_ebb_program_are_the_plan():
    from devices.medium import program_marks

    plan = star_plan(20)
    prog = to_ebb(plan)
    marks = program_marks(prog, PROFILE)
    planned = sum(p.length for p in plan.paths)
    assert marks.length_mm() == pytest.approx(planned, abs=0.05 * len(plan.paths))
    assert len(set(marks.run.tolist())) == len(plan.paths)  # one pen-down run per path
    # every mark's ends lie on a planned segment, within the steps' rounding
    a = np.vstack([p.xy[:-1] for p in plan.paths if len(p.xy) > 1])
    b = np.vstack([p.xy[1:] for p in plan.paths if len(p.xy) > 1])
    for q in (marks.start[:, :2], marks.end[:, :2]):
        ab = b - a
        along = np.einsum("qij,ij->qi", q[:, None] - a[None], ab)
        t = np.clip(along / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
        d = np.linalg.norm(q[:, None] - (a[None] + t[..., None] * ab[None]), axis=2).min(1)
        assert d.max() <= 0.05
