"""The live hub: documents edited together over websockets, on one port, one asyncio process.

The parts, from the protocol outward to the sockets (each knows only those above it):

- :mod:`events.live.session`: a connection's ``Limits`` and protocol state (``Session``).
- :mod:`events.live.core`: the sans-I/O protocol core. ``handle(message, session) ->
  (effects, replies)`` decides every reply and effect.
- :mod:`events.live.messages`: every message the hub sends (welcome, event, duplicate,
  history, regions, presence, resync, errors), built from values the I/O layer hands in;
  :mod:`events.live.encoding` encodes the engine values they carry.
- :mod:`events.live.commit`: a document's :class:`~events.live.commit.Committer`: intents
  queued, applied and appended together (group commit, through
  :meth:`events.live_document.LiveDocument.commit`, the one commit path), then published.
- :mod:`events.live.channel`: a client's bounded send queue, and a document's channel (its
  subscribers, what was published; it composes the document's Committer).
- :mod:`events.live.documents`: the open documents (open, create, close when idle, follow
  other processes' appends, :mod:`events.live.fanout`).
- :mod:`events.live.detail`: the Detail slider's scale (the λ and the paths at each position);
- :mod:`events.live.routes` and :mod:`events.live.intake`: the HTTP side (h11 intake, routes),
  with :mod:`events.live.exports` (the SVG, stroke-list and G-code downloads).
- :mod:`events.live.settings`: :class:`~events.live.settings.HubSettings`, what a hub may be
  set to; the server hands it to the parts above.
- :mod:`events.live.memory`: how the process gives memory back (glibc).
- :mod:`events.live.server`: :class:`~events.live.server.HubServer`: the websocket handler,
  which carries out core's effects, composed with the documents and the routes.

Public API: ``HubServer`` (server), ``HubSettings``, its ``DEFAULTS`` and ``LOCAL_ORIGINS``
(settings: every default of the hub, in one place), ``Limits`` (session). The package imports
nothing itself, so that importing a constant does not load websockets and the engine.
"""
