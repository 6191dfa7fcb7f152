"""The ``brushgraph`` sub-commands, one module each, registered by :mod:`brushgraph.cli`.

Each module has ``register(subparsers)``, and imports the engine inside its commands, not at
the top, since every command builds every parser:

- :mod:`brushgraph.commands.vectorize`: ``vectorize`` and ``inspect`` (image -> SVG);
- :mod:`brushgraph.commands.paint`: ``paint`` (image -> brush strokes, PNG, SVG);
- :mod:`brushgraph.commands.store`: the event log (new, apply, docs, history, replay, ...);
- :mod:`brushgraph.commands.serve`: ``serve`` and ``run-default`` (the live hub);
- :mod:`brushgraph.commands.plot`: ``plot``, ``profiles`` and ``simulate`` (devices and
  simulators).

Public API: each module's ``register(subparsers)``; the rest is the commands' own.
"""
