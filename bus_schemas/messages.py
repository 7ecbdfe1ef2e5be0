"""The messages of the lock-step protocol, one frozen dataclass each.

Every message carries ``run_id``, ``episode`` and ``k`` (the control step it belongs to). Units are
SI unless the name says otherwise; angles in radians, counter-clockwise positive. Field metadata
(``ge``, ``gt``, ``le``, ``max_len``, ``choices``) is enforced by :func:`bus_schemas.decode`.

Flow of one episode (docs/protocol.md has the full story):
orchestrator -> ``reset`` -> plant -> ``task`` + ``world`` -> controller -> ``ready`` -> plant,
then for k = 0, 1, ...: plant -> ``obs`` -> controller, plant -> ``step`` (ground truth, sent after the
observation), controller -> ``cmd`` -> plant, until the plant publishes the last ``step`` and ``end``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

from bus_schemas.limits import (
    MAX_CONTROL_DT_S,
    MAX_OBSTACLES,
    MAX_PATH_POINTS,
    MAX_RAYS,
    MAX_SEED,
    MAX_STEP_TIMEOUT_S,
)
from bus_schemas.scenario import Scenario
from bus_schemas.spec import Problem, spec

OUTCOMES = ("reached", "collision", "timeout", "aborted")
READY_TIMEOUT_MIN_S = 10.0  # the plant waits at least this long for ``ready`` (a reset may take a while)
BEHAVIOURS = ("track", "avoid", "follow", "stop", "goal")
# who hit whom (plant/referee.py): the robot into a wall or static obstacle, the robot into a mover
# (moving towards it), a mover into a robot that was stopped or moving away from it
COLLISION_KINDS = ("static", "into_mover", "by_mover")

Point = tuple[float, float]


@dataclass(frozen=True)
class Reset:
    """Orchestrator -> plant: start a new episode of a scenario (fully resolved) with a seed."""

    TYPE: ClassVar[str] = "reset"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    seed: int = spec(ge=0, le=MAX_SEED)
    scenario: Scenario = spec()
    step_timeout_s: float = spec(gt=0.0, le=MAX_STEP_TIMEOUT_S)


@dataclass(frozen=True)
class Task:
    """Plant -> controller: what the robot is asked to do and what it is (never the obstacles)."""

    TYPE: ClassVar[str] = "task"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    dt_s: float = spec(gt=0.0, le=MAX_CONTROL_DT_S)
    path: tuple[Point, ...] = spec(min_len=2, max_len=MAX_PATH_POINTS)
    path_spacing_m: float = spec(gt=0.0)
    goal_radius_m: float = spec(gt=0.0)
    time_limit_s: float = spec(gt=0.0)
    robot_radius_m: float = spec(gt=0.0)
    max_v_mps: float = spec(gt=0.0)
    max_w_radps: float = spec(gt=0.0)
    max_acc_v_mps2: float = spec(gt=0.0)
    max_acc_w_radps2: float = spec(gt=0.0)
    ray_angles_rad: tuple[float, ...] = spec(max_len=MAX_RAYS)
    max_range_m: float = spec(gt=0.0)
    arena: tuple[float, ...] = spec((), max_len=4)  # [xmin, ymin, xmax, ymax] of the arena walls, or () unknown

    def problems(self) -> Iterator[Problem]:
        """What is wrong across fields (the decoder rejects the message)."""
        a = self.arena
        if a and not (len(a) == 4 and a[0] < a[2] and a[1] < a[3]):
            yield "arena", f"must be [] or [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, got {list(a)}"


@dataclass(frozen=True)
class World:
    """Plant -> log: the environment of the episode as generated from the seed (not for controllers).

    ``obstacles`` holds one map per obstacle: ``{"id", "shape": "box"|"cylinder", "x", "y", "yaw",
    "size": [sx, sy] or [radius], "moving": bool}``. ``arena`` is ``[xmin, ymin, xmax, ymax]``.
    """

    TYPE: ClassVar[str] = "world"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    arena: tuple[float, ...] = spec(min_len=4, max_len=4)
    obstacles: tuple[dict, ...] = spec(max_len=MAX_OBSTACLES)
    start: tuple[float, ...] = spec(min_len=3, max_len=3)
    config: Scenario = spec()  # the scenario


@dataclass(frozen=True)
class Ready:
    """Controller -> plant: reset done for this episode; names the controller and its parameters."""

    TYPE: ClassVar[str] = "ready"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    controller: str = spec(max_len=200)
    params: dict = spec()


def recorded_name(controller: str) -> str:
    """A controller's name as ``ready`` (and so the record) carries it: ``fmu:PATH`` by the FMU's file
    name (``fmu:heading.fmu``; its sha256 is in the params), never by where the file lies; any other as given."""
    if controller.startswith("fmu:"):
        return "fmu:" + controller[len("fmu:"):].replace("\\", "/").rstrip("/").rsplit("/", 1)[-1]
    return controller


@dataclass(frozen=True)
class Observation:
    """Plant -> controller: what the robot senses at t = k * dt (odometry and range readings)."""

    TYPE: ClassVar[str] = "obs"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    t_s: float = spec(ge=0.0)
    x_m: float = spec()
    y_m: float = spec()
    theta_rad: float = spec()
    v_mps: float = spec()
    w_radps: float = spec()
    ranges_m: tuple[float, ...] = spec(max_len=MAX_RAYS)
    ray_angles_rad: tuple[float, ...] = spec(max_len=MAX_RAYS)

    def problems(self) -> Iterator[Problem]:
        """What is wrong across fields (the decoder rejects the message)."""
        if len(self.ranges_m) != len(self.ray_angles_rad):
            yield "ranges_m", f"has {len(self.ranges_m)} ranges but ray_angles_rad has {len(self.ray_angles_rad)}"
        if not -math.pi <= self.theta_rad <= math.pi:
            yield "theta_rad", f"is outside [-pi, pi], got {self.theta_rad}"


@dataclass(frozen=True)
class Command:
    """Controller -> plant: the velocity command for step k and the behaviour that produced it."""

    TYPE: ClassVar[str] = "cmd"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    v_mps: float = spec()
    w_radps: float = spec()
    behaviour: str = spec(choices=BEHAVIOURS)


@dataclass(frozen=True)
class StepRecord:
    """Plant -> log: ground truth at t = k * dt, as judged by the referee, and the command it
    applied over the period before it (the command for step k - 1, as received; none at k = 0).

    The plant's step records are the episode's ordered record: every metric is computed from them
    (and the ``end``), never from the arrival order of the other publishers' messages.
    ``movers`` holds the (x, y) of each moving obstacle, in the order of ``World.obstacles``
    entries with ``moving`` true. ``collision_kind`` (one of :data:`COLLISION_KINDS`) says who hit
    whom when ``collision`` is true, and is None otherwise.
    """

    TYPE: ClassVar[str] = "step"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    t_s: float = spec(ge=0.0)
    x_m: float = spec()
    y_m: float = spec()
    theta_rad: float = spec()
    v_mps: float = spec()
    w_radps: float = spec()
    cross_track_m: float = spec()
    heading_err_rad: float = spec()
    segment: int = spec(ge=0)
    min_clearance_m: float = spec()
    collision: bool = spec()
    movers: tuple[Point, ...] = spec(max_len=MAX_OBSTACLES)
    cmd_v_mps: float | None = spec()
    cmd_w_radps: float | None = spec()
    cmd_behaviour: str | None = spec(choices=BEHAVIOURS)
    collision_kind: str | None = spec(None, choices=COLLISION_KINDS)  # set exactly when ``collision``

    def problems(self) -> Iterator[Problem]:
        """What is wrong across fields (the decoder rejects the message)."""
        if self.collision != (self.collision_kind is not None):
            yield "collision_kind", f"must be set exactly when collision is true, got {self.collision_kind!r}"
        given = [x is not None for x in (self.cmd_v_mps, self.cmd_w_radps, self.cmd_behaviour)]
        if self.k == 0 and any(given):
            yield "cmd_v_mps", "is set in step record 0, but no command is applied before step 0"
        if self.k > 0 and not all(given):
            yield "cmd_v_mps", f"and cmd_w_radps, cmd_behaviour must all be set in step record {self.k} (k > 0)"


@dataclass(frozen=True)
class End:
    """Plant -> all: the episode is over at step k (k steps were commanded)."""

    TYPE: ClassVar[str] = "end"
    run_id: str
    episode: int = spec(ge=0)
    k: int = spec(ge=0)
    sim_time_s: float = spec(ge=0.0)
    outcome: str = spec(choices=OUTCOMES)
    reason: str = spec(max_len=2000)
    collisions: int = spec(ge=0)
    rejected_messages: int = spec(ge=0)


MESSAGE_TYPES: dict[str, type] = {
    cls.TYPE: cls for cls in (Reset, Task, World, Ready, Observation, Command, StepRecord, End)
}
