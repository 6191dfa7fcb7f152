"""The motion state of a simulated GRBL board: the planner's queued blocks, the block running,
the tool's position and feed holds. :mod:`simulators.grbl.motion` computes; this keeps the
state. Times in s of simulated time, lengths in machine mm, speeds in mm/s."""

from __future__ import annotations

import math
from collections.abc import Callable

from simulators.grbl.motion import (
    Block,
    Point,
    distance_at,
    exit_sqr,
    hold_stop,
    make_block,
    point_at,
    schedule,
)

#: records a straight piece of tool motion: (start, end, t0, t1, line, spindle_s)
Recorder = Callable[[Point, Point, float, float, int, "int | None"], None]


class Planner:
    """``blocks``: the queued blocks, oldest first; ``running``: the block in motion (planned
    when it starts, backwards from a stop at the end of what is queued then); ``hold``: a feed
    hold, ``hold_done`` once the tool stopped (at ``hold_until``). Every piece of motion goes to
    ``record``. A block of line ``faults.freeze_on_line`` never progresses (``frozen``)."""

    def __init__(self, settings: dict[int, float], faults, record: Recorder):
        self.settings = settings
        self.faults = faults
        self.record = record
        self.pos = [0.0, 0.0, 0.0]
        self.frozen = False
        self.max_used = 0
        self.clear()

    def clear(self) -> None:
        """Empty, at rest, no hold (the board booted)."""
        self.blocks: list[Block] = []
        self.running: Block | None = None
        self.v_now = 0.0
        self.hold = False
        self.hold_done = False
        self.hold_until = 0.0

    def used(self) -> int:
        """Planner blocks in use, the running one included."""
        return len(self.blocks) + (self.running is not None)

    def planned_end(self) -> Point:
        """Where the tool is once everything planned has run."""
        if self.blocks:
            return self.blocks[-1].end
        if self.running is not None:
            return self.running.end
        return tuple(self.pos)

    def make_block(self, start, end, rapid: bool, feed, line: int, spindle_s) -> Block | None:
        """The block from ``start`` to ``end`` after what is planned (see
        :func:`~simulators.grbl.motion.make_block`)."""
        prev = self.blocks[-1] if self.blocks else self.running
        return make_block(start, end, rapid, feed, self.settings, prev, line, spindle_s)

    def queue(self, block: Block, now: float) -> bool:
        """Plan ``block`` after the others; True when the running block was re-planned for it
        (and must be started again)."""
        self.blocks.append(block)
        self.max_used = max(self.max_used, self.used())
        return self.replan(now)

    def start(self, now: float) -> bool:
        """Start the next block if nothing runs and no hold stops it; whether one started."""
        if self.running is not None or not self.blocks or self.hold:
            return False
        blk = self.blocks.pop(0)
        schedule(blk, self.v_now, exit_sqr(self.blocks, blk, self.v_now, blk.length), now)
        self.running = blk
        if self.faults.freeze_on_line is not None and blk.line == self.faults.freeze_on_line:
            self.frozen = True
            blk.t_end = math.inf
        return True

    def replan(self, now: float) -> bool:
        """A block arrived: if the queue now allows the running block a faster exit, cut it
        where the tool is and queue the rest first (GRBL updates the executing block's profile
        the same way); True when it did, and the rest must be started."""
        blk = self.running
        if blk is None or self.hold:
            return False
        s, v = self.distance(blk, now)
        rest = blk.length - s
        if rest < 1e-6:
            return False
        if exit_sqr(self.blocks, blk, v, rest) <= blk.v_exit**2 + 1e-9:
            return False
        p = point_at(blk, s)
        self.record(blk.start, p, blk.t_start, now, blk.line, blk.spindle_s)
        self.pos = list(p)
        self.running = None
        self.v_now = v
        self.blocks.insert(0, blk.rest_from(p, rest, blk.entry_max_sqr))
        return True

    def distance(self, blk: Block, t: float) -> tuple[float, float]:
        """Distance along the block and speed at time t (a frozen machine does not move)."""
        if self.frozen and blk is self.running:
            return 0.0, 0.0
        return distance_at(blk, t)

    def position(self, t: float) -> Point:
        blk = self.running
        if blk is None:
            return tuple(self.pos)
        s, _ = self.distance(blk, t)
        return point_at(blk, s)

    def finish(self) -> None:
        """The running block reached its end."""
        blk = self.running
        self.record(blk.start, blk.end, blk.t_start, blk.t_end, blk.line, blk.spindle_s)
        self.pos = list(blk.end)
        self.v_now = blk.v_exit
        self.running = None
        if not self.blocks:
            self.v_now = 0.0

    def halt(self, now: float) -> None:
        """Stop dead where the tool is and forget the queue (reset, alarm, power loss)."""
        blk = self.running
        if blk is not None:
            s, _ = self.distance(blk, now)
            p = point_at(blk, s)
            self.record(blk.start, p, blk.t_start, now, blk.line, blk.spindle_s)
            self.pos = list(p)
        self.running = None
        self.frozen = False
        self.blocks = []
        self.v_now = 0.0

    def feed_hold(self, now: float) -> None:
        """Brake the running block to a stop (done at ``hold_until``) and keep the rest of it
        first in the queue, to run from a stop after the hold."""
        self.hold = True
        blk = self.running
        if blk is None:
            self.hold_done = True
            return
        s, v = self.distance(blk, now)
        t_stop, s_stop = hold_stop(blk, s, v)
        p_now = point_at(blk, s)
        p_stop = point_at(blk, s_stop)
        self.record(blk.start, p_now, blk.t_start, now, blk.line, blk.spindle_s)
        self.record(p_now, p_stop, now, now + t_stop, blk.line, blk.spindle_s)
        rest = blk.length - s_stop
        self.running = None
        self.pos = list(p_stop)
        self.v_now = 0.0
        if rest > 1e-9:
            self.blocks.insert(0, blk.rest_from(p_stop, rest, 0.0))
        if self.blocks:
            self.blocks[0].entry_max_sqr = 0.0
        self.hold_done = False
        self.hold_until = math.inf if self.faults.hold_never_completes else now + t_stop

    def release(self) -> bool:
        """End a completed hold (GRBL ignores a cycle start before); whether it ended."""
        if not self.hold or not self.hold_done:
            return False
        self.hold = False
        self.hold_done = False
        return True
