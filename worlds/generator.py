"""(family, difficulty, seed) -> a solvable scenario file with its measures in the header.

An attempt draws a layout from the family with a generator seeded by (family, difficulty, seed,
attempt), writes it as TOML, loads that through the scenario's own validation, and keeps it when a
free route joins start and goal at t = 0 (:mod:`worlds.grid`); otherwise the next attempt draws
again. So the same arguments give the same bytes, and every file is measured as it is written.

The header is a block of comment lines, each ``# key = value`` in TOML, between the marker line
:data:`MARKER` and the first line that is not a comment; the scenario schema never sees it.
"""

from __future__ import annotations

import math
import tomllib
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bus_schemas.errors import ScenarioError
from bus_schemas.scenario import Scenario
from worlds.dynamic_families import PACE_S, crossing, crowd, doorway
from worlds.grid import make_grid, shortest_route
from worlds.layout import Draw, Layout, Robot, number, render, value
from worlds.measures import MEASURE_NAMES, Measures, measure
from worlds.names import FAMILY_NAMES, WorldError
from worlds.static_families import clutter, corridor, passage, trap

FAMILIES: dict[str, Callable[[Draw], Layout]] = {
    "passage": passage, "corridor": corridor, "doorway": doorway, "clutter": clutter,
    "crossing": crossing, "crowd": crowd, "trap": trap,
}
assert tuple(FAMILIES) == FAMILY_NAMES
MARKER = "# cosim world (cosim worlds): family, difficulty, seed and measures; see worlds/measures.py"
HEADER_FIELDS = ("family", "difficulty", "seed", "attempt", *MEASURE_NAMES)  # every file's header has these
MAX_ATTEMPTS = 40


@dataclass(frozen=True)
class GeneratedWorld:
    family: str
    difficulty: float
    seed: int
    attempt: int  # how many layouts were drawn and rejected (no free route) before this one
    toml: str  # the whole file: header and scenario
    scenario: Scenario
    measures: Measures
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return world_name(self.family, self.difficulty, self.seed)


def world_name(family: str, difficulty: float, seed: int) -> str:
    return f"{family}_d{difficulty:.2f}_s{seed:04d}"


def check_args(family: str, difficulty: float, seed: int) -> tuple[str, float, int]:
    """(family, difficulty rounded to 0.01, seed), or WorldError naming what is wrong."""
    if family not in FAMILIES:
        raise WorldError(f"unknown family {family!r}: use one of {', '.join(FAMILIES)}")
    if isinstance(difficulty, bool) or not isinstance(difficulty, int | float) or not 0.0 <= difficulty <= 1.0:
        raise WorldError(f"difficulty must be a number in [0, 1], got {difficulty!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise WorldError(f"seed must be a whole number >= 0, got {seed!r}")
    return family, round(float(difficulty), 2), seed


def _generator(family: str, difficulty: float, seed: int, attempt: int) -> np.random.Generator:
    entropy = [zlib.crc32(family.encode()), int(round(difficulty * 100)), seed, attempt]
    return np.random.default_rng(np.random.SeedSequence(entropy))


def _load(text: str, name: str) -> Scenario:
    try:
        return Scenario.from_dict(tomllib.loads(text), source=f"generated world {name}")
    except ScenarioError as err:  # a family drew something the schema refuses: a bug here, not the user's
        raise RuntimeError(f"the generator wrote an invalid scenario: {err}") from err


def time_limit_s(route_length_m: float, robot: Robot) -> float:
    """2.5 times the time to drive the route at top speed plus 40 s, in whole tens, at most PACE_S."""
    return min(PACE_S, 10.0 * math.ceil((2.5 * route_length_m / robot.max_v_mps + 40.0) / 10.0))


def header(family: str, difficulty: float, seed: int, attempt: int, measures: Measures,
           params: dict[str, Any]) -> str:
    lines = [MARKER, f"# family = {value(family)}", f"# difficulty = {number(difficulty, 2)}",
             f"# seed = {seed}", f"# attempt = {attempt}"]
    lines += [f"# {k} = {number(v, 4)}" for k, v in measures.as_dict().items()]
    lines += [f"# param_{k} = {value(v, k)}" for k, v in params.items()]
    return "\n".join(lines) + "\n\n"


def generate(family: str, difficulty: float, seed: int) -> GeneratedWorld:
    """The world of ``family`` at ``difficulty`` (in [0, 1], rounded to 0.01) and ``seed``: deterministic,
    valid and solvable. Raises WorldError for bad arguments."""
    family, difficulty, seed = check_args(family, difficulty, seed)
    robot, name = Robot(), world_name(family, difficulty, seed)
    for attempt in range(MAX_ATTEMPTS):
        layout = FAMILIES[family](Draw(difficulty, _generator(family, difficulty, seed, attempt), robot))
        sc = _load(render(name, layout, robot), name)
        grid = make_grid(sc)
        route = shortest_route(sc, grid)
        if route is None:
            continue
        m = measure(sc, route, grid)
        layout.time_limit_s = time_limit_s(m.route_length_m, robot)
        body = render(name, layout, robot)
        text = header(family, difficulty, seed, attempt, m, layout.params) + body
        return GeneratedWorld(family, difficulty, seed, attempt, text, _load(body, name), m, dict(layout.params))
    raise RuntimeError(f"no solvable {family} world at difficulty {difficulty} and seed {seed} "
                       f"in {MAX_ATTEMPTS} attempts")


def write(world: GeneratedWorld, directory: str | Path) -> Path:
    """Write the world as ``<directory>/<name>.toml`` (the directory made if need be); its path."""
    path = Path(directory) / f"{world.name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(world.toml.encode("utf-8"))
    return path


def parse_header(text: str, source: str = "text") -> dict[str, Any]:
    """The header fields of a world file's text, flat: HEADER_FIELDS, then ``param_<name>`` of its family."""
    lines = text.splitlines()
    if not lines or lines[0] != MARKER:
        raise WorldError(f"{source} has no world header (its first line is not {MARKER!r})")
    body = []
    for line in lines[1:]:
        if not line.startswith("# "):
            break
        body.append(line[2:])
    try:
        fields = tomllib.loads("\n".join(body))
    except tomllib.TOMLDecodeError as err:
        raise WorldError(f"{source}: the world header is not valid: {err}") from err
    missing = [k for k in HEADER_FIELDS if k not in fields]
    if missing:
        raise WorldError(f"{source}: the world header lacks {', '.join(missing)}")
    return fields


def read_header(path: str | Path) -> dict[str, Any]:
    """The header fields of a world file (:func:`parse_header`): columns for a results table."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise WorldError(f"cannot read world file {path}: {err}") from err
    return parse_header(text, str(path))
