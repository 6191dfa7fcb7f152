"""A fingerprint of the simulated GRBL board's behaviour, for changing its code without
changing what it does: ``python -m bench.grbl_trace [RUNS]`` drives ``RUNS`` (default 400)
seeded runs of the board (good programs; random and malformed lines and ``$`` commands;
injected faults, holds, resets and reconnects) and prints one sha256 over every output chunk
with its time, every recorded segment, state and counter, and the number of segments. Equal
hashes before and after a change: the board answered and moved the same, byte for byte."""

import hashlib
import random
import sys

from simulators.grbl import Faults, GrblSim
from simulators.toolpath import Contact

WORDS = (
    "G0 G1 G2 G3 G4 G10 G17 G20 G21 G28 G28.1 G30 G30.1 G53 G54 G55 G59 G59.1 G90 G91 "
    "G92 G94 G7 M0 M2 M3 M4 M5 M8 M30 M99 N10 N-1 N1.5"
).split()
AX = "X Y Z F S P L I J K R Q".split()
SYS = (
    "$X $H $$ $G $# $C $I $J=G91X1F100 $J=X2Y3 $J=G1X1F10 $J=X1F100Q $110=5000 $20=1 "
    "$22=1 $0=2 $999=1 $11=-1 $Z $130=50 $22=0 $20=0"
).split()


def rand_line(r):
    if r.random() < 0.12:
        return r.choice(SYS)
    parts = []
    for _ in range(r.randint(0, 3)):
        parts.append(r.choice(WORDS))
    for _ in range(r.randint(0, 4)):
        k = r.choice(AX)
        v = r.choice([r.uniform(-30, 30), r.randint(-5, 40), r.uniform(0, 3), 0])
        parts.append(f"{k}{v:.3f}" if isinstance(v, float) else f"{k}{v}")
    if r.random() < 0.05:
        parts.append("(comment)")
    if r.random() < 0.03:
        parts.append("X" * 90)
    if r.random() < 0.03:
        parts.append("#@")
    return " ".join(parts)


def good_program(r):
    lines = ["G21 G90", "G1 F1200", "M3 S500"]
    x = y = 0.0
    for _ in range(r.randint(20, 80)):
        c = r.random()
        x, y = r.uniform(-20, 20), r.uniform(-20, 20)
        if c < 0.6:
            lines.append(f"G1 X{x:.3f} Y{y:.3f} Z{r.choice([0, -0.5, 1, 2]):.2f}")
        elif c < 0.7:
            lines.append(f"G0 X{x:.3f} Y{y:.3f}")
        elif c < 0.8:
            lines.append(f"G2 X{x:.3f} Y{y:.3f} R{r.uniform(5, 40):.2f}")
        elif c < 0.85:
            lines.append(f"G3 X{x:.3f} Y{y:.3f} I{r.uniform(-5, 5):.2f} J{r.uniform(-5, 5):.2f}")
        elif c < 0.9:
            lines.append(f"G4 P{r.uniform(0, 0.2):.3f}")
        elif c < 0.93:
            lines.append(f"M{r.choice([3, 5])} S{r.choice([0, 30, 90])}")
        elif c < 0.96:
            lines.append(
                r.choice(
                    [
                        "G92 X0 Y0",
                        "G10 L2 P2 X1 Y1",
                        "G10 L20 P0 X0",
                        "G55",
                        "G54",
                        "G28 X0",
                        "G30.1",
                        "G28.1",
                        "G91 G1 X1",
                        "G90",
                    ]
                )
            )
        else:
            lines.append(r.choice(["M0", "M2", "$G", "$#", "?"]))
    return lines


def run(seed, h, out):
    r = random.Random(seed)
    kind = seed % 4
    faults = Faults()
    case = seed % 7
    if case == 1:
        faults.drop_after_line = r.randint(3, 30)
    elif case == 2:
        faults.error_on_line = r.randint(3, 30)
    elif case == 3:
        faults.alarm_on_line = r.randint(3, 30)
        faults.alarm_code = r.choice([1, 2])
    elif case == 4:
        faults.freeze_on_line = r.randint(3, 30)
    elif case == 5:
        faults.hold_never_completes = True
    settings = {}
    if seed % 5 == 1:
        settings = {22: 1, 20: 1, 130: 30, 131: 30, 132: 10}
    elif seed % 5 == 2:
        settings = {110: 3000, 120: 100, 11: 0.05}
    contact = Contact(servo_down=30) if seed % 3 == 2 else Contact(paper_z=0.0)
    sim = GrblSim(settings=settings, faults=faults, contact=contact, homing=(seed % 6 == 0) or None)
    lines = good_program(r) if kind < 2 else [rand_line(r) for _ in range(r.randint(10, 60))]
    t = 0.0
    for ln in lines:
        t += r.choice([0.0005, 0.003, 0.02, 0.2])
        data = (ln + "\n").encode()
        if r.random() < 0.1:
            data += r.choice([b"?", b"!", b"~", b"?", b"\x18", b"!?~"])
        sim.receive(data, t)
        if r.random() < 0.05 and sim.link_down:
            sim.reconnect(reset=r.random() < 0.7)
        if r.random() < 0.3:
            sim.advance(t + r.uniform(0, 0.5))
            t = sim.now
        for tt, d in sim.take_output():
            h.update(f"{tt!r}{d!r}".encode())
        h.update(
            repr(
                (sim.state, sim.pos, sim.alarm, sim.position(), sim.idle, sim.next_event())
            ).encode()
        )
    for k in range(200):
        nxt = sim.next_event()
        if nxt is None or nxt == float("inf"):
            break
        sim.advance(nxt)
        if k % 17 == 3:
            sim.receive(b"~?", sim.now)
    for tt, d in sim.take_output():
        h.update(f"{tt!r}{d!r}".encode())
    h.update(repr(sim.segments).encode())
    h.update(repr(sim.drawn_segments()).encode())
    h.update(
        repr(
            (
                sim.errors,
                sim.alarms,
                sim.dropped_bytes,
                sim.overflows,
                sim.max_rx_used,
                sim.max_planner_used,
                sim.lines_received,
                sim.wcs,
                sim.g28,
                sim.g30,
                sim.g92,
                sorted(vars(sim.modal).items()),
                sim.settings,
                sim.discarded_resets,
                sim.check_mode,
                sim.now,
            )
        ).encode()
    )
    out.append(len(sim.segments))


def main(runs: int = 400) -> None:
    h = hashlib.sha256()
    out = []
    for seed in range(runs):
        run(seed, h, out)
    print(h.hexdigest(), sum(out))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 400)
