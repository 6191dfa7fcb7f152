"""Simulated plotters, byte for byte on each board's wire protocol, for tests and demos.

They share nothing with ``devices/`` but the protocol. The modules, from the board's core
outward to the link:

- :mod:`simulators.clock`: simulated time for a board whose state changes at known moments;
- :mod:`simulators.toolpath`: the tool's path every board records, and when the tool touches;
- the boards, without I/O: :mod:`simulators.grbl` (GRBL 1.1, a package), :mod:`simulators.ebb_sim`
  (EiBotBoard), :mod:`simulators.dobot_sim` (Dobot Magician, its arm's geometry in
  :mod:`simulators.dobot_arm`);
- the links: :mod:`simulators.pty` (a real pseudo-terminal, with the baud rate modelled) and
  :mod:`simulators.tcp` (a loopback ``socket://`` port);
- :mod:`simulators.render`: the recorded tool path as a PNG.

Public API: import from the modules above; the package imports nothing itself.
"""
