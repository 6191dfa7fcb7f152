"""Clients of the brushgraph hub; they speak only the wire protocol (docs/protocol.md).

- :mod:`clients.python`: a small async Python client (``clients/python/client.py``);
- ``clients/web``: the browser editor (plain JavaScript modules, served by the hub).

Public API: that of :mod:`clients.python`; this package imports nothing itself.
"""
