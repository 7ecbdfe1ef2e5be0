"""The shared layer's errors: one base, a subclass per kind of failure.

- :class:`BusError`: anything the shared layer raises on purpose.
  - :class:`SchemaError`: a message or a scenario that does not match its schema (one line naming
    the field or key and what is wrong). Also a :class:`ValueError`.
    - :class:`ScenarioError`: a scenario that cannot be used; the line starts with its source
      (a file name, ``reset message``, ``command line``).
  - ``bus_runtime.transport.TransportError`` (the bus runtime's, on this base): a zenoh session that
    cannot be opened or configured.
"""

from __future__ import annotations


class BusError(Exception):
    """Base of the shared layer's errors."""


class SchemaError(BusError, ValueError):
    """A message or scenario that does not match its schema (the message says which key and why)."""


class ScenarioError(SchemaError):
    """A scenario that cannot be used; the message names the source, the key and what is wrong."""
