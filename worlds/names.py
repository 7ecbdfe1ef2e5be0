"""What the command line needs of the generator before it runs: the family names and the error
(``cosim`` builds every command's parser at start-up, before numpy and the generator load)."""

from __future__ import annotations

FAMILY_NAMES = ("passage", "corridor", "doorway", "clutter", "crossing", "crowd", "trap")


class WorldError(ValueError):
    """Bad arguments to the generator, or a header that cannot be read."""
