"""The simulated world of one episode: one pybullet DIRECT client holding the walled arena, the
obstacles and the robot, put together from the rooms that do the work.

- plant/layout.py: where the obstacles stand at t = 0, from the scenario and the seed;
- plant/obstacles.py, plant/movers.py: the static shapes, and the moving obstacles (paper section VI);
- plant/robot.py: the body in ``kinematic`` or ``wheeled`` dynamics (eq. (1), section II) behind one
  rate limiter;
- plant/sensor.py: the range sensor and odometry;
- plant/referee.py: the clearance the referee measures (and its outcome rules, applied by the node).

One control period (:meth:`World.apply`): the moving obstacles advance, then the robot runs all
physics substeps. The node owns the clock: it passes t = k * control_dt_s of the period's start;
nothing here counts steps or reads the wall clock. Every random draw comes from numpy Generators
spawned from the one episode seed (numpy SeedSequence), one per purpose, so the same scenario and
seed give bit-identical results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bus_schemas.geometry import resample, tracking_error
from bus_schemas.scenario import OBSTACLE_HEIGHT_M, ArenaSpec, Scenario
from plant.bullet import connect_direct
from plant.errors import WorldStateError
from plant.layout import Layout, plan_layout
from plant.movers import MoverField
from plant.obstacles import Cylinder, Obstacle, create_body
from plant.referee import FixedClearance, collision_kind, goal_distance_m, min_clearance_m, with_movers_m
from plant.robot import RateLimiter, Robot, RobotState, build_robot, make_urdf_dir
from plant.sensor import Odometry, RangeSensor

__all__ = ["Arena", "World"]

CLEAR_MARGIN_M = 0.01  # beyond the farthest the robot can drive in one period: substeps need no contact checks
WALL_THICKNESS_M = 0.1
UPRIGHT = (0.0, 0.0, 0.0, 1.0)  # the movers' orientation (quaternion x, y, z, w)


@dataclass(frozen=True)
class Arena:
    """The pybullet bodies of the floor and the four walls around ``arena.bounds``."""

    ground: int
    walls: tuple[int, ...]


@dataclass
class _Episode:
    """Everything :meth:`World.reset` builds; the last three fields change every control period."""

    scenario: Scenario
    path: np.ndarray  # resampled reference path (N, 2) [m]
    arena: Arena
    obstacles: list[Obstacle]  # statics, then movers, as built
    field: MoverField
    mover_ids: list[int]  # body of each mover of ``field``
    body: Robot
    limiter: RateLimiter
    sensor: RangeSensor
    odometry: Odometry
    rng_motion: np.random.Generator  # wandering movers
    truth: RobotState
    odom: RobotState
    collided_last: bool
    collision_kind_last: str | None = None
    angles_tuple: tuple[float, ...] = ()  # ``sensor.angles`` as the messages carry them (built once)
    fixed_pose: RobotState | None = None  # the true state ``fixed_clearance_m`` was measured at
    fixed_clearance_m: float = 0.0  # of the walls and statics (plant/referee.py) at ``fixed_pose``
    fixed_clearance: FixedClearance | None = None  # measures it (made at the first step)


class World:
    """One pybullet client; rebuilt from scratch for every episode by :meth:`reset`."""

    def __init__(self) -> None:
        self._p, self.client = connect_direct()
        self._urdf_dir = make_urdf_dir()
        self._ep: _Episode | None = None

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the client and remove the URDF folder; safe twice."""
        self._ep = None
        if self.client is not None:
            self._p.disconnect(physicsClientId=self.client)
            self.client = None
        if self._urdf_dir is not None:
            self._urdf_dir.cleanup()
            self._urdf_dir = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def warm_up(self) -> None:
        """Pay now, before the first reset, what the first build would pay on top of every later one
        (about 20 ms): numpy loads its random module on first use, and pybullet's first bodies cost more.
        The plant calls it once it is on the bus and waits for the orchestrator; the build starts with
        resetSimulation, so nothing of this reaches an episode."""
        import numpy.random  # noqa: F401  (np.random is loaded lazily)

        p, c = self._p, self.client
        if c is None:
            raise WorldStateError("World.warm_up after close()")
        for kind, size in ((p.GEOM_PLANE, {}), (p.GEOM_BOX, {"halfExtents": [0.1, 0.1, 0.1]}),
                           (p.GEOM_CYLINDER, {"radius": 0.1, "height": 0.1})):
            p.createMultiBody(0, p.createCollisionShape(kind, physicsClientId=c, **size), physicsClientId=c)
        p.resetSimulation(physicsClientId=c)

    def reset(self, scenario: Scenario, seed: int) -> None:
        """Rebuild everything for a new episode (fresh resetSimulation); t = 0 afterwards.

        Raises ScenarioError when the scenario cannot be built (e.g. no room for its random
        obstacles); the world then needs another reset before it can be used."""
        if self.client is None:
            raise WorldStateError("World.reset after close()")
        self._ep = None
        self._ep = self._build(scenario, seed)

    def _build(self, sc: Scenario, seed: int) -> _Episode:
        p, c = self._p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / sc.sim.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        rng_place, rng_noise, rng_motion, rng_odom, rng_place_moving = (
            np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)
        )
        path = resample(sc.path.vertices, sc.path.spacing_m)
        sensor = RangeSensor(p, c, sc.sensor, sc.robot.radius_m, rng_noise)
        arena = self._build_arena(sc.arena)
        layout = plan_layout(sc, path, rng_place, rng_place_moving)
        obstacles, mover_ids = self._build_obstacles(layout)
        field = MoverField(layout.movers, layout.shapes, sc.arena.bounds)
        body = build_robot(p, c, sc.robot, Path(self._urdf_dir.name), sc.sim.physics_hz, arena.ground)
        odometry = Odometry(sc.robot, rng_odom)
        truth = body.truth()
        return _Episode(
            scenario=sc, path=path, arena=arena, obstacles=obstacles, field=field, mover_ids=mover_ids, body=body,
            limiter=RateLimiter(sc.robot, sc.sim.control_dt_s / sc.substeps), sensor=sensor, odometry=odometry,
            rng_motion=rng_motion, truth=truth, odom=odometry.read(truth),
            collided_last=_clearance(sc, field, truth) < 0.0,  # at k = 0: it starts overlapping something
            collision_kind_last=_kind(sc, field, truth, truth.v) if _clearance(sc, field, truth) < 0.0 else None,
            angles_tuple=tuple(sensor.angles.tolist()),
        )

    def _build_arena(self, spec: ArenaSpec) -> Arena:
        p, c = self._p, self.client
        ground = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c), physicsClientId=c)
        xmin, ymin, xmax, ymax = spec.bounds
        hz, t = spec.wall_height_m / 2.0, WALL_THICKNESS_M / 2.0
        cx, cy, hx, hy = (xmin + xmax) / 2, (ymin + ymax) / 2, (xmax - xmin) / 2, (ymax - ymin) / 2
        walls = []
        for pos, half in [
            ((cx, ymin - t), (hx + 2 * t, t)), ((cx, ymax + t), (hx + 2 * t, t)),
            ((xmin - t, cy), (t, hy)), ((xmax + t, cy), (t, hy)),
        ]:
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[*half, hz], physicsClientId=c)
            walls.append(p.createMultiBody(0, shape, basePosition=[*pos, hz], physicsClientId=c))
        return Arena(ground, tuple(walls))

    def _build_obstacles(self, layout: Layout) -> tuple[list[Obstacle], list[int]]:
        """One body per static, then one per mover; the obstacles as built and the movers' bodies."""
        p, c, height = self._p, self.client, OBSTACLE_HEIGHT_M
        obstacles = []
        for o in layout.statics:
            body = create_body(p, c, o.shape, o.x, o.y, o.yaw, o.size, height)
            obstacles.append(Obstacle(body, o.shape, o.x, o.y, o.yaw, o.size))
        mover_ids = []
        for m in layout.movers:
            body = create_body(p, c, Cylinder.name, m.x, m.y, 0.0, (m.radius_m,), height)
            mover_ids.append(body)
            obstacles.append(Obstacle(body, Cylinder.name, m.x, m.y, m.heading, (m.radius_m,), True))
        return obstacles, mover_ids

    def _episode(self, what: str) -> _Episode:
        if self._ep is None:
            raise WorldStateError(f"World.{what} before reset()")
        return self._ep

    # -- stepping ----------------------------------------------------------------------------

    def apply(self, v_cmd: float, w_cmd: float, t_s: float) -> None:
        """Drive with the command over the control period that starts at t_s = k * control_dt_s: the
        movers advance, then all physics substeps."""
        ep = self._episode("apply")
        if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
            raise ValueError(f"command must be finite, got v = {v_cmd}, w = {w_cmd}")
        sc, r = ep.scenario, ep.scenario.robot
        dt = sc.sim.control_dt_s
        v_cmd, w_cmd = ep.limiter.clip(v_cmd, w_cmd)
        hit = False
        before = ep.truth
        if ep.field.movers:
            s = ep.truth
            hit = ep.field.advance(t_s, dt, ep.rng_motion, (s.x, s.y), r.radius_m)
            place, z, c = self._p.resetBasePositionAndOrientation, OBSTACLE_HEIGHT_M / 2, self.client
            for body, m in zip(ep.mover_ids, ep.field.movers, strict=True):
                place(body, (m.x, m.y, z), UPRIGHT, physicsClientId=c)
        # Nothing within reach this period (the movers have already moved): no substep can touch anything.
        clear = (not hit and ep.body.skips_contacts_when_clear
                 and self.min_clearance() > r.max_v_mps * dt + CLEAR_MARGIN_M)
        if ep.field.movers and not clear:
            ep.body.refresh()  # the substeps compare with the penetration after the movers moved
        n = sc.substeps
        hit = ep.body.period(ep.limiter, v_cmd, w_cmd, n, dt / n, clear) or hit
        ep.collided_last = hit
        ep.truth = ep.body.truth()
        # a blocked kinematic body has stopped by the end of the period: judge the speed it came with
        v = before.v if abs(before.v) > abs(ep.truth.v) else ep.truth.v
        ep.collision_kind_last = _kind(sc, ep.field, ep.truth, v) if hit else None
        ep.odom = ep.odometry.read(ep.truth)

    def stop(self) -> None:
        """Stop the robot where it is (v = w = 0)."""
        ep = self._episode("stop")
        ep.body.halt()
        ep.limiter.stop()
        ep.truth = ep.body.truth()
        o = ep.odom
        ep.odom = RobotState(o.x, o.y, o.theta, 0.0, 0.0)

    # -- what the episode is made of ---------------------------------------------------------

    @property
    def scenario(self) -> Scenario:
        return self._episode("scenario").scenario

    @property
    def path(self) -> np.ndarray:
        """The resampled reference path (N, 2) [m]."""
        return self._episode("path").path

    @property
    def angles(self) -> np.ndarray:
        """Ray directions in the robot frame [rad] (plant/sensor.py)."""
        return self._episode("angles").sensor.angles

    @property
    def angles_tuple(self) -> tuple[float, ...]:
        """``angles`` as a tuple of floats, as the messages carry them (built once per episode)."""
        return self._episode("angles_tuple").angles_tuple

    @property
    def arena(self) -> Arena:
        return self._episode("arena").arena

    @property
    def obstacles(self) -> list[Obstacle]:
        """Every obstacle as built at t = 0: the statics, then the movers."""
        return self._episode("obstacles").obstacles

    @property
    def field(self) -> MoverField:
        """The moving obstacles (plant/movers.py), in the order of the moving entries of ``obstacles``."""
        return self._episode("field").field

    @property
    def sensor(self) -> RangeSensor:
        """The episode's range sensor."""
        return self._episode("sensor").sensor

    @property
    def body(self) -> Robot:
        """The robot's body (plant/robot.py)."""
        return self._episode("body").body

    # -- sensing and judging -----------------------------------------------------------------

    @property
    def state(self) -> RobotState:
        """Odometry: what the robot believes (the true state plus robot.odometry_noise_*)."""
        return self._episode("state").odom

    @property
    def truth(self) -> RobotState:
        """The true state of the body, which the referee judges."""
        return self._episode("truth").truth

    @property
    def collided_last(self) -> bool:
        """The robot touched something during the last period (after reset: it overlaps something)."""
        return self._episode("collided_last").collided_last

    @property
    def collision_kind_last(self) -> str | None:
        """Who hit whom in the last period's collision (plant/referee.py); None without one."""
        return self._episode("collision_kind_last").collision_kind_last

    def ranges(self) -> np.ndarray:
        """Range from the sensor origin along each ray [m]; max_range_m where nothing is hit."""
        ep = self._episode("ranges")
        return ep.sensor.read(ep.truth)

    def min_clearance(self) -> float:
        """Gap between the robot's body and the nearest wall, static or moving obstacle [m] (plant/referee.py).

        The part of the walls and statics is measured once per true state: the step record and the
        next ``apply`` (after the movers moved, before the robot does) ask at the same pose."""
        ep = self._episode("min_clearance")
        s, sc = ep.truth, ep.scenario
        if ep.fixed_pose is not s:
            if ep.fixed_clearance is None:
                ep.fixed_clearance = FixedClearance(sc.robot.radius_m, sc.arena.bounds, ep.field.statics)
            ep.fixed_clearance_m = ep.fixed_clearance(s.x, s.y)
            ep.fixed_pose = s
        return with_movers_m(ep.fixed_clearance_m, s.x, s.y, sc.robot.radius_m, ep.field.positions(), ep.field.radii)

    def tracking(self) -> tuple[float, float, int]:
        """(cross-track [m], heading error [rad], segment) of the true pose (bus_schemas/geometry.py)."""
        ep = self._episode("tracking")
        s = ep.truth
        return tracking_error(ep.path, s.x, s.y, s.theta)

    def goal_distance(self) -> float:
        """Distance [m] of the true position from the last path point."""
        ep = self._episode("goal_distance")
        return goal_distance_m(ep.truth.x, ep.truth.y, ep.path)

    def movers(self) -> list[tuple[float, float]]:
        """(x, y) of each moving obstacle, in the order of the moving entries of ``obstacles``."""
        return [(m.x, m.y) for m in self._episode("movers").field.movers]


def _clearance(sc: Scenario, field: MoverField, s: RobotState) -> float:
    return min_clearance_m(s.x, s.y, sc.robot.radius_m, sc.arena.bounds, field.statics, field.positions(),
                           field.radii)


def _kind(sc: Scenario, field: MoverField, s: RobotState, v_mps: float = 0.0) -> str:
    """The kind of a collision at the true state s, the robot moving at v_mps (plant/referee.py)."""
    return collision_kind(s.x, s.y, s.theta, v_mps, sc.robot.radius_m, sc.arena.bounds, field.statics,
                          field.positions(), field.radii)
