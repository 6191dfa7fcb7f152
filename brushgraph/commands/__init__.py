"""The ``brushgraph`` sub-commands, one module each, registered by :mod:`brushgraph.cli`.

Each command module below has ``register(subparsers)`` (the modules a long one is split into
have not), and imports the engine inside its commands, not at the top, since every command
builds every parser:

- :mod:`brushgraph.commands.vectorize`: ``vectorize`` and ``inspect`` (image -> SVG);
- :mod:`brushgraph.commands.paint`: ``paint`` (image -> brush strokes, PNG, SVG);
- :mod:`brushgraph.commands.store`: the event log (new, apply, docs, history, replay, ...),
  its commands in ``store_write`` (new, apply, import) and ``store_read`` (docs, history,
  replay, verify, export), what they share in ``store_common``;
- :mod:`brushgraph.commands.serve`: ``serve`` and ``run-default`` (the live hub);
- :mod:`brushgraph.commands.plot`: ``plot``, ``profiles`` and ``simulate`` (devices and
  simulators), the hard copy of each kind of input in ``plot_input``, ``simulate`` itself in
  ``plot_simulate``.

Public API: each module's ``register(subparsers)``; the rest is the commands' own.
"""
