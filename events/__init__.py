"""Events: every edit of a document as a validated, stored, replayable event.

The modules, in data flow order (an event in -> checked -> applied -> stored -> replayed ->
served):

- :mod:`events.schema`: validation of every event and the JSON Schema export
  (``events/schema.json``), over :mod:`events.payloads`, one payload definition per event
  type;
- :mod:`events.batch`: a batch of events applied in order on a State through the engine,
  before anything is stored;
- :mod:`events.store`: the append-only, hash-chained log of every document (SQLite or
  PostgreSQL);
- :mod:`events.replay`: a document's State as a fold of its log, snapshots, the audit check;
- :mod:`events.live_document`: an open document (``LiveDocument``) and its one commit path;
- :mod:`events.live`: the live hub (websockets and HTTP on one port).

Public API: import from the modules above (:mod:`events.store` re-exports its own). The
package imports nothing itself, so that importing the schema does not load SQLAlchemy.
"""
