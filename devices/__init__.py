"""The machines: a stroke list or a drawing turned into a plotter's program, and plotting it.

The modules, in data flow order (stroke list -> paths in mm -> order -> plan -> program ->
estimate and preview -> stream):

- :mod:`devices.strokes`: reading and validating stroke lists (docs/strokes.md);
- :mod:`devices.profiles`: machine profiles (``devices/profiles/*.toml``), checked on load:
  the value in :mod:`devices.profile_model` (``Profile``, ``Pen``, ``Well``), the readers of
  its parts in :mod:`devices.profile_checks`, the tables in :mod:`devices.profile_tables`
  (``ProfileError``, the table reader);
- :mod:`devices.geometry`: image pixels to machine mm, simplification, the bed check;
- :mod:`devices.ordering`: the pen-up travel search (the order and direction of paths);
- :mod:`devices.plan`: the ordered machine paths with paint reloads (``Plan``), a brush's
  strokes split into one run per dip by :mod:`devices.dips`;
- :mod:`devices.hardcopy`: a drawing made for the machine's tool, and the whole hard copy;
- programs from a plan: :mod:`devices.gcode` (GRBL), :mod:`devices.ebb_adapter` with
  :mod:`devices.ebb_motion` (EiBotBoard), :mod:`devices.dobot_adapter` with
  :mod:`devices.arm` (Dobot Magician, its workspace), both one-pen machines that emit their
  draw steps through :mod:`devices.one_pen`;
- :mod:`devices.estimate`: a GRBL program's run time from the profile's feeds;
- :mod:`devices.medium` and :mod:`devices.preview`: what a program leaves on paper, drawn;
- :mod:`devices.adapter`: one interface per dialect (emit, estimate, plot) and
  :func:`~devices.adapter.adapter_for`;
- the sans-I/O protocol cores and runs: :mod:`devices.grbl_protocol` (messages in
  :mod:`devices.grbl_messages`, board settings checked by :mod:`devices.board_check`) driven
  by :mod:`devices.run` (the lines it streams from :mod:`devices.run_lines`);
  :mod:`devices.ebb_protocol` by :mod:`devices.ebb_run`; :mod:`devices.dobot_protocol` by
  :mod:`devices.dobot_run`; what the runs share in :mod:`devices.link_run` (their events and
  base) and :mod:`devices.link_events`;
- the I/O around them: :mod:`devices.streamer`, one serial loop (pyserial) for every run;
- :mod:`devices.jobs`: plot jobs in a log (progress, resume).

Public API: import from the modules above. The package imports nothing itself, so that
reading a profile does not load the ordering search, numba or pyserial.
"""
