"""World generator: families of parameterised, solvable scenario files, measured after BARN.

``generate(family, difficulty, seed)`` turns a family (:data:`FAMILIES`: passage, corridor,
doorway, clutter, crossing, crowd, trap), a difficulty in [0, 1] and a seed into a
:class:`GeneratedWorld`: the TOML text of a scenario (``.toml``), loaded through the scenario's
own validation (``.scenario``), and its difficulty measures (``.measures``,
:mod:`worlds.measures` defines each). The same arguments give the same bytes. Every world has,
at t = 0, a free route the robot's diameter plus 5 cm wide from start to goal (:mod:`worlds.grid`);
a draw without one is rejected and drawn again from the next seed of the attempt sequence.

``write(world, directory)`` writes ``<family>_d<difficulty>_s<seed>.toml``; the file's header
comments record family, difficulty, seed, attempt, the measures and the family's parameters, and
``read_header(path)`` reads them back as a flat dict. ``cosim worlds`` (:mod:`worlds.cli`) is the
command line. This package imports only ``bus_schemas`` and numpy (matplotlib when plotting).
"""

import importlib
from typing import Any

_HOME = {  # name -> the module that defines it; loaded on first use (PEP 562), not with the package
    **dict.fromkeys(("FAMILIES", "HEADER_FIELDS", "GeneratedWorld", "generate", "parse_header", "read_header",
                     "world_name", "write"), "generator"),
    **dict.fromkeys(("MEASURE_NAMES", "Measures", "measure_scenario"), "measures"),
    **dict.fromkeys(("FAMILY_NAMES", "WorldError"), "names"),
}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'worlds' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"worlds.{home}"), name)
    globals()[name] = value
    return value
