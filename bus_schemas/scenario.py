"""The scenario, part of the protocol: the world, the robot, the sensor and the task of an episode.

One frozen dataclass per TOML table, units in the names, limits as field metadata, validated by the
shared layer's one validator (:mod:`bus_schemas.spec`); the rules across tables are small named
checks (:meth:`Scenario.problems`). A scenario travels typed in the ``reset`` and ``world``
messages, so the plant, the orchestrator and the log read the same fields. Loaded from TOML files
(``cosim run --scenario FILE``) or by name from the built-ins in ``bus_schemas/scenarios/``; every
error names the source, the key and the fix. docs/scenarios.md (section Keys) documents every key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from bus_schemas.errors import ScenarioError, SchemaError
from bus_schemas.limits import MAX_CONTROL_DT_S, MAX_RAYS, MAX_TIME_LIMIT_S
from bus_schemas.scenario_rules import CROSS_TABLE_CHECKS
from bus_schemas.spec import Problem, build, plain, spec

Point = tuple[float, float]

OBSTACLE_HEIGHT_M = 0.5  # every obstacle is this tall; rays must pass below it
WHEEL_WIDTH_M = 0.03  # of each wheel of the wheeled robot
DYNAMICS = ("kinematic", "wheeled")
# static obstacle shapes (plant/obstacles.py builds each): how many numbers its size has, and their names
SHAPE_SIZES = {"box": ("size_x_m", "size_y_m"), "cylinder": ("radius_m",)}
SHAPES = tuple(SHAPE_SIZES)
MOVING_MODES = ("straight", "wander", "waypoints", "cross_path")  # how a mover moves (plant/movers.py)
RANDOM_MOVING_MODES = ("straight", "wander")
SIDES = ("left", "right")
NO_PROBLEMS: tuple[Problem, ...] = ()


class Table:
    """A TOML table of a scenario file: keys are named ``key`` in errors; 3.0 is read as 3."""

    NOUN: ClassVar[str] = "key"
    LENIENT_INTS: ClassVar[bool] = True

    def problems(self) -> Iterator[Problem]:
        """Rules across this table's keys (none by default)."""
        return iter(NO_PROBLEMS)


@dataclass(frozen=True)
class PathSpec(Table):
    vertices: tuple[Point, ...] = spec(((0.0, 0.0), (10.0, 0.0)), min_len=2, items="points")  # polyline [m]
    spacing_m: float = spec(0.25, gt=0.0)  # resampled into equally spaced points

    def problems(self) -> Iterator[Problem]:
        for i in range(1, len(self.vertices)):
            if math.dist(self.vertices[i - 1], self.vertices[i]) < 1e-9:
                yield f"vertices[{i}]", "repeats the previous vertex"


@dataclass(frozen=True)
class RobotSpec(Table):
    start: tuple[float, float] = spec((0.0, 0.0), example="[x_m, y_m]")  # [m]
    start_heading_deg: float = spec(0.0)
    radius_m: float = spec(0.2, gt=0.0)
    max_v_mps: float = spec(0.5, gt=0.0)
    max_w_radps: float = spec(1.5, gt=0.0)
    max_acc_v_mps2: float = spec(1.0, gt=0.0)
    max_acc_w_radps2: float = spec(4.0, gt=0.0)
    dynamics: str = spec("kinematic", choices=DYNAMICS)
    # wheeled mode only (plant/urdf/diffbot.urdf, rewritten to these dimensions)
    track_width_m: float = spec(0.3, gt=0.0)  # distance between the wheel contact points
    wheel_radius_m: float = spec(0.05, gt=0.0)
    max_wheel_torque_nm: float = spec(1.0, gt=0.0)  # motor torque limit of each wheel
    mass_kg: float = spec(5.0, gt=0.0)  # whole robot
    wheel_friction: float = spec(1.0, ge=0.0)  # lateral friction coefficient of the wheels (the caster has none)
    # odometry (both modes): white Gaussian noise on the reported pose, from the seed
    odometry_noise_std_m: float = spec(0.0, ge=0.0)
    odometry_noise_std_rad: float = spec(0.0, ge=0.0)

    def problems(self) -> Iterator[Problem]:
        if self.track_width_m / 2.0 + self.wheel_radius_m > self.radius_m + 1e-9:
            yield "track_width_m", (
                f"puts the wheels outside the body: track_width_m / 2 + wheel_radius_m must be <= radius_m "
                f"({self.radius_m}), got {self.track_width_m} / 2 + {self.wheel_radius_m}")
        if not 0.01 <= self.wheel_radius_m <= 0.15:
            yield "wheel_radius_m", f"must be in [0.01, 0.15] m, got {self.wheel_radius_m}"
        if self.mass_kg < 0.5:
            yield "mass_kg", f"must be >= 0.5 kg (wheels and caster weigh 0.35), got {self.mass_kg}"


@dataclass(frozen=True)
class SensorSpec(Table):
    rays: int = spec(32, gt=0, le=MAX_RAYS)
    fov_deg: float = spec(360.0, gt=0.0, le=360.0)  # centred on the heading
    max_range_m: float = spec(3.0, gt=0.0)  # from the robot centre
    height_m: float = spec(0.1, gt=0.0)
    noise_std_m: float = spec(0.0, ge=0.0)
    dropout: float = spec(0.0, ge=0.0)  # probability a ray reads max_range_m
    mount_x_m: float = spec(0.0)  # sensor origin in the robot frame (x forward, y left); ranges are from it
    mount_y_m: float = spec(0.0)
    mount_yaw_deg: float = spec(0.0)  # added to every ray angle

    def problems(self) -> Iterator[Problem]:
        if self.dropout > 1.0:
            yield "dropout", f"is a probability, must be <= 1, got {self.dropout}"
        if self.height_m >= OBSTACLE_HEIGHT_M:
            yield "height_m", f"must be below the obstacles' height {OBSTACLE_HEIGHT_M} m, got {self.height_m}"


@dataclass(frozen=True)
class SimSpec(Table):
    control_dt_s: float = spec(0.1, gt=0.0, le=MAX_CONTROL_DT_S)  # one lock-step
    physics_hz: float = spec(240.0, gt=0.0)
    time_limit_s: float = spec(120.0, gt=0.0, le=MAX_TIME_LIMIT_S)
    goal_radius_m: float = spec(0.25, gt=0.0)
    end_on_collision: bool = spec(True)


@dataclass(frozen=True)
class ArenaSpec(Table):
    bounds: tuple[float, float, float, float] = spec((-2.0, -5.0, 12.0, 5.0), example="[xmin, ymin, xmax, ymax]")
    wall_height_m: float = spec(0.5, gt=0.0)

    def problems(self) -> Iterator[Problem]:
        xmin, ymin, xmax, ymax = self.bounds
        if xmax <= xmin or ymax <= ymin:
            yield "bounds", "must be [xmin, ymin, xmax, ymax] with xmax > xmin, ymax > ymin"


@dataclass(frozen=True)
class StaticObstacle(Table):
    shape: str = spec("cylinder", choices=SHAPES)
    x: float = spec(0.0)
    y: float = spec(0.0)
    size: tuple[float, ...] = spec((0.3,))  # cylinder: (radius,), box: (size_x, size_y) [m]
    yaw_deg: float = spec(0.0)

    def problems(self) -> Iterator[Problem]:
        names = SHAPE_SIZES[self.shape]
        if len(self.size) != len(names) or min(self.size) <= 0:
            yield "size", f"of a {self.shape} must be [{', '.join(names)}] with positive numbers"


@dataclass(frozen=True)
class RandomStatic(Table):
    count: int = spec(0, ge=0)
    min_size_m: float = spec(0.2, gt=0.0)  # radius or half side
    max_size_m: float = spec(0.5, gt=0.0)
    keep_clear_m: float = spec(1.0, ge=0.0)  # around the start and the goal
    path_clear_m: float = spec(2.0, ge=0.0)  # first metres of the path kept free
    min_gap_m: float = spec(0.5, ge=0.0)  # between the bounding circles of any two obstacles

    def problems(self) -> Iterator[Problem]:
        if self.max_size_m < self.min_size_m:
            yield "max_size_m", "must be >= min_size_m"


@dataclass(frozen=True)
class MovingObstacle(Table):
    """A moving cylinder; ``mode`` says how it moves (plant/movers.py)."""

    mode: str = spec("straight", choices=MOVING_MODES)
    x: float = spec(0.0)  # start [m] (straight, wander)
    y: float = spec(0.0)
    radius_m: float = spec(0.3, gt=0.0)
    speed_mps: float = spec(0.3, ge=0.0)  # straight, wander, cross_path
    heading_deg: float = spec(0.0)  # start heading (straight, wander)
    turn_rate_max_degps: float = spec(30.0, ge=0.0)  # wander: bound on the heading change per second
    waypoints: tuple[Point, ...] = spec(())  # waypoints: [[x_m, y_m], ...], visited at times_s
    times_s: tuple[float, ...] = spec(())
    cross_at_m: float = spec(5.0, ge=0.0)  # cross_path: where it crosses, as distance along the path [m]
    side: str = spec("right", choices=SIDES)  # cross_path: the side of the path (seen along it) it comes from
    lead_m: float = spec(1.0, ge=0.0)  # cross_path: reaches the path when a robot at max_v_mps is this far before it

    def problems(self) -> Iterator[Problem]:
        if self.mode != "waypoints":
            if self.waypoints or self.times_s:
                yield "waypoints", f"is only used with mode = \"waypoints\", not {self.mode!r}"
            return
        if not self.waypoints:
            yield "waypoints", "needs at least 1 point in mode 'waypoints'"
        elif len(self.times_s) != len(self.waypoints):
            yield "times_s", f"must give one time per waypoint ({len(self.waypoints)}), got {len(self.times_s)}"
        elif self.times_s[0] < 0:
            yield "times_s[0]", f"must be >= 0, got {self.times_s[0]}"
        for i in range(1, len(self.times_s)):
            if not self.times_s[i] > self.times_s[i - 1]:
                yield f"times_s[{i}]", "must be greater than the time before it"


@dataclass(frozen=True)
class RandomMoving(Table):
    count: int = spec(0, ge=0)
    mode: str = spec("wander", choices=RANDOM_MOVING_MODES)
    min_radius_m: float = spec(0.2, gt=0.0)
    max_radius_m: float = spec(0.4, gt=0.0)
    min_speed_mps: float = spec(0.1, ge=0.0)
    max_speed_mps: float = spec(0.3, ge=0.0)
    turn_rate_max_degps: float = spec(30.0, ge=0.0)
    keep_clear_m: float = spec(1.5, ge=0.0)  # around the start and the goal
    path_clear_m: float = spec(2.0, ge=0.0)  # first metres of the path kept free at the start
    min_gap_m: float = spec(0.5, ge=0.0)  # at the start, from every other obstacle

    def problems(self) -> Iterator[Problem]:
        if self.max_radius_m < self.min_radius_m:
            yield "max_radius_m", "must be >= min_radius_m"
        if self.max_speed_mps < self.min_speed_mps:
            yield "max_speed_mps", "must be >= min_speed_mps"


@dataclass(frozen=True)
class MovingLimits(Table):
    """The paper's section VI bounds on moving obstacles, checked on load."""

    speed_frac_max: float = spec(1.0, gt=0.0)  # speed <= speed_frac_max * robot.max_v_mps
    turn_rate_max_degps: float = spec(90.0, ge=0.0)  # bound on every turn_rate_max_degps
    allow_exceeding: bool = spec(False)  # true: skip both checks (an explicit opt-out)


@dataclass(frozen=True)
class Scenario(Table):
    name: str = spec("unnamed")
    description: str = spec("")
    path: PathSpec = spec(PathSpec())
    robot: RobotSpec = spec(RobotSpec())
    sensor: SensorSpec = spec(SensorSpec())
    sim: SimSpec = spec(SimSpec())
    arena: ArenaSpec = spec(ArenaSpec())
    static: tuple[StaticObstacle, ...] = spec(())
    random_static: RandomStatic = spec(RandomStatic())
    moving: tuple[MovingObstacle, ...] = spec(())
    random_moving: RandomMoving = spec(RandomMoving())
    moving_limits: MovingLimits = spec(MovingLimits())

    @property
    def substeps(self) -> int:
        return round(self.sim.control_dt_s * self.sim.physics_hz)

    def to_dict(self) -> dict[str, Any]:
        """A plain, msgpack- and JSON-able map that :meth:`from_dict` reads back to an equal scenario."""
        return plain(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "scenario") -> Scenario:
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: key 'top level' must be a table, got {type(data).__name__}")
        try:
            return build(cls, data)
        except SchemaError as err:
            raise ScenarioError(f"{source}: {err}") from err

    def with_overrides(self, **sections: dict[str, Any]) -> Scenario:
        """A copy with some keys of some sections replaced, validated like a file."""
        data = self.to_dict()
        for section, values in sections.items():
            data[section] = {**data[section], **values}
        return Scenario.from_dict(data, source="command line")

    def problems(self) -> Iterator[Problem]:
        """The rules across tables, each a small named check (bus_schemas/scenario_rules.py)."""
        for check in CROSS_TABLE_CHECKS:
            yield from check(self)


# ---- loading ------------------------------------------------------------------------------------
# tomllib and importlib.resources are loaded here, not with the module: the plant and the controller
# get their scenarios in messages, and start faster without them.


def _builtin_folder():
    from importlib import resources

    return resources.files("bus_schemas") / "scenarios"


def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in _builtin_folder().iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario (a starting point for one's own file)."""
    return (_builtin_folder() / f"{name}.toml").read_text()


def load(name_or_file: str) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    path = Path(name_or_file)
    if name_or_file in builtin_names():
        text, source = builtin_text(name_or_file), f"scenario {name_or_file}"
    elif path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {path} does not exist")
        try:
            text, source = path.read_text(encoding="utf-8"), str(path)
        except UnicodeDecodeError as err:
            raise ScenarioError(
                f"scenario file {path} is not UTF-8 text (TOML): {err.reason} at byte {err.start}") from err
        except OSError as err:
            raise ScenarioError(f"cannot read scenario file {path}: {err.strerror}") from err
    else:
        raise ScenarioError(
            f"unknown scenario {name_or_file!r}: use one of {', '.join(builtin_names())} or a .toml file")
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from err
    data.setdefault("name", path.stem if source == str(path) else name_or_file)
    return Scenario.from_dict(data, source)


def describe(name: str) -> str:
    return load(name).description
