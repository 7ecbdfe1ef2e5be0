"""The simulated world of one episode: a pybullet DIRECT client with the arena, the obstacles and
the robot, the range sensor, and the referee's measurements.

Robot model (the paper's eq. (1)): x' = v cos(theta), y' = v sin(theta), theta' = w, w CCW
positive. In ``kinematic`` mode the commanded (v, w) is limited in magnitude and rate, then eq. (1)
is integrated exactly (constant v, w over each physics substep) at the physics rate. The body is a
cylinder that collides with obstacles: a substep that would make it penetrate is not taken and
the speed drops to zero.

Simulated time is t = k * control_dt_s; nothing here reads the wall clock. All randomness comes
from numpy Generators derived from the one episode seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant.bullet import connect_direct
from plant.path import resample, tracking_error
from plant.scenario import Scenario, ScenarioError

CLEARANCE_CAP_M = 10.0  # min_clearance_m reads this when nothing is nearer
_PENETRATION_TOL_M = 1e-6
_PLACEMENT_TRIES = 2000


@dataclass
class RobotState:
    x: float
    y: float
    theta: float
    v: float = 0.0
    w: float = 0.0


@dataclass(frozen=True)
class Obstacle:
    id: int  # pybullet body id
    shape: str
    x: float
    y: float
    yaw: float
    size: tuple[float, ...]
    moving: bool = False

    def as_map(self) -> dict:
        return {
            "id": self.id, "shape": self.shape, "x": self.x, "y": self.y, "yaw": self.yaw,
            "size": list(self.size), "moving": self.moving,
        }

    @property
    def bounding_radius(self) -> float:
        return self.size[0] if self.shape == "cylinder" else math.hypot(*self.size) / 2.0


def ray_angles(rays: int, fov_deg: float) -> np.ndarray:
    """Ray directions in the robot frame [rad], centred on the heading (0 = straight ahead)."""
    fov = math.radians(fov_deg)
    if rays == 1:
        return np.zeros(1)
    if fov_deg >= 360.0:
        return -math.pi + fov * np.arange(rays) / rays  # includes straight ahead for an even count
    return np.linspace(-fov / 2.0, fov / 2.0, rays)


class World:
    """One pybullet client; rebuilt from scratch for every episode by :meth:`reset`."""

    def __init__(self) -> None:
        self._p, self.client = connect_direct()
        self.scenario: Scenario | None = None
        self.state = RobotState(0.0, 0.0, 0.0)
        self.collisions = 0
        self.collided_last = False

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        if self.client is not None:
            self._p.disconnect(physicsClientId=self.client)
            self.client = None

    def reset(self, scenario: Scenario, seed: int) -> None:
        if scenario.robot.dynamics != "kinematic":
            raise ScenarioError(f"robot.dynamics {scenario.robot.dynamics!r} is not available in this build")
        p, c = self._p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / scenario.sim.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        self.scenario = scenario
        seeds = np.random.SeedSequence(seed).spawn(3)
        self.rng_place = np.random.default_rng(seeds[0])
        self.rng_noise = np.random.default_rng(seeds[1])
        self.rng_motion = np.random.default_rng(seeds[2])
        self.path = resample(scenario.path.vertices, scenario.path.spacing_m)
        self.angles = ray_angles(scenario.sensor.rays, scenario.sensor.fov_deg)
        self.dt = scenario.sim.control_dt_s
        self.substeps = scenario.substeps
        self.h = self.dt / self.substeps
        self.collisions = 0
        self.collided_last = False
        self._build_arena()
        self.obstacles: list[Obstacle] = []
        for spec in scenario.static:
            self.obstacles.append(self._add_obstacle(spec.shape, spec.x, spec.y, spec.size,
                                                     math.radians(spec.yaw_deg)))
        self._place_random_static()
        r = scenario.robot
        self.state = RobotState(r.start[0], r.start[1], math.radians(r.start_heading_deg))
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=r.radius_m, height=0.2, physicsClientId=c)
        self.robot = p.createMultiBody(0, shape, basePosition=[*r.start, 0.1], physicsClientId=c)
        self._set_pose()
        self.blocking_ids = [*self.wall_ids, *(o.id for o in self.obstacles)]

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

    def _add_obstacle(self, shape: str, x: float, y: float, size: tuple[float, ...], yaw: float,
                      moving: bool = False) -> Obstacle:
        p, c = self._p, self.client
        height = 0.5
        if shape == "cylinder":
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=size[0], height=height, physicsClientId=c)
        else:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[size[0] / 2, size[1] / 2, height / 2],
                                         physicsClientId=c)
        orn = p.getQuaternionFromEuler([0, 0, yaw])
        body = p.createMultiBody(0, col, basePosition=[x, y, height / 2], baseOrientation=orn,
                                 physicsClientId=c)
        return Obstacle(body, shape, x, y, yaw, tuple(size), moving)

    def _place_random_static(self) -> None:
        spec, sc = self.scenario.random_static, self.scenario
        if spec.count == 0:
            return
        xmin, ymin, xmax, ymax = sc.arena.bounds
        clear_pts = self._path_prefix(spec.path_clear_m)
        keep = [np.array(sc.robot.start), self.path[-1]]
        margin = sc.robot.radius_m + 0.05
        for n in range(spec.count):
            for _ in range(_PLACEMENT_TRIES):
                shape = "cylinder" if self.rng_place.random() < 0.5 else "box"
                s = self.rng_place.uniform(spec.min_size_m, spec.max_size_m)
                size = (s,) if shape == "cylinder" else (2 * s, 2 * self.rng_place.uniform(spec.min_size_m, s))
                yaw = self.rng_place.uniform(-math.pi, math.pi) if shape == "box" else 0.0
                br = s if shape == "cylinder" else math.hypot(*size) / 2
                x = self.rng_place.uniform(xmin + br, xmax - br)
                y = self.rng_place.uniform(ymin + br, ymax - br)
                q = np.array([x, y])
                if any(np.linalg.norm(q - k) < br + spec.keep_clear_m for k in keep):
                    continue
                if len(clear_pts) and np.min(np.linalg.norm(clear_pts - q, axis=1)) < br + margin:
                    continue
                if any(math.hypot(o.x - x, o.y - y) < br + o.bounding_radius + 2 * margin
                       for o in self.obstacles):
                    continue
                self.obstacles.append(self._add_obstacle(shape, x, y, size, yaw))
                break
            else:
                raise ScenarioError(
                    f"scenario {sc.name}: cannot place random obstacle {n + 1} of {spec.count} in the arena "
                    f"after {_PLACEMENT_TRIES} tries; lower random_static.count or the sizes, or enlarge arena.bounds"
                )

    def _path_prefix(self, metres: float) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(seg)])
        return self.path[along <= metres]

    # -- stepping ----------------------------------------------------------------------------

    def _set_pose(self) -> None:
        s = self.state
        self._p.resetBasePositionAndOrientation(
            self.robot, [s.x, s.y, 0.1], self._p.getQuaternionFromEuler([0, 0, s.theta]),
            physicsClientId=self.client,
        )

    def _penetrating(self) -> bool:
        s, r = self.state, self.scenario.robot.radius_m
        near = self._p.getOverlappingObjects(
            [s.x - r, s.y - r, 0.0], [s.x + r, s.y + r, 0.2], physicsClientId=self.client
        ) or ()
        for body, _link in near:
            if body in (self.robot, self.ground):
                continue
            for cp in self._p.getClosestPoints(self.robot, body, 0.0, physicsClientId=self.client):
                if cp[8] < -_PENETRATION_TOL_M:
                    return True
        return False

    def apply(self, v_cmd: float, w_cmd: float) -> None:
        """Drive with the command for one control period (all physics substeps)."""
        r, s, h = self.scenario.robot, self.state, self.h
        v_cmd = min(max(v_cmd, -r.max_v_mps), r.max_v_mps)
        w_cmd = min(max(w_cmd, -r.max_w_radps), r.max_w_radps)
        hit = False
        for _ in range(self.substeps):
            s.v += min(max(v_cmd - s.v, -r.max_acc_v_mps2 * h), r.max_acc_v_mps2 * h)
            s.w += min(max(w_cmd - s.w, -r.max_acc_w_radps2 * h), r.max_acc_w_radps2 * h)
            prev = (s.x, s.y, s.theta)
            s.x, s.y, s.theta = unicycle_step(s.x, s.y, s.theta, s.v, s.w, h)
            self._set_pose()
            if self._penetrating():
                s.x, s.y, s.theta = prev
                s.v = 0.0
                self._set_pose()
                hit = True
        if hit:
            self.collisions += 1
        self.collided_last = hit

    def stop(self) -> None:
        self.state.v = self.state.w = 0.0

    # -- sensing and judging -----------------------------------------------------------------

    def ranges(self) -> np.ndarray:
        """Range from the robot centre along each ray [m]; max_range_m where nothing is hit."""
        sen, s = self.scenario.sensor, self.state
        r0 = self.scenario.robot.radius_m + 1e-3
        dirs = s.theta + self.angles
        c, si = np.cos(dirs), np.sin(dirs)
        z = sen.height_m
        starts = np.stack([s.x + r0 * c, s.y + r0 * si, np.full_like(c, z)], axis=1)
        ends = np.stack([s.x + sen.max_range_m * c, s.y + sen.max_range_m * si, np.full_like(c, z)], axis=1)
        hits = self._p.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=self.client)
        frac = np.array([hit[2] if hit[0] >= 0 else 1.0 for hit in hits])
        out = r0 + frac * (sen.max_range_m - r0)
        if sen.noise_std_m > 0:
            out = out + self.rng_noise.normal(0.0, sen.noise_std_m, out.shape)
        if sen.dropout > 0:
            out = np.where(self.rng_noise.random(out.shape) < sen.dropout, sen.max_range_m, out)
        return np.clip(out, 0.0, sen.max_range_m)

    def min_clearance(self) -> float:
        """Distance from the robot's body to the nearest wall or obstacle [m], capped."""
        best = CLEARANCE_CAP_M
        for body in self.blocking_ids:
            for cp in self._p.getClosestPoints(self.robot, body, best, physicsClientId=self.client):
                best = min(best, cp[8])
        return float(best)

    def tracking(self) -> tuple[float, float, int]:
        s = self.state
        return tracking_error(self.path, s.x, s.y, s.theta)

    def goal_distance(self) -> float:
        return math.hypot(self.state.x - self.path[-1, 0], self.state.y - self.path[-1, 1])

    def movers(self) -> list[tuple[float, float]]:
        return []


def unicycle_step(x: float, y: float, theta: float, v: float, w: float, h: float) -> tuple[float, float, float]:
    """Exact solution of eq. (1) over h seconds for constant v, w."""
    if abs(w) < 1e-9:
        return x + v * h * math.cos(theta), y + v * h * math.sin(theta), theta
    th = theta + w * h
    return x + v / w * (math.sin(th) - math.sin(theta)), y - v / w * (math.cos(th) - math.cos(theta)), th
