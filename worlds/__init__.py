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

from worlds.generator import (
    FAMILIES,
    HEADER_FIELDS,
    GeneratedWorld,
    WorldError,
    generate,
    parse_header,
    read_header,
    world_name,
    write,
)
from worlds.measures import MEASURE_NAMES, Measures, measure_scenario

__all__ = ["FAMILIES", "HEADER_FIELDS", "MEASURE_NAMES", "GeneratedWorld", "Measures", "WorldError", "generate",
           "measure_scenario", "parse_header", "read_header", "world_name", "write"]
