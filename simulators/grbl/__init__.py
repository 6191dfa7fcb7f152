"""A GRBL-1.1-like plotter in simulated time, without I/O (:class:`GrblSim`).

The modules, from the board inward:

- :mod:`simulators.grbl.board`: the board (:class:`GrblSim`): the serial receive ring,
  real-time bytes, the parser's timing and waits, resets, injected faults, the status report
  and the recorded path;
- :mod:`simulators.grbl.system`: the ``$`` commands: unlock, homing, reports, check mode,
  jogging, setting writes;
- :mod:`simulators.grbl.gcode`: G-code lines: moves, arcs, dwells, spindle, program end and
  pause, work coordinates;
- :mod:`simulators.grbl.machine`: the state those layers share, the motion plumbing, feed
  hold and cycle start, and the alarms;
- :mod:`simulators.grbl.parser`: a line's words, modal state and GRBL's error codes;
- :mod:`simulators.grbl.planner`: the motion state: queued blocks, the running one, holds;
- :mod:`simulators.grbl.motion`: planner blocks, junction speeds, trapezoids, holds and arcs;
- :mod:`simulators.grbl.settings`: the ``$`` settings, their defaults and checks.

Public API: :class:`GrblSim`, :class:`Faults` and :data:`BANNER` (the board's greeting).
"""

from simulators.grbl.board import BANNER, Faults, GrblSim

__all__ = ["BANNER", "Faults", "GrblSim"]
