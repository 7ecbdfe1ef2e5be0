"""What the robot senses: the range sensor (one pybullet rayTestBatch) and odometry.

Range sensor (``[sensor]``): ``rays`` rays over ``fov_deg`` centred on the heading plus
``mount_yaw_deg``, from the origin at ``(mount_x_m, mount_y_m)`` in the robot frame, ``height_m`` above
the floor. Each ray starts where it leaves the robot's body (a disc of ``robot.radius_m``), so the
body never hides the world; ranges are measured from the sensor origin and read ``max_range_m`` when
nothing is hit. Seeded Gaussian noise (``noise_std_m``), then dropout (a ray reads ``max_range_m``
with probability ``dropout``), then clipped to [0, max_range_m].

Odometry (``robot.odometry_noise_*``): the true pose plus seeded white Gaussian noise; speeds exact.
"""

from __future__ import annotations

import math

import numpy as np

from bus_schemas.scenario import RobotSpec, SensorSpec
from plant.robot import RobotState

__all__ = ["Odometry", "RangeSensor", "ray_angles"]

BODY_EXIT_M = 1e-3  # rays start this far outside the body


def ray_angles(rays: int, fov_deg: float) -> np.ndarray:
    """Ray directions in the sensor frame [rad], centred on its heading (0 = straight ahead)."""
    fov = math.radians(fov_deg)
    if rays == 1:
        return np.zeros(1)
    if fov_deg >= 360.0:
        return -math.pi + fov * np.arange(rays) / rays  # includes straight ahead for an even count
    return np.linspace(-fov / 2.0, fov / 2.0, rays)


class RangeSensor:
    """The ray-cast range sensor of one episode, in one pybullet client."""

    def __init__(self, p, client: int, spec: SensorSpec, body_radius_m: float, rng: np.random.Generator) -> None:
        self._p, self._client, self.spec, self._rng = p, client, spec, rng
        self.ray_test_batch = p.rayTestBatch  # the caster (pybullet's); a benchmark may wrap it to time it
        self.angles = math.radians(spec.mount_yaw_deg) + ray_angles(spec.rays, spec.fov_deg)  # robot frame [rad]
        self._mount = np.array([spec.mount_x_m, spec.mount_y_m])
        # each ray starts where it leaves the body: |mount + t * dir| = radius
        d = np.stack([np.cos(self.angles), np.sin(self.angles)], axis=1)
        md = d @ self._mount
        r0 = body_radius_m + BODY_EXIT_M
        self._ray_start_m = -md + np.sqrt(md * md - self._mount @ self._mount + r0 * r0)
        self._ray_span_m = spec.max_range_m - self._ray_start_m  # from each ray's start to its end
        # what :meth:`read` fills in every time (each call makes fresh lists of them for pybullet)
        self._origin, self._unit = np.empty((2, 1)), np.empty((2, spec.rays))
        self._starts, self._ends = np.full((spec.rays, 3), spec.height_m), np.full((spec.rays, 3), spec.height_m)

    def read(self, s: RobotState) -> np.ndarray:
        """Range from the sensor origin along each ray [m] with the robot at ``s``."""
        sen = self.spec
        c0, s0 = math.cos(s.theta), math.sin(s.theta)
        origin = self._origin
        origin[0, 0] = s.x + c0 * self._mount[0] - s0 * self._mount[1]
        origin[1, 0] = s.y + s0 * self._mount[0] + c0 * self._mount[1]
        dirs = s.theta + self.angles
        unit = self._unit  # (2, rays): cos, sin of each ray's direction
        np.cos(dirs, out=unit[0])
        np.sin(dirs, out=unit[1])
        starts, ends = self._starts, self._ends  # (rays, 3), z fixed at height_m
        starts[:, :2] = (origin + self._ray_start_m * unit).T
        ends[:, :2] = (origin + sen.max_range_m * unit).T
        hits = self.ray_test_batch(starts.tolist(), ends.tolist(), physicsClientId=self._client)
        frac = np.array([hit[2] if hit[0] >= 0 else 1.0 for hit in hits])
        out = self._ray_start_m + frac * self._ray_span_m
        if sen.noise_std_m > 0:
            out = out + self._rng.normal(0.0, sen.noise_std_m, out.shape)
        if sen.dropout > 0:
            out = np.where(self._rng.random(out.shape) < sen.dropout, sen.max_range_m, out)
        return np.clip(out, 0.0, sen.max_range_m)


class Odometry:
    """What the robot believes of its pose: the truth plus ``robot.odometry_noise_*``, from its own stream."""

    def __init__(self, spec: RobotSpec, rng: np.random.Generator) -> None:
        self.std_m, self.std_rad, self._rng = spec.odometry_noise_std_m, spec.odometry_noise_std_rad, rng

    def read(self, s: RobotState) -> RobotState:
        if self.std_m == 0.0 and self.std_rad == 0.0:
            return s
        nx, ny = self._rng.normal(0.0, self.std_m, 2) if self.std_m else (0.0, 0.0)
        nt = self._rng.normal(0.0, self.std_rad) if self.std_rad else 0.0
        return RobotState(s.x + float(nx), s.y + float(ny), s.theta + float(nt), s.v, s.w)
