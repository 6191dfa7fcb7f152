"""The simulated GRBL board in simulated time: buffer, parser, planner, motion, faults."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulators.grbl import Faults, GrblSim


def replies(sim: GrblSim) -> list[str]:
    text = b"".join(d for _, d in sim.take_output()).decode()
    return [x for x in text.replace("\r", "").split("\n") if x]


def run_lines(sim: GrblSim, lines: list[str], t: float = 0.0) -> float:
    """Send one line at a time, waiting for its answer (send-response), in simulated time."""
    for line in lines:
        sim.receive(line.encode() + b"\n", t)
        while True:
            out = replies(sim)
            if any(r == "ok" or r.startswith("error") for r in out):
                break
            nxt = sim.next_event()
            assert nxt is not None, f"no answer to {line!r}"
            t = max(t, nxt)
            sim.advance(t)
    return t


def finish(sim: GrblSim, t: float) -> float:
    while (nxt := sim.next_event()) is not None:
        t = max(t, nxt)
        sim.advance(t)
    return t


def test_banner_then_a_single_move_takes_the_trapezoid_time():
    sim = GrblSim(settings={110: 6000, 111: 6000, 120: 500, 121: 500})
    assert "Grbl 1.1h ['$' for help]" in replies(sim)
    t = run_lines(sim, ["G21G90", "G1X100F3000"])
    t_end = finish(sim, t)
    # 50 mm/s, 500 mm/s²: 0.1 s up and 0.1 s down (2.5 mm each), 95 mm cruise in 1.9 s
    seg = sim.segments[-1]
    assert seg.t1 - seg.t0 == pytest.approx(0.2 + 1.9, rel=1e-6)
    assert sim.pos == pytest.approx([100.0, 0.0, 0.0])
    assert t_end >= seg.t1


def test_overflowing_the_receive_buffer_corrupts_lines():
    sim = GrblSim(line_time=0.0025)
    replies(sim)
    # 200 lines blasted at once (no character counting): the ring holds 127 bytes
    blast = b"".join(f"G1X{i % 50}.25Y{i % 37}.5F2000\n".encode() for i in range(200))
    sim.receive(blast, 0.0)
    finish(sim, 0.0)
    assert sim.dropped_bytes > 0 and sim.max_rx_used == 127
    out = replies(sim)
    # lines lost bytes: fewer answers than lines, or lines run together into errors
    assert out.count("ok") < 200


def test_planner_holds_fifteen_blocks_and_ok_waits_for_room():
    sim = GrblSim()
    replies(sim)
    t = 0.0
    oks = 0
    for i in range(20):
        sim.receive(f"G1X{(i + 1) * 5}F600\n".encode(), t)
        sim.advance(t + 0.01)  # parse it
        t += 0.01
        oks += replies(sim).count("ok")
    assert sim.max_planner_used == 15
    assert oks < 20  # the last lines wait for the planner
    finish(sim, t)
    assert replies(sim).count("ok") == 20 - oks


def test_feed_hold_stops_then_cycle_start_resumes():
    sim = GrblSim(settings={120: 100, 121: 100})
    replies(sim)
    t = run_lines(sim, ["G1X100F1200"])
    sim.advance(t + 0.5)
    sim.receive(b"!", t + 0.5)
    t = finish(sim, t + 0.5)
    sim.receive(b"?", t)
    assert replies(sim)[-1].startswith("<Hold:0|")
    x_hold = sim.pos[0]
    assert 0 < x_hold < 100
    sim.receive(b"~", t)
    finish(sim, t)
    assert sim.pos[0] == pytest.approx(100.0)


def test_reset_in_motion_raises_alarm_3_and_locks_until_unlock():
    sim = GrblSim()
    replies(sim)
    t = run_lines(sim, ["G1X100F600"])
    sim.advance(t + 0.3)
    sim.receive(b"\x18", t + 0.3)
    out = replies(sim)
    assert out[0] == "ALARM:3" and "[MSG:'$H'|'$X' to unlock]" in out
    run_lines(sim, ["G0X0"], t + 0.4)
    assert sim.errors[-1][1] == 9  # locked out
    run_lines(sim, ["$X"], t + 0.5)
    assert not sim.alarm


def test_gcode_errors():
    sim = GrblSim()
    replies(sim)
    codes = []
    for line in ["G1X5", "G7", "G0G1X1", "X1X2", "G4", "$999=1", "G1X1F-5"]:
        run_lines(sim, [line])
        codes.append(sim.errors[-1][1])
    assert codes == [22, 20, 21, 25, 28, 3, 4]


def test_dwell_answers_after_the_planner_drained():
    sim = GrblSim()
    replies(sim)
    sim.receive(b"G1X50F3000\nG4P0\n", 0.0)
    ok_times = []
    t = 0.0
    while (nxt := sim.next_event()) is not None:
        t = max(t, nxt)
        sim.advance(t)
        ok_times += [tt for tt, d in sim.take_output() if d == b"ok\r\n"]
    move_end = sim.segments[-1].t1
    assert len(ok_times) == 2
    assert ok_times[0] < 0.1 < move_end  # the move's ok comes once it is planned
    assert ok_times[1] >= move_end  # the dwell's once the move is done


def test_injected_faults():
    sim = GrblSim(faults=Faults(error_on_line=2, alarm_on_line=4))
    replies(sim)
    run_lines(sim, ["G0X1", "G0X2"])
    assert sim.errors == [(2, 20)]
    run_lines(sim, ["G0X3"])
    sim.receive(b"G0X4\n", 10.0)
    finish(sim, 10.0)
    out = replies(sim)
    assert "ALARM:1" in out and "[MSG:Reset to continue]" in out
    sim.receive(b"\x18", 20.0)
    assert "[MSG:'$H'|'$X' to unlock]" in replies(sim)


def test_servo_contact_and_path_record():
    from simulators.toolpath import Contact

    sim = GrblSim(contact=Contact(servo_down=30))
    replies(sim)
    run_lines(sim, ["G21G90", "G0X10", "M3S30", "G1X20F1000", "M3S50", "G0X0"])
    finish(sim, 100)
    drawn = sim.drawn_segments()
    assert len(drawn) == 1 and drawn[0].start[0] == 10 and drawn[0].end[0] == 20
    assert math.isclose(sim.pos[0], 0.0)


def test_bytes_arriving_during_an_eeprom_write_are_lost():
    sim = GrblSim(eeprom_time=0.05)
    replies(sim)
    # a settings write and the next line in one burst: the line's bytes arrive while the
    # board writes EEPROM and are dropped, which is why the host sends `$` lines alone
    sim.receive(b"$110=5000\n", 0.0)
    sim.advance(0.01)
    sim.receive(b"G0X5\n", 0.01)
    finish(sim, 0.01)
    assert sim.settings[110] == 5000 and sim.dropped_bytes == 5
    assert replies(sim) == ["ok"] and sim.pos[0] == 0.0


_GCODE_CHARS = "GMXYZFSPLIJKRNT0123456789.-+ ()$=;#"
_WORD = st.builds(
    "{}{}".format,
    st.sampled_from("GGGMXYZFSPLIJKRN"),
    st.sampled_from(["0", "1", "2", "3", "4", "-1", "0.5", "0.001", "10", "20", "28", "30",
                     "54", "59.1", "90", "91", "92", "100", "1000"]),
)  # fmt: skip
_VALUE = st.sampled_from(["0", "0.001", "1", "-1", "5"])
_MOVE = st.builds(
    lambda g, axes, arc, feed: g + "".join(axes) + "".join(arc) + feed,
    st.sampled_from(["G0", "G1", "G2", "G3", ""]),
    st.lists(st.builds("{}{}".format, st.sampled_from("XYZ"), _VALUE), max_size=3),
    st.lists(st.builds("{}{}".format, st.sampled_from("IJR"), _VALUE), max_size=2),
    st.sampled_from(["", "F100"]),
)
_LINE = st.one_of(
    _MOVE,
    st.lists(_WORD, max_size=6).map("".join),
    st.text(alphabet=_GCODE_CHARS, max_size=40),
)


@settings(max_examples=400, deadline=None)
@given(lines=st.lists(_LINE, max_size=8), homing=st.booleans())
def test_every_line_gets_exactly_one_answer_and_nothing_raises(lines, homing):
    """Whatever a host sends (well-formed or not: arcs back to their start, zero radii, stray
    words), the board answers each line once, with ok or error:N, as GRBL does, and the
    simulator itself never fails."""
    sim = GrblSim(homing=homing)
    replies(sim)
    for line in lines:
        sim.receive(line.encode() + b"\n", sim.now)
        answers = []
        for _ in range(10_000):
            answers += [r for r in replies(sim) if r == "ok" or r.startswith("error:")]
            if answers:
                break
            nxt = sim.next_event()
            if nxt is None or nxt == math.inf:
                break
            sim.advance(nxt)
        if sim.locked_for_reset:  # a hard limit: GRBL answers nothing until a reset
            sim.receive(b"\x18", sim.now)
            replies(sim)
            continue
        assert len(answers) == 1, (line, answers)
        code = answers[0][6:]
        assert answers[0] == "ok" or (code.isdigit() and 1 <= int(code) <= 38), answers
