"""Which lines a GRBL plot streams: the program's, or for a resumed plot a preamble and the
program from the resumed step on, each tagged with the plan step it ends and numbered as in the
G-code file, so a run can say what is drawn and name the line the board refused.
"""

from __future__ import annotations

from devices.gcode import Program, resume_program
from devices.plan import Plan


def tagged_lines(
    plan: Plan, program: Program, start_step: int
) -> tuple[list[tuple[str, int]], list[int]]:
    """The lines to stream from plan step ``start_step`` on, each with the plan step it ends
    (-1: none), and each line's number in the G-code file (1-based; 0: the resume preamble)."""
    if start_step == 0:
        lines = program.lines
        ends = {last: k for k, (_, last) in enumerate(program.step_lines)}
        tagged = [(line, ends.get(i, -1)) for i, line in enumerate(lines)]
        return tagged, [i + 1 for i in range(len(lines))]
    lines = resume_program(plan, program, start_step)
    # the resumed lines are a preamble, then program lines from the step's first on
    first = program.step_lines[start_step][0]
    pre = len(lines) - (len(program.lines) - first)
    ends = {
        last - first + pre: k for k, (_, last) in enumerate(program.step_lines) if k >= start_step
    }
    tagged = [(line, ends.get(i, -1)) for i, line in enumerate(lines)]
    return tagged, [first + i - pre + 1 if i >= pre else 0 for i in range(len(lines))]
