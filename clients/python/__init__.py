"""The async Python client of the hub.

- :mod:`clients.python.client`: the connection (:class:`~clients.python.client.HubClient`:
  join, send strokes, follow diffs) and the REST calls
  (:func:`~clients.python.client.create_document`, :func:`~clients.python.client.download`,
  :func:`~clients.python.client.http_request`), with :class:`~clients.python.client.HubError`;
- :mod:`clients.python.mirror`: what the client knows of a document, without I/O: the Base's
  edge geometry (:class:`~clients.python.mirror.BaseGeometry`) and its mirror of the State
  (:class:`~clients.python.mirror.MirrorState`), both also importable from
  :mod:`clients.python.client`.

Public API: the names in ``clients.python.client.__all__``. The package imports nothing itself,
so importing it does not load websockets.
"""
