"""A generated world before it is a file: its path, arena, obstacles and parameters, the shapes its
families build it from (walls as boxes along segments, walls with gaps), and its TOML text.

Numbers are written rounded to the millimetre (angles to a thousandth of a degree) in one fixed
format, so the same layout always gives the same bytes, and the file is measured as written.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bus_schemas.scenario import RobotSpec

Point = tuple[float, float]
WALL_M = 0.2  # thickness of every wall the families build


@dataclass(frozen=True)
class Robot:
    """What the families need of the robot: its size and speed (the scenario's [robot] defaults)."""

    radius_m: float = RobotSpec().radius_m
    max_v_mps: float = RobotSpec().max_v_mps

    @property
    def diameter_m(self) -> float:
        return 2.0 * self.radius_m


@dataclass(frozen=True)
class Draw:
    """A family's draws for one attempt: the difficulty, jittered per parameter, and the attempt's generator."""

    difficulty: float
    rng: np.random.Generator
    robot: Robot
    jitter: float = 0.1  # each parameter's level is the difficulty plus a uniform draw of +- this, clipped

    def level(self) -> float:
        """The difficulty plus this parameter's jitter, in [0, 1]."""
        return min(max(self.difficulty + float(self.rng.uniform(-self.jitter, self.jitter)), 0.0), 1.0)

    def lerp(self, easy: float, hard: float) -> float:
        """A parameter from its value at difficulty 0 (``easy``) to its value at 1 (``hard``)."""
        return easy + (hard - easy) * self.level()

    def uniform(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def sign(self) -> int:
        return 1 if self.rng.random() < 0.5 else -1

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)


@dataclass
class Layout:
    """One world: its path (start at the first vertex, goal at the last), arena and obstacles, with the
    family's parameters that made it (recorded in the file's header)."""

    description: str
    path: list[Point]
    bounds: tuple[float, float, float, float]
    static: list[dict[str, Any]] = field(default_factory=list)
    moving: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    time_limit_s: float = 120.0


def box(x: float, y: float, size_x: float, size_y: float, yaw_deg: float = 0.0) -> dict[str, Any]:
    return {"shape": "box", "x": x, "y": y, "size": [size_x, size_y], "yaw_deg": yaw_deg}


def cylinder(x: float, y: float, radius: float) -> dict[str, Any]:
    return {"shape": "cylinder", "x": x, "y": y, "size": [radius]}


def wall(a: Sequence[float], b: Sequence[float], thickness: float = WALL_M) -> dict[str, Any]:
    """A box whose long axis runs from a to b (its centre line), ``thickness`` thick."""
    (ax, ay), (bx, by) = a, b
    length = math.hypot(bx - ax, by - ay)
    return box((ax + bx) / 2.0, (ay + by) / 2.0, length, thickness, math.degrees(math.atan2(by - ay, bx - ax)))


def wall_with_gaps(centre: Point, along: Point, span: tuple[float, float], gaps: Sequence[tuple[float, float]],
                   thickness: float = WALL_M) -> list[dict[str, Any]]:
    """The boxes of a straight wall through ``centre`` in the unit direction ``along``, from ``span[0]``
    to ``span[1]`` [m] along it, less each gap (centre along the wall, width) [m]."""
    cx, cy = centre
    ux, uy = along
    cuts = sorted((s - w / 2.0, s + w / 2.0) for s, w in gaps)
    boxes, s = [], span[0]
    for lo, hi in [*cuts, (span[1], span[1])]:
        if lo - s > 1e-6:
            boxes.append(wall((cx + s * ux, cy + s * uy), (cx + lo * ux, cy + lo * uy), thickness))
        s = max(s, hi)
    return boxes


def offset_polyline(points: np.ndarray, offset: float) -> np.ndarray:
    """The polyline moved ``offset`` [m] to its left (negative: right), corners mitred."""
    d = np.diff(points, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    normals = np.stack([-d[:, 1], d[:, 0]], axis=1)
    out = [points[0] + offset * normals[0]]
    for k in range(1, len(points) - 1):
        m = normals[k - 1] + normals[k]
        m /= np.linalg.norm(m)
        out.append(points[k] + m * (offset / float(m @ normals[k])))
    out.append(points[-1] + offset * normals[-1])
    return np.array(out)


def rotate(points: Sequence[Point], about: Point, angle_deg: float) -> list[Point]:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    ox, oy = about
    return [(ox + c * (x - ox) - s * (y - oy), oy + s * (x - ox) + c * (y - oy)) for x, y in points]


# ---- TOML ---------------------------------------------------------------------------------------


def number(x: float, places: int = 3) -> str:
    """x rounded to ``places`` decimals, written the one way (``1.5``, ``-0.25``, ``3.0``, never ``-0.0``)."""
    text = f"{round(float(x), places) + 0.0:.{places}f}".rstrip("0")
    text = text + "0" if text.endswith(".") else text
    return "0.0" if text in ("-0.0", "0.0") else text


def value(v: Any, key: str = "") -> str:
    """One TOML value: numbers as :func:`number` (degrees to 3 decimals too), lists, strings, booleans."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float | np.floating):
        return number(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(value(x, key) for x in v) + "]"
    raise TypeError(f"no TOML form for {key} = {v!r}")


def _table(header: str, entries: dict[str, Any]) -> list[str]:
    return ["", header, *(f"{k} = {value(v, k)}" for k, v in entries.items())]


def render(name: str, layout: Layout, robot: Robot) -> str:
    """The scenario file's body (no header): one fixed order of tables and keys."""
    (x0, y0), (x1, y1) = layout.path[0], layout.path[1]
    lines = [f"name = {value(name)}", f"description = {value(layout.description)}"]
    lines += _table("[path]", {"vertices": layout.path, "spacing_m": 0.25})
    heading = math.degrees(math.atan2(y1 - y0, x1 - x0))
    lines += _table("[robot]", {"start": layout.path[0], "start_heading_deg": heading, "radius_m": robot.radius_m,
                                "max_v_mps": robot.max_v_mps})
    lines += _table("[arena]", {"bounds": list(layout.bounds)})
    lines += _table("[sim]", {"time_limit_s": layout.time_limit_s})
    for entry in layout.static:
        lines += _table("[[static]]", entry)
    for entry in layout.moving:
        lines += _table("[[moving]]", entry)
    return "\n".join(lines) + "\n"
