"""The simulated world of one episode: a pybullet DIRECT client with the walled arena, static and
moving obstacles and the robot, the range sensor, odometry, and the referee's measurements.

Robot (the paper's eq. (1), section II): x' = v cos(theta), y' = v sin(theta), theta' = w, w CCW
positive. The commanded (v, w) is clipped to the robot's limits and rate-limited per physics
substep (one RateLimiter for both modes); then ``robot.dynamics`` decides what moves the body
(plant/robot.py): ``kinematic`` integrates eq. (1) exactly, ``wheeled`` drives the URDF's wheel
motors and lets pybullet step. The controller cannot tell the modes apart except by how well the
body follows the command.

Placement of the obstacles from the scenario and the seed: plant/layout.py.

One control period (:meth:`World.apply`): the moving obstacles advance (plant/movers.py, paper
section VI), then the robot runs all physics substeps. Range readings and odometry: plant/sensor.py.
The referee's measurements (tracking, clearance, goal distance) use the true state.

Simulated time is t = k * control_dt_s; nothing here reads the wall clock. Every random draw comes
from numpy Generators spawned from the one episode seed (numpy SeedSequence), one per purpose, so
the same scenario and seed give bit-identical results.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from plant.bullet import connect_direct
from plant.layout import Layout, plan_layout
from plant.movers import MoverField
from plant.obstacles import Cylinder, Obstacle, Shapes, create_body
from plant.path import resample, tracking_error
from plant.robot import RateLimiter, Robot, RobotState, build_robot, make_urdf_dir, unicycle_step
from plant.scenario import OBSTACLE_HEIGHT_M, Scenario
from plant.sensor import Odometry, RangeSensor

__all__ = ["World", "Obstacle", "RobotState", "unicycle_step", "CLEARANCE_CAP_M"]

CLEARANCE_CAP_M = 10.0  # min_clearance_m reads this when nothing is nearer
CLEAR_MARGIN_M = 0.01  # beyond the farthest the robot can drive in one period: substeps need no contact checks


class World:
    """One pybullet client; rebuilt from scratch for every episode by :meth:`reset`."""

    def __init__(self) -> None:
        self._p, self.client = connect_direct()
        self._urdf_dir = make_urdf_dir()
        self.scenario: Scenario | None = None
        self._truth = self._odom = RobotState(0.0, 0.0, 0.0)
        self.collisions = 0
        self.collided_last = False
        self.obstacles: list[Obstacle] = []
        self.path = np.zeros((0, 2))
        self.angles = np.zeros(0)
        self.k = 0
        self.shapes = Shapes.empty()
        self.field = MoverField([], self.shapes, (0.0, 0.0, 1.0, 1.0))

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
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

    def reset(self, scenario: Scenario, seed: int) -> None:
        """Rebuild everything for a new episode (fresh resetSimulation); t = 0 afterwards.

        Raises ScenarioError when the scenario cannot be built (e.g. no room for its random
        obstacles); the world then needs another reset before it can be used."""
        if self.client is None:
            raise RuntimeError("World.reset after close()")
        try:
            self._build(scenario, seed)
        except BaseException:
            self.scenario = None
            raise

    def _build(self, scenario: Scenario, seed: int) -> None:
        p, c = self._p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / scenario.sim.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        self.scenario = scenario
        seeds = np.random.SeedSequence(seed).spawn(5)
        rng_place = np.random.default_rng(seeds[0])  # random static obstacles
        rng_noise = np.random.default_rng(seeds[1])  # range noise and dropout
        self.rng_motion = np.random.default_rng(seeds[2])  # wandering obstacles
        rng_odom = np.random.default_rng(seeds[3])  # odometry noise
        rng_place_moving = np.random.default_rng(seeds[4])  # random moving obstacles
        self.path = resample(scenario.path.vertices, scenario.path.spacing_m)
        self.sensor = RangeSensor(p, c, scenario.sensor, scenario.robot.radius_m, rng_noise)
        self.angles = self.sensor.angles
        self.odometry = Odometry(scenario.robot, rng_odom)
        self.dt = scenario.sim.control_dt_s
        self.substeps = scenario.substeps
        self.h = self.dt / self.substeps
        self.k = 0
        self.collisions = 0
        self.collided_last = False
        self.limiter = RateLimiter(scenario.robot, self.h)
        self._build_arena()
        layout = plan_layout(scenario, self.path, rng_place, rng_place_moving)
        self.shapes = layout.shapes
        self.obstacles, self.mover_ids = self._build_obstacles(layout)
        self.field = MoverField(layout.movers, self.shapes, scenario.arena.bounds)
        self.body: Robot = build_robot(p, c, scenario.robot, self._urdf_path(), scenario.sim.physics_hz, self.ground)
        self.robot = self.body.id
        self.blocking_ids = [*self.wall_ids, *(o.id for o in self.obstacles)]
        self._truth = self.body.truth()
        self._odom = self.odometry.read(self._truth)

    def _urdf_path(self) -> Path:
        return Path(self._urdf_dir.name)

    # -- building ----------------------------------------------------------------------------

    def _build_arena(self) -> None:
        p, c = self._p, self.client
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.ground = p.createMultiBody(0, plane, physicsClientId=c)
        xmin, ymin, xmax, ymax = self.scenario.arena.bounds
        hz, t = self.scenario.arena.wall_height_m / 2.0, 0.05
        cx, cy, hx, hy = (xmin + xmax) / 2, (ymin + ymax) / 2, (xmax - xmin) / 2, (ymax - ymin) / 2
        self.wall_ids = []
        for pos, half in [
            ((cx, ymin - t), (hx + 2 * t, t)), ((cx, ymax + t), (hx + 2 * t, t)),
            ((xmin - t, cy), (t, hy)), ((xmax + t, cy), (t, hy)),
        ]:
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[*half, hz], physicsClientId=c)
            self.wall_ids.append(p.createMultiBody(0, shape, basePosition=[*pos, hz], physicsClientId=c))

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

    # -- stepping ----------------------------------------------------------------------------

    def apply(self, v_cmd: float, w_cmd: float) -> None:
        """Drive with the command for one control period: the movers advance, then all physics substeps."""
        if self.scenario is None:
            raise RuntimeError("World.apply before reset()")
        if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
            raise ValueError(f"command must be finite, got v = {v_cmd}, w = {w_cmd}")
        r = self.scenario.robot
        v_cmd, w_cmd = self.limiter.clip(v_cmd, w_cmd)
        hit = False
        if self.field.movers:
            s = self._truth
            hit = self.field.advance(self.k * self.dt, self.dt, self.rng_motion, (s.x, s.y), r.radius_m)
            for body, m in zip(self.mover_ids, self.field.movers, strict=True):
                self._p.resetBasePositionAndOrientation(
                    body, [m.x, m.y, OBSTACLE_HEIGHT_M / 2], [0, 0, 0, 1], physicsClientId=self.client
                )
            self.body.refresh()
        # Nothing within reach this period (the movers have already moved): no substep can touch anything.
        clear = (not hit and self.body.skips_contacts_when_clear
                 and self.min_clearance() > r.max_v_mps * self.dt + CLEAR_MARGIN_M)
        hit = self.body.period(self.limiter, v_cmd, w_cmd, self.substeps, self.h, clear) or hit
        self.k += 1
        if hit:
            self.collisions += 1
        self.collided_last = hit
        self._truth = self.body.truth()
        self._odom = self.odometry.read(self._truth)

    def stop(self) -> None:
        """Stop the robot where it is (v = w = 0)."""
        self.body.halt()
        self.limiter.stop()
        self._truth = self.body.truth()
        o = self._odom
        self._odom = RobotState(o.x, o.y, o.theta, 0.0, 0.0)

    # -- sensing and judging -----------------------------------------------------------------

    @property
    def state(self) -> RobotState:
        """Odometry: what the robot believes (the true state plus robot.odometry_noise_*)."""
        return self._odom

    @property
    def truth(self) -> RobotState:
        """The true state of the body, which the referee judges."""
        return self._truth

    def ranges(self) -> np.ndarray:
        """Range from the sensor origin along each ray [m]; max_range_m where nothing is hit (plant/sensor.py)."""
        return self.sensor.read(self._truth)

    def min_clearance(self) -> float:
        """Gap between the robot's body (a disc of robot.radius_m) and the nearest wall, static or
        moving obstacle [m], negative when overlapping, capped at CLEARANCE_CAP_M. Exact plane geometry."""
        s, r = self._truth, self.scenario.robot.radius_m
        xmin, ymin, xmax, ymax = self.scenario.arena.bounds
        best = min(CLEARANCE_CAP_M, s.x - xmin - r, xmax - s.x - r, s.y - ymin - r, ymax - s.y - r)
        if len(self.shapes):
            best = min(best, float(self.shapes.gaps(np.array([[s.x, s.y]]), np.array([r]))[0]))
        if self.field.movers:
            pos = self.field.positions()
            best = min(best, float((np.hypot(pos[:, 0] - s.x, pos[:, 1] - s.y) - self.field.radii).min()) - r)
        return float(best)

    def tracking(self) -> tuple[float, float, int]:
        """(cross-track [m], heading error [rad], segment) of the true pose (plant/path.py)."""
        s = self._truth
        return tracking_error(self.path, s.x, s.y, s.theta)

    def goal_distance(self) -> float:
        return math.hypot(self._truth.x - self.path[-1, 0], self._truth.y - self.path[-1, 1])

    def movers(self) -> list[tuple[float, float]]:
        """(x, y) of each moving obstacle, in the order of the moving entries of ``obstacles``."""
        return [(m.x, m.y) for m in self.field.movers]
