"""Scenarios: the world, the robot, the sensor and the task of an episode, as frozen dataclasses.

Loaded from TOML files (``cosim run --scenario FILE``) or by name from the built-ins in
``plant/scenarios/``. Every key is validated on load; an error names the file, the key and the fix.
The fully resolved scenario travels in the ``reset`` message as a plain map (:meth:`Scenario.to_dict`)
and is validated again by the plant (:meth:`Scenario.from_dict`), so a run is reproducible from its
log alone. README.md (section Scenarios) documents every key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from plant.obstacles import Shapes
from plant.path import arc_lengths as path_arc_lengths
from plant.path import point_at as path_point_at
from plant.path import project as path_project

Point = tuple[float, float]


WHEEL_WIDTH_M = 0.03  # of each wheel of the wheeled robot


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
    # wheeled mode only (plant/urdf/diffbot.urdf, rewritten to these dimensions)
    track_width_m: float = 0.3  # distance between the wheel contact points
    wheel_radius_m: float = 0.05
    max_wheel_torque_nm: float = 1.0  # motor torque limit of each wheel
    mass_kg: float = 5.0  # whole robot
    wheel_friction: float = 1.0  # lateral friction coefficient of the wheels (the caster has none)
    # odometry (both modes): white Gaussian noise on the reported pose, from the seed
    odometry_noise_std_m: float = 0.0
    odometry_noise_std_rad: float = 0.0


@dataclass(frozen=True)
class SensorSpec:
    rays: int = 32
    fov_deg: float = 360.0  # centred on the heading
    max_range_m: float = 3.0  # from the robot centre
    height_m: float = 0.1
    noise_std_m: float = 0.0
    dropout: float = 0.0  # probability a ray reads max_range_m
    mount_x_m: float = 0.0  # sensor origin in the robot frame (x forward, y left); ranges are from it
    mount_y_m: float = 0.0
    mount_yaw_deg: float = 0.0  # added to every ray angle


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
    min_gap_m: float = 0.5  # between the bounding circles of any two obstacles


@dataclass(frozen=True)
class MovingObstacle:
    """A moving cylinder; ``mode`` says how it moves (plant/obstacles.py)."""

    mode: str = "straight"  # straight | wander | waypoints | cross_path
    x: float = 0.0  # start [m] (straight, wander)
    y: float = 0.0
    radius_m: float = 0.3
    speed_mps: float = 0.3  # straight, wander, cross_path
    heading_deg: float = 0.0  # start heading (straight, wander)
    turn_rate_max_degps: float = 30.0  # wander: bound on the heading change per second
    waypoints: tuple[Point, ...] = ()  # waypoints: [[x_m, y_m], ...], visited at times_s
    times_s: tuple[float, ...] = ()
    cross_at_m: float = 5.0  # cross_path: where it crosses, as distance along the path [m]
    side: str = "right"  # cross_path: the side of the path (seen along its direction) it comes from
    lead_m: float = 1.0  # cross_path: reaches the path when a robot at max_v_mps would be this far before it


@dataclass(frozen=True)
class RandomMoving:
    count: int = 0
    mode: str = "wander"  # straight | wander
    min_radius_m: float = 0.2
    max_radius_m: float = 0.4
    min_speed_mps: float = 0.1
    max_speed_mps: float = 0.3
    turn_rate_max_degps: float = 30.0
    keep_clear_m: float = 1.5  # around the start and the goal
    path_clear_m: float = 2.0  # first metres of the path kept free at the start
    min_gap_m: float = 0.5  # at the start, from every other obstacle


@dataclass(frozen=True)
class MovingLimits:
    """The paper's section VI bounds on moving obstacles, checked on load."""

    speed_frac_max: float = 1.0  # speed <= speed_frac_max * robot.max_v_mps
    turn_rate_max_degps: float = 90.0  # bound on every turn_rate_max_degps
    allow_exceeding: bool = False  # true: skip both checks (an explicit opt-out)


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
    moving: tuple[MovingObstacle, ...] = ()
    random_moving: RandomMoving = RandomMoving()
    moving_limits: MovingLimits = MovingLimits()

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

OBSTACLE_HEIGHT_M = 0.5  # every obstacle is this tall; rays must pass below it
_CHOICES = {
    "dynamics": ("kinematic", "wheeled"),
    "shape": ("box", "cylinder"),
    "mode": ("straight", "wander", "waypoints", "cross_path"),
    "side": ("left", "right"),
}
_POSITIVE = {
    "spacing_m", "radius_m", "max_v_mps", "max_w_radps", "max_acc_v_mps2", "max_acc_w_radps2",
    "fov_deg", "max_range_m", "control_dt_s", "physics_hz", "time_limit_s", "goal_radius_m",
    "wall_height_m", "min_size_m", "max_size_m", "rays", "height_m", "track_width_m", "wheel_radius_m",
    "max_wheel_torque_nm", "mass_kg", "min_radius_m", "max_radius_m", "speed_frac_max",
}
_NON_NEGATIVE = {
    "noise_std_m", "dropout", "keep_clear_m", "path_clear_m", "count", "wheel_friction",
    "odometry_noise_std_m", "odometry_noise_std_rad", "speed_mps", "turn_rate_max_degps", "cross_at_m",
    "lead_m", "min_speed_mps", "max_speed_mps", "min_gap_m",
}
_TABLE_ARRAYS = {"static": StaticObstacle, "moving": MovingObstacle}
_POINT_LISTS = {"vertices", "waypoints"}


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
        elif name in _TABLE_ARRAYS:
            if not isinstance(raw, (list, tuple)):
                raise _fail(source, key, f"must be an array of tables ([[{name}]] in TOML)")
            values[name] = tuple(
                _build(_TABLE_ARRAYS[name], item, source, f"{key}[{i}].") for i, item in enumerate(raw)
            )
        elif name in _POINT_LISTS:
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
    """Checks within one table."""
    if isinstance(obj, PathSpec):
        if len(obj.vertices) < 2:
            raise _fail(source, prefix + "vertices", "needs at least 2 points")
        for i in range(1, len(obj.vertices)):
            if math.dist(obj.vertices[i - 1], obj.vertices[i]) < 1e-9:
                raise _fail(source, f"{prefix}vertices[{i}]", "repeats the previous vertex")
    elif isinstance(obj, RobotSpec):
        if len(obj.start) != 2:
            raise _fail(source, prefix + "start", "must be [x_m, y_m]")
        if obj.track_width_m / 2.0 + obj.wheel_radius_m > obj.radius_m + 1e-9:
            raise _fail(
                source, prefix + "track_width_m",
                f"puts the wheels outside the body: track_width_m / 2 + wheel_radius_m must be <= "
                f"radius_m ({obj.radius_m}), got {obj.track_width_m} / 2 + {obj.wheel_radius_m}",
            )
        if not 0.01 <= obj.wheel_radius_m <= 0.15:
            raise _fail(source, prefix + "wheel_radius_m", f"must be in [0.01, 0.15] m, got {obj.wheel_radius_m}")
        if obj.mass_kg < 0.5:
            raise _fail(
                source, prefix + "mass_kg", f"must be >= 0.5 kg (wheels and caster weigh 0.35), got {obj.mass_kg}"
            )
    elif isinstance(obj, SensorSpec):
        if obj.fov_deg > 360.0:
            raise _fail(source, prefix + "fov_deg", f"must be <= 360, got {obj.fov_deg}")
        if obj.dropout > 1.0:
            raise _fail(source, prefix + "dropout", f"is a probability, must be <= 1, got {obj.dropout}")
        if obj.rays > 4096:
            raise _fail(source, prefix + "rays", f"must be <= 4096, got {obj.rays}")
        if obj.height_m >= OBSTACLE_HEIGHT_M:
            raise _fail(
                source, prefix + "height_m",
                f"must be below the obstacles' height {OBSTACLE_HEIGHT_M} m, got {obj.height_m}",
            )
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
    elif isinstance(obj, MovingObstacle):
        if obj.mode == "waypoints":
            if not obj.waypoints:
                raise _fail(source, prefix + "waypoints", "needs at least 1 point in mode 'waypoints'")
            if len(obj.times_s) != len(obj.waypoints):
                raise _fail(
                    source, prefix + "times_s",
                    f"must give one time per waypoint ({len(obj.waypoints)}), got {len(obj.times_s)}",
                )
            if obj.times_s[0] < 0:
                raise _fail(source, prefix + "times_s[0]", f"must be >= 0, got {obj.times_s[0]}")
            for i in range(1, len(obj.times_s)):
                if not obj.times_s[i] > obj.times_s[i - 1]:
                    raise _fail(source, f"{prefix}times_s[{i}]", "must be greater than the time before it")
        elif obj.waypoints or obj.times_s:
            raise _fail(source, prefix + "waypoints", f"is only used with mode = \"waypoints\", not {obj.mode!r}")
    elif isinstance(obj, RandomMoving):
        if obj.mode not in ("straight", "wander"):
            raise _fail(source, prefix + "mode", f"must be one of straight, wander, got {obj.mode!r}")
        if obj.max_radius_m < obj.min_radius_m:
            raise _fail(source, prefix + "max_radius_m", "must be >= min_radius_m")
        if obj.max_speed_mps < obj.min_speed_mps:
            raise _fail(source, prefix + "max_speed_mps", "must be >= min_speed_mps")
    elif isinstance(obj, Scenario):
        _check_scenario(obj, source)


MAX_CONTROL_DT_S = 10.0  # what the task message carries (bus_schemas.Task.dt_s)
MAX_PATH_POINTS = 100_000  # bus_schemas.Task.path
MAX_OBSTACLES = 10_000  # bus_schemas.World.obstacles


def _check_scenario(obj: Scenario, source: str) -> None:
    if obj.sim.control_dt_s > MAX_CONTROL_DT_S:
        raise _fail(source, "sim.control_dt_s", f"must be <= {MAX_CONTROL_DT_S:g} s, got {obj.sim.control_dt_s}")
    points = 1 + sum(
        math.ceil(math.dist(a, b) / obj.path.spacing_m - 1e-9)
        for a, b in zip(obj.path.vertices[:-1], obj.path.vertices[1:], strict=True)
    )
    if points > MAX_PATH_POINTS:
        raise _fail(source, "path.spacing_m",
                    f"makes {points} path points, more than {MAX_PATH_POINTS}; use a larger spacing")
    count = len(obj.static) + obj.random_static.count + len(obj.moving) + obj.random_moving.count
    if count > MAX_OBSTACLES:
        raise _fail(source, "random_static.count",
                    f"the scenario asks for {count} obstacles, more than {MAX_OBSTACLES}")
    """Checks across tables."""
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
    if obj.sensor.height_m >= obj.arena.wall_height_m:
        raise _fail(
            source, "sensor.height_m",
            f"must be below arena.wall_height_m ({obj.arena.wall_height_m}), or the rays pass over the walls",
        )
    if math.hypot(obj.sensor.mount_x_m, obj.sensor.mount_y_m) >= obj.robot.radius_m:
        raise _fail(
            source, "sensor.mount_x_m",
            "puts the sensor outside the body: |(mount_x_m, mount_y_m)| must be < robot.radius_m "
            f"({obj.robot.radius_m})",
        )
    reach = obj.robot.radius_m + math.hypot(obj.sensor.mount_x_m, obj.sensor.mount_y_m)
    if obj.sensor.max_range_m <= reach:
        raise _fail(
            source, "sensor.max_range_m",
            f"must reach beyond the body: > robot.radius_m + |mount| = {reach:g} m, got {obj.sensor.max_range_m}",
        )
    lim, v_robot = obj.moving_limits, obj.robot.max_v_mps
    v_max = lim.speed_frac_max * v_robot

    def check_speed(key: str, speed: float) -> None:
        if not lim.allow_exceeding and speed > v_max + 1e-9:
            raise _fail(
                source, key,
                f"asks for {speed:g} m/s, above moving_limits.speed_frac_max ({lim.speed_frac_max:g}) x "
                f"robot.max_v_mps ({v_robot:g}) = {v_max:g} m/s; lower it or set moving_limits.allow_exceeding = true",
            )

    def check_turn(key: str, rate: float) -> None:
        if not lim.allow_exceeding and rate > lim.turn_rate_max_degps + 1e-9:
            raise _fail(
                source, key,
                f"asks for {rate:g} deg/s, above moving_limits.turn_rate_max_degps ({lim.turn_rate_max_degps:g}); "
                f"lower it or set moving_limits.allow_exceeding = true",
            )

    if obj.random_moving.count:
        check_speed("random_moving.max_speed_mps", obj.random_moving.max_speed_mps)
        if obj.random_moving.mode == "wander":
            check_turn("random_moving.turn_rate_max_degps", obj.random_moving.turn_rate_max_degps)
    statics = Shapes.empty()
    for o in obj.static:
        if o.shape == "cylinder":
            statics = statics.add_circle(o.x, o.y, o.size[0])
        else:
            statics = statics.add_box(o.x, o.y, math.radians(o.yaw_deg), o.size[0], o.size[1])
    starts: list[tuple[tuple[float, float], float]] = []
    for i, m in enumerate(obj.moving):
        key = f"moving[{i}]."
        r = m.radius_m
        inside = (xmin + r, ymin + r, xmax - r, ymax - r)

        def check_inside(name: str, x: float, y: float, r=r, inside=inside) -> None:
            if not (inside[0] <= x <= inside[2] and inside[1] <= y <= inside[3]):
                raise _fail(
                    source, name,
                    f"puts the obstacle (radius {r} m) at ({x:.3g}, {y:.3g}), not wholly inside arena.bounds "
                    f"{list(obj.arena.bounds)}",
                )

        if m.mode == "waypoints":
            for j, (x, y) in enumerate(m.waypoints):
                check_inside(f"{key}waypoints[{j}]", x, y)
            for j in range(1, len(m.waypoints)):
                leg = math.dist(m.waypoints[j - 1], m.waypoints[j]) / (m.times_s[j] - m.times_s[j - 1])
                check_speed(f"{key}times_s[{j}]", leg)
            start = m.waypoints[0]
        else:
            check_speed(key + "speed_mps", m.speed_mps)
            if m.mode == "wander":
                check_turn(key + "turn_rate_max_degps", m.turn_rate_max_degps)
            if m.mode == "cross_path":
                total = float(path_arc_lengths(np.array(obj.path.vertices, dtype=float))[-1])
                if m.cross_at_m > total:
                    raise _fail(
                        source, key + "cross_at_m", f"must be <= the path's length {total:.3g} m, got {m.cross_at_m}"
                    )
                x, y, _h = cross_path_start(obj, m)
                check_inside(key + "lead_m", x, y)
                start = (x, y)
            else:
                check_inside(key + "x", m.x, m.y)
                start = (m.x, m.y)
        if math.dist(start, obj.robot.start) < r + obj.robot.radius_m:
            raise _fail(source, key[:-1], f"starts on the robot (at {start[0]:.3g}, {start[1]:.3g})")
        gap = float(statics.gaps(np.array([start]), np.array([r]))[0])
        if gap < 0.0:
            raise _fail(source, key[:-1], f"starts inside a static obstacle (at {start[0]:.3g}, {start[1]:.3g})")
        for j, (other, other_r) in enumerate(starts):
            if math.dist(start, other) < r + other_r:
                raise _fail(source, key[:-1], f"starts on moving[{j}] (at {start[0]:.3g}, {start[1]:.3g})")
        starts.append((start, r))


def cross_path_start(sc: Scenario, m: MovingObstacle) -> tuple[float, float, float]:
    """(x, y, heading [rad]) from which a ``cross_path`` mover, driving straight at ``speed_mps``,
    reaches the path point at ``cross_at_m`` when a robot driving along the path at ``max_v_mps``
    from the projection of its start would still be ``lead_m`` before that point (paper Fig. 6)."""
    pts = np.array(sc.path.vertices, dtype=float)
    s0 = path_project(pts, *sc.robot.start)
    arrive_s = max(0.0, m.cross_at_m - s0 - m.lead_m) / sc.robot.max_v_mps
    point, tangent = path_point_at(pts, m.cross_at_m)
    left = np.array([-tangent[1], tangent[0]])
    outward = left if m.side == "left" else -left
    start = point + outward * m.speed_mps * arrive_s
    return float(start[0]), float(start[1]), math.atan2(-outward[1], -outward[0])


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
        try:
            text, source = path.read_text(encoding="utf-8"), str(path)
        except UnicodeDecodeError as err:
            raise ScenarioError(
                f"scenario file {path} is not UTF-8 text (TOML): {err.reason} at byte {err.start}"
            ) from err
        except OSError as err:
            raise ScenarioError(f"cannot read scenario file {path}: {err.strerror}") from err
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
