"""Emitting a plan for a machine that draws with one pen and cannot pause (EBB, Dobot)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from devices.plan import Plan
from devices.profiles import ProfileError


def emit_draw_steps(
    plan: Plan, lines: list, draw: Callable[[np.ndarray], None], machine: str
) -> list[tuple[int, int]]:
    """Emit each step of ``plan`` with ``draw(xy)`` ((N, 2) bed mm), which appends the step's
    commands to ``lines``; returns each step's (first, last) index in ``lines``. A step that
    needs a pause (a pen change, a dip) is a :class:`ProfileError` naming the ``machine``."""
    step_lines = []
    for step in plan.steps:
        if step.kind != "draw":
            raise ProfileError(
                f"{plan.profile.source}: the {machine} adapter draws with one pen; a "
                f"{step.kind!r} step needs a machine that can pause for it"
            )
        first = len(lines)
        draw(plan.paths[step.index].xy)
        step_lines.append((first, len(lines) - 1))
    return step_lines
