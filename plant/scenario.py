"""Scenarios: the world, the robot, the sensor and the task of an episode, as frozen dataclasses.

Loaded from TOML files (``cosim run --scenario FILE``) or by name from the built-ins in
``plant/scenarios/``. Every key is validated on load; an error names the file, the key and the fix.
The fully resolved scenario travels in the ``reset`` message as a plain map (:meth:`Scenario.to_dict`)
and is validated again by the plant (:meth:`Scenario.from_dict`), so a run is reproducible from its
log alone. README.md documents every key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

Point = tuple[float, float]


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the source, the key and what is wrong."""


@dataclass(frozen=True)
class PathSpec:
    vertices: tuple[Point, ...] = ((0.0, 0.0), (10.0, 0.0))  # polyline [m]
    spacing_m: float = 0.25  # resampled into equally spaced points


@dataclass(frozen=True)
class RobotSpec:
    start: tuple[float, float] = (0.0, 0.0)  # [m]
    start_heading_deg: float = 0.0
    radius_m: float = 0.2
    max_v_mps: float = 0.5
    max_w_radps: float = 1.5
    max_acc_v_mps2: float = 1.0
    max_acc_w_radps2: float = 4.0
    dynamics: str = "kinematic"  # kinematic | wheeled


@dataclass(frozen=True)
class SensorSpec:
    rays: int = 32
    fov_deg: float = 360.0  # centred on the heading
    max_range_m: float = 3.0  # from the robot centre
    height_m: float = 0.1
    noise_std_m: float = 0.0
    dropout: float = 0.0  # probability a ray reads max_range_m


@dataclass(frozen=True)
class SimSpec:
    control_dt_s: float = 0.1  # one lock-step
    physics_hz: float = 240.0
    time_limit_s: float = 120.0
    goal_radius_m: float = 0.25
    end_on_collision: bool = True


@dataclass(frozen=True)
class ArenaSpec:
    bounds: tuple[float, float, float, float] = (-2.0, -5.0, 12.0, 5.0)  # xmin, ymin, xmax, ymax [m]
    wall_height_m: float = 0.5


@dataclass(frozen=True)
class StaticObstacle:
    shape: str = "cylinder"  # box | cylinder
    x: float = 0.0
    y: float = 0.0
    size: tuple[float, ...] = (0.3,)  # cylinder: (radius,), box: (size_x, size_y) [m]
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class RandomStatic:
    count: int = 0
    min_size_m: float = 0.2  # radius or half side
    max_size_m: float = 0.5
    keep_clear_m: float = 1.0  # around the start and the goal
    path_clear_m: float = 2.0  # first metres of the path kept free


@dataclass(frozen=True)
class Scenario:
    name: str = "unnamed"
    description: str = ""
    path: PathSpec = PathSpec()
    robot: RobotSpec = RobotSpec()
    sensor: SensorSpec = SensorSpec()
    sim: SimSpec = SimSpec()
    arena: ArenaSpec = ArenaSpec()
    static: tuple[StaticObstacle, ...] = ()
    random_static: RandomStatic = RandomStatic()

    @property
    def substeps(self) -> int:
        return round(self.sim.control_dt_s * self.sim.physics_hz)

    def to_dict(self) -> dict[str, Any]:
        """A plain, msgpack- and JSON-able map that :meth:`from_dict` reads back to an equal scenario."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Any, source: str = "scenario") -> Scenario:
        return _build(cls, data, source, "")

    def with_overrides(self, **sections: dict[str, Any]) -> Scenario:
        """A copy with some keys of some sections replaced, validated like a file."""
        data = self.to_dict()
        for section, values in sections.items():
            data[section] = {**data[section], **values}
        return Scenario.from_dict(data, source="command line")


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# ---- validation ---------------------------------------------------------------------------------

_CHOICES = {"dynamics": ("kinematic", "wheeled"), "shape": ("box", "cylinder")}
_POSITIVE = {
    "spacing_m", "radius_m", "max_v_mps", "max_w_radps", "max_acc_v_mps2", "max_acc_w_radps2",
    "fov_deg", "max_range_m", "control_dt_s", "physics_hz", "time_limit_s", "goal_radius_m",
    "wall_height_m", "min_size_m", "max_size_m", "rays",
}
_NON_NEGATIVE = {"noise_std_m", "dropout", "keep_clear_m", "path_clear_m", "count", "height_m"}


def _fail(source: str, key: str, problem: str) -> ScenarioError:
    return ScenarioError(f"{source}: key '{key}' {problem}")


def _number(value: Any, source: str, key: str, integer: bool = False) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        return_type = type(value).__name__
        raise _fail(source, key, f"must be {kind}, got {return_type} {value!r}")
    if integer:
        if isinstance(value, float) and not value.is_integer():
            raise _fail(source, key, f"must be an integer, got {value!r}")
        return int(value)
    if not math.isfinite(value):
        raise _fail(source, key, f"must be finite, got {value!r}")
    return float(value)


def _points(value: Any, source: str, key: str, width: int | None) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise _fail(source, key, f"must be an array, got {type(value).__name__}")
    if width is None:  # a flat tuple of numbers
        return tuple(_number(v, source, f"{key}[{i}]") for i, v in enumerate(value))
    out = []
    for i, item in enumerate(value):
        if not isinstance(item, (list, tuple)) or len(item) != width:
            raise _fail(source, f"{key}[{i}]", f"must be an array of {width} numbers, e.g. [1.0, 2.0]")
        out.append(tuple(_number(v, source, f"{key}[{i}][{j}]") for j, v in enumerate(item)))
    return tuple(out)


def _build(cls: type, data: Any, source: str, prefix: str) -> Any:
    where = prefix.rstrip(".") or "top level"
    if not isinstance(data, dict):
        raise _fail(source, where, f"must be a table, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise _fail(
            source, prefix + unknown[0], f"is not known here; known keys: {', '.join(sorted(fields))}"
        )
    values: dict[str, Any] = {}
    for name in fields:
        if name not in data:
            continue
        key, raw = prefix + name, data[name]
        default = getattr(cls(), name)
        if dataclasses.is_dataclass(default):
            values[name] = _build(type(default), raw, source, key + ".")
        elif name == "static":
            if not isinstance(raw, (list, tuple)):
                raise _fail(source, key, "must be an array of tables ([[static]] in TOML)")
            values[name] = tuple(
                _build(StaticObstacle, item, source, f"{key}[{i}].") for i, item in enumerate(raw)
            )
        elif name == "vertices":
            values[name] = _points(raw, source, key, 2)
        elif isinstance(default, tuple):
            values[name] = _points(raw, source, key, None)
        elif isinstance(default, bool):
            if not isinstance(raw, bool):
                raise _fail(source, key, f"must be true or false, got {raw!r}")
            values[name] = raw
        elif isinstance(default, str):
            if not isinstance(raw, str):
                raise _fail(source, key, f"must be a string, got {raw!r}")
            if name in _CHOICES and raw not in _CHOICES[name]:
                raise _fail(source, key, f"must be one of {', '.join(_CHOICES[name])}, got {raw!r}")
            values[name] = raw
        else:
            values[name] = _number(raw, source, key, integer=isinstance(default, int))
        value = values[name]
        if name in _POSITIVE and not value > 0:
            raise _fail(source, key, f"must be > 0, got {value}")
        if name in _NON_NEGATIVE and value < 0:
            raise _fail(source, key, f"must be >= 0, got {value}")
    obj = cls(**values)
    _check_object(obj, source, prefix)
    return obj


def _check_object(obj: Any, source: str, prefix: str) -> None:
    if isinstance(obj, PathSpec):
        if len(obj.vertices) < 2:
            raise _fail(source, prefix + "vertices", "needs at least 2 points")
        for i in range(1, len(obj.vertices)):
            if math.dist(obj.vertices[i - 1], obj.vertices[i]) < 1e-9:
                raise _fail(source, f"{prefix}vertices[{i}]", "repeats the previous vertex")
    elif isinstance(obj, RobotSpec):
        if len(obj.start) != 2:
            raise _fail(source, prefix + "start", "must be [x_m, y_m]")
    elif isinstance(obj, SensorSpec):
        if obj.fov_deg > 360.0:
            raise _fail(source, prefix + "fov_deg", f"must be <= 360, got {obj.fov_deg}")
        if obj.dropout > 1.0:
            raise _fail(source, prefix + "dropout", f"is a probability, must be <= 1, got {obj.dropout}")
        if obj.rays > 4096:
            raise _fail(source, prefix + "rays", f"must be <= 4096, got {obj.rays}")
    elif isinstance(obj, ArenaSpec):
        if len(obj.bounds) != 4 or obj.bounds[2] <= obj.bounds[0] or obj.bounds[3] <= obj.bounds[1]:
            raise _fail(source, prefix + "bounds", "must be [xmin, ymin, xmax, ymax] with xmax > xmin, ymax > ymin")
    elif isinstance(obj, StaticObstacle):
        need = 1 if obj.shape == "cylinder" else 2
        if len(obj.size) != need or min(obj.size) <= 0:
            example = "[radius_m]" if need == 1 else "[size_x_m, size_y_m]"
            raise _fail(source, prefix + "size", f"of a {obj.shape} must be {example} with positive numbers")
    elif isinstance(obj, RandomStatic):
        if obj.max_size_m < obj.min_size_m:
            raise _fail(source, prefix + "max_size_m", "must be >= min_size_m")
    elif isinstance(obj, Scenario):
        sub = obj.sim.control_dt_s * obj.sim.physics_hz
        if abs(sub - round(sub)) > 1e-6 or round(sub) < 1:
            raise _fail(
                source, "sim.control_dt_s",
                f"times sim.physics_hz must be a whole number of substeps, got {sub:g}",
            )
        xmin, ymin, xmax, ymax = obj.arena.bounds
        for name, (x, y) in [("robot.start", obj.robot.start)] + [
            (f"path.vertices[{i}]", v) for i, v in enumerate(obj.path.vertices)
        ]:
            if not (xmin < x < xmax and ymin < y < ymax):
                raise _fail(source, name, f"({x}, {y}) lies outside arena.bounds {list(obj.arena.bounds)}")


# ---- loading ------------------------------------------------------------------------------------


def builtin_names() -> list[str]:
    folder = resources.files("plant") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load(name_or_file: str) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    path = Path(name_or_file)
    if name_or_file in builtin_names():
        text = (resources.files("plant") / "scenarios" / f"{name_or_file}.toml").read_text()
        source = f"scenario {name_or_file}"
    elif path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {path} does not exist")
        text, source = path.read_text(), str(path)
    else:
        raise ScenarioError(
            f"unknown scenario {name_or_file!r}: use one of {', '.join(builtin_names())} or a .toml file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from err
    data.setdefault("name", path.stem if source == str(path) else name_or_file)
    return Scenario.from_dict(data, source)


def describe(name: str) -> str:
    return load(name).description
