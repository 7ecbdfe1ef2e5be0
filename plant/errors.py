"""The plant's errors: one base, a subclass per kind.

- :class:`PlantError`: anything the plant raises on purpose.
  - :class:`WorldStateError`: a world used out of order (stepped before ``reset``, or after ``close``).
  - ``plant.node.Abort``: the episode cannot go on; the message is the reason recorded in ``end``.

A scenario the plant cannot build (a random layout that cannot be placed, say) raises the shared
layer's ``bus_schemas.ScenarioError``, as any other invalid scenario does.
"""

from __future__ import annotations


class PlantError(Exception):
    """Base of the plant's errors."""


class WorldStateError(PlantError):
    """A world used out of order: before reset(), or after close()."""
