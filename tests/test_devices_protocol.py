"""The sans-I/O GRBL protocol: character counting, acknowledgements, messages, status rate."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from devices.grbl_protocol import (
    RX_USABLE,
    Ack,
    Alarm,
    Error,
    GrblProtocol,
    ProtocolError,
    Reset,
    Setting,
    Status,
    parse_status,
)

BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"


def ready(mode="count") -> GrblProtocol:
    p = GrblProtocol(mode=mode)
    p.soft_reset()
    assert p.data_to_send() == b"\x18"
    p.receive_data(BANNER)
    assert p.data_to_send() == b"?"  # a banner is trusted only after a status reply
    p.receive_data(b"<Idle|MPos:0.000,0.000,0.000|Bf:15,127|FS:0,0>\r\n")
    assert p.ready
    p.events_received()
    return p


line_text = st.text(alphabet="GXYZF0123456789.-", min_size=1, max_size=40)


@settings(max_examples=100, deadline=None)
@given(st.lists(line_text, min_size=1, max_size=80), st.lists(st.integers(0, 3), max_size=200))
def test_character_counting_never_overfills_the_receive_buffer(lines, acks):
    p = ready()
    for line in lines:
        p.send_line(line)
    sent = bytearray()
    acked = 0
    for n in acks + [1] * len(lines):
        sent += p.data_to_send()
        # bytes GRBL holds = sent bytes of lines not yet acknowledged
        done = b"".join(s.encode() + b"\n" for s in lines[:acked])
        assert len(sent) - len(done) <= RX_USABLE
        for _ in range(n):
            if acked < len(sent.split(b"\n")) - 1:
                p.receive_data(b"ok\r\n")
                acked += 1
    assert bytes(sent) == b"".join(s.encode() + b"\n" for s in lines)
    ev = [e for e in p.events_received() if isinstance(e, Ack)]
    assert [e.id for e in ev] == list(range(len(ev)))


def test_send_response_keeps_one_line_in_flight():
    p = ready("send-response")
    for i in range(3):
        p.send_line(f"G1X{i}F100")
    assert p.data_to_send() == b"G1X0F100\n"
    assert p.data_to_send() == b""
    p.receive_data(b"ok\r\n")
    assert p.data_to_send() == b"G1X1F100\n"


def test_dollar_commands_are_sent_alone():
    p = ready()
    p.send_line("G0X1")
    p.send_line("$110=5000")
    p.send_line("G0X2")
    assert p.data_to_send() == b"G0X1\n"  # the setting waits for the buffer to empty
    p.receive_data(b"ok\r\n")
    assert p.data_to_send() == b"$110=5000\n"
    assert p.data_to_send() == b""  # and nothing follows it until it is acknowledged
    p.receive_data(b"ok\r\n")
    assert p.data_to_send() == b"G0X2\n"


def test_errors_and_alarms_carry_grbl_message_texts():
    p = ready()
    p.send_line("G1X5")
    p.send_line("G5")
    p.data_to_send()
    p.receive_data(b"error:22\r\nerror:20\r\nALARM:1\r\n[MSG:Reset to continue]\r\n")
    ev = p.events_received()
    assert isinstance(ev[0], Error) and ev[0].id == 0 and ev[0].line == "G1X5"
    assert ev[0].message == "Feed rate has not yet been set or is undefined."
    assert ev[1].message == "Unsupported or invalid g-code command found in block."
    assert isinstance(ev[2], Alarm) and ev[2].message.startswith("Hard limit triggered.")
    assert "error:22 Feed rate has not yet been set" in str(ev[0])


def test_a_banner_loses_lines_in_flight():
    p = ready()
    p.send_line("G0X1")
    p.send_line("G0X2")
    p.data_to_send()
    p.receive_data(b"ok\r\n" + BANNER)
    ev = p.events_received()
    assert isinstance(ev[-1], Reset) and ev[-1].lost == (1,)
    assert p.in_flight == 0 and not p.ready


def test_status_parsing_and_rate_limit():
    s = parse_status("<Hold:0|MPos:1.500,-2.000,3.000|Bf:12,96|FS:500,30|Ln:7>")
    assert (s.state, s.substate, s.mpos, s.planner_free, s.rx_free, s.feed, s.line_number) == (
        "Hold",
        0,
        (1.5, -2.0, 3.0),
        12,
        96,
        500.0,
        7,
    )
    p = ready()
    sent = [t / 100 for t in range(0, 300) if p.query_status(t / 100)]
    gaps = [b - a for a, b in zip(sent, sent[1:], strict=False)]
    assert min(gaps) >= 0.2 - 1e-9 and len(sent) == 15  # 5 Hz over 3 s
    p.receive_data(b"$110=6000.000\r\n<Idle|WPos:0.000,0.000,0.000|Bf:15,127|FS:0,0>\r\n")
    ev = p.events_received()
    assert ev[0] == Setting(110, "6000.000") and isinstance(ev[1], Status)


def test_bad_lines_are_refused_before_sending():
    p = ready()
    with pytest.raises(ProtocolError):
        p.send_line("G0X1?")
    with pytest.raises(ProtocolError):
        p.send_line("G1" + "X1" * 60)
    with pytest.raises(ProtocolError):
        p.send_line("G0\nG1")


def test_resume_point_follows_progress_and_resumed_starts(tmp_path):
    from devices.jobs import FileJobLog, JobNotFound

    log = FileJobLog(tmp_path / "j.jsonl")
    last_lines = [4, 9, 14, 19, 24]  # five steps
    job = log.new_job_id("a" * 64)
    log.started(job, "pen-z", 25, "a" * 64, options={"start_step": 0})
    assert log.resume_point(job, last_lines) == 0
    log.progress(job, 9, 1)  # step 1 finished
    log.finished(job, "aborted", "disconnected")
    assert log.resume_point(job, last_lines) == 2
    job2 = log.new_job_id("a" * 64)
    assert job2 != job
    log.started(job2, "pen-z", 25, "a" * 64, resume_from_line=10, options={"start_step": 2})
    log.finished(job2, "aborted", "disconnected")  # dropped again before any progress
    assert log.resume_point(job2, last_lines) == 2
    with pytest.raises(JobNotFound):
        log.resume_point("nope", last_lines)
