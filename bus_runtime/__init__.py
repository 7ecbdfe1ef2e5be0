"""The bus runtime: what a participant needs to be on the bus, beside ``bus_schemas/`` (what goes on it).

- :mod:`bus_runtime.transport`: each role's zenoh configuration (a file as written, flags over it),
  opening a session with a one-line :class:`~bus_runtime.transport.TransportError`, and the node
  shells' serving loop.
- :mod:`bus_runtime.inbox`: zenoh callbacks into one ordered queue read by a participant's main thread.

Nothing here is imported by the package itself: ``cosim run`` starts its participants before zenoh loads.
"""
