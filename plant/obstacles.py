"""Obstacles in the plane: signed distances to the arena's static shapes, and moving cylinders.

Moving obstacles follow the paper's section VI: their speed never exceeds a set fraction of the
robot's maximum speed and their heading changes at a bounded rate (checked on load, see
plant/scenario.py). They are kinematic: this module moves them in 2D, the world teleports their
pybullet bodies. Modes:

- ``straight``: constant speed and heading.
- ``wander``: constant speed, turn rate a bounded random walk, |turn rate| <= turn_rate_max.
- ``cross_path``: ``straight`` from a start computed so that it crosses the path in front of the
  robot (paper Fig. 6, :func:`plant.scenario.cross_path_start`).
- ``waypoints``: scripted, piecewise linear in time between ``waypoints`` at ``times_s``, holding
  the first point before the first time and the last point after the last time. Scripted movers
  follow their script through everything (they do not bounce).

The first three bounce: a move that would touch an arena wall, a static obstacle, another mover or
the robot is not taken and the heading is mirrored about the contact normal (speed kept). A bounce
is the one heading change exempt from the turn-rate bound; it is flagged in ``Mover.bounced``.
Touching the robot is reported, and the referee counts it as a collision.

All randomness comes from the numpy Generator passed in (derived from the episode seed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SUBMOVE_M = 0.025  # longest straight move between two contact checks


@dataclass(frozen=True)
class Shapes:
    """Static circles and (rotated) boxes as arrays, for vectorised distance queries."""

    circles: np.ndarray  # (C, 3): x, y, radius
    boxes: np.ndarray  # (B, 6): x, y, cos(yaw), sin(yaw), half x, half y

    @classmethod
    def empty(cls) -> Shapes:
        return cls(np.zeros((0, 3)), np.zeros((0, 6)))

    def add_circle(self, x: float, y: float, r: float) -> Shapes:
        return Shapes(np.vstack([self.circles, [x, y, r]]), self.boxes)

    def add_box(self, x: float, y: float, yaw: float, size_x: float, size_y: float) -> Shapes:
        row = [x, y, math.cos(yaw), math.sin(yaw), size_x / 2.0, size_y / 2.0]
        return Shapes(self.circles, np.vstack([self.boxes, row]))

    def distance(self, points: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed gap [m], unit normal pointing away from the shape) of discs at ``points`` (N, 2) with
        ``radii`` (N,) to the nearest shape; +inf and a zero normal without shapes."""
        n = len(points)
        best = np.full(n, np.inf)
        normal = np.zeros((n, 2))
        if len(self.circles):
            diff = points[:, None, :] - self.circles[None, :, :2]
            centre = np.hypot(diff[..., 0], diff[..., 1])
            gap = centre - self.circles[None, :, 2] - radii[:, None]
            j = np.argmin(gap, axis=1)
            rows = np.arange(n)
            best = gap[rows, j]
            d = diff[rows, j]
            norm = np.maximum(centre[rows, j], 1e-12)[:, None]
            normal = np.where(centre[rows, j][:, None] > 1e-12, d / norm, np.array([1.0, 0.0]))
        if len(self.boxes):
            b = self.boxes
            dx = points[:, None, 0] - b[None, :, 0]
            dy = points[:, None, 1] - b[None, :, 1]
            qx = b[None, :, 2] * dx + b[None, :, 3] * dy  # box frame
            qy = -b[None, :, 3] * dx + b[None, :, 2] * dy
            ax, ay = np.abs(qx) - b[None, :, 4], np.abs(qy) - b[None, :, 5]
            ox, oy = np.maximum(ax, 0.0), np.maximum(ay, 0.0)
            outside = np.hypot(ox, oy)
            gap = outside + np.minimum(np.maximum(ax, ay), 0.0) - radii[:, None]
            j = np.argmin(gap, axis=1)
            rows = np.arange(n)
            g = gap[rows, j]
            sx, sy = np.sign(qx[rows, j]), np.sign(qy[rows, j])
            sx, sy = np.where(sx == 0, 1.0, sx), np.where(sy == 0, 1.0, sy)
            out = outside[rows, j] > 1e-12
            x_axis = ax[rows, j] >= ay[rows, j]
            nx = np.where(out, sx * ox[rows, j] / np.maximum(outside[rows, j], 1e-12), np.where(x_axis, sx, 0.0))
            ny = np.where(out, sy * oy[rows, j] / np.maximum(outside[rows, j], 1e-12), np.where(x_axis, 0.0, sy))
            c, s = b[j, 2], b[j, 3]
            box_normal = np.stack([c * nx - s * ny, s * nx + c * ny], axis=1)
            better = g < best
            best = np.where(better, g, best)
            normal = np.where(better[:, None], box_normal, normal)
        return best, normal


def wall_distance(points: np.ndarray, radii: np.ndarray, bounds: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(gap [m], inward unit normal) of discs to the nearest wall of the arena ``bounds``."""
    xmin, ymin, xmax, ymax = bounds
    gaps = np.stack(
        [points[:, 0] - xmin, xmax - points[:, 0], points[:, 1] - ymin, ymax - points[:, 1]], axis=1
    ) - radii[:, None]
    normals = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    j = np.argmin(gaps, axis=1)
    return gaps[np.arange(len(points)), j], normals[j]


@dataclass
class Mover:
    """One moving cylinder: its fixed parameters and its state."""

    mode: str
    radius_m: float
    speed_mps: float
    turn_rate_max_radps: float
    x: float
    y: float
    heading: float  # [rad], direction of motion
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    turn_rate: float = 0.0  # [rad/s], current (wander)
    bounced: bool = False  # a bounce changed the heading during the last step

    def scripted_at(self, t_s: float) -> tuple[float, float]:
        """Position of a ``waypoints`` mover at time t_s."""
        return float(np.interp(t_s, self.times_s, self.waypoints[:, 0])), float(
            np.interp(t_s, self.times_s, self.waypoints[:, 1])
        )


def _mirror(heading: float, normal: np.ndarray) -> tuple[float, bool]:
    """Heading mirrored about a contact normal if it points into the contact; (heading, changed)."""
    d = np.array([math.cos(heading), math.sin(heading)])
    into = float(d @ normal)
    if into >= 0.0:
        return heading, False
    d = d - 2.0 * into * normal
    return math.atan2(d[1], d[0]), True


class MoverField:
    """All moving obstacles of an episode, stepped once per control period."""

    def __init__(self, movers: list[Mover], statics: Shapes, bounds: tuple[float, ...]) -> None:
        self.movers = movers
        self.statics = statics
        self.bounds = bounds
        self.radii = np.array([m.radius_m for m in movers], dtype=float)
        self.bouncing = np.array([m.mode != "waypoints" for m in movers], dtype=bool)

    def positions(self) -> np.ndarray:
        return np.array([[m.x, m.y] for m in self.movers], dtype=float).reshape(-1, 2)

    def advance(self, t_s: float, dt_s: float, rng: np.random.Generator, robot_xy: tuple[float, float],
                robot_radius_m: float) -> bool:
        """Move every mover from time t_s to t_s + dt_s; True if one of them touched the robot."""
        if not self.movers:
            return False
        touched = False
        for m in self.movers:
            m.bounced = False
            if m.mode == "wander":  # bounded random walk of the turn rate, then the heading
                m.turn_rate = float(np.clip(m.turn_rate + rng.normal(0.0, 0.5 * m.turn_rate_max_radps),
                                            -m.turn_rate_max_radps, m.turn_rate_max_radps))
                m.heading = math.remainder(m.heading + m.turn_rate * dt_s, math.tau)
        fastest = max(m.speed_mps for m in self.movers)
        n_sub = max(1, math.ceil(fastest * dt_s / SUBMOVE_M))
        robot = np.array(robot_xy, dtype=float)
        for i in range(1, n_sub + 1):
            pos = self.positions()
            cand = pos.copy()
            for j, m in enumerate(self.movers):
                if m.mode == "waypoints":
                    cand[j] = m.scripted_at(t_s + dt_s * i / n_sub)
                else:
                    step = m.speed_mps * dt_s / n_sub
                    cand[j] += step * np.array([math.cos(m.heading), math.sin(m.heading)])
            touched |= self._resolve(pos, cand, robot, robot_radius_m)
            for j, m in enumerate(self.movers):
                if m.mode == "waypoints" and (cand[j] != pos[j]).any():
                    m.heading = math.atan2(cand[j, 1] - pos[j, 1], cand[j, 0] - pos[j, 0])
                m.x, m.y = float(cand[j, 0]), float(cand[j, 1])
        return touched

    def _resolve(self, pos: np.ndarray, cand: np.ndarray, robot: np.ndarray, robot_r: float) -> bool:
        """Undo and mirror the candidate moves that make contact (in place); True if one touched the robot."""
        r = self.radii
        gaps, normals = [], []
        g, n = self.statics.distance(cand, r)
        gaps.append(g), normals.append(n)
        g, n = wall_distance(cand, r, self.bounds)
        gaps.append(g), normals.append(n)
        diff = cand - robot
        centre = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-12)
        robot_gap = centre - r - robot_r
        gaps.append(robot_gap), normals.append(diff / centre[:, None])
        gaps, normals = np.stack(gaps, axis=1), np.stack(normals, axis=1)  # (M, 3), (M, 3, 2)
        touched = bool((robot_gap < 0.0).any())
        hit = (gaps < 0.0).any(axis=1)
        for j in np.flatnonzero(hit & self.bouncing):
            k = int(np.argmin(gaps[j]))
            self._bounce(j, normals[j, k], pos, cand)
        # mover against mover, repeated until no pair overlaps (an undone move can uncover a new pair)
        for _ in range(len(self.movers) + 1):
            diff = cand[:, None, :] - cand[None, :, :]
            centre = np.hypot(diff[..., 0], diff[..., 1])
            overlap = centre - r[:, None] - r[None, :] < 0.0
            np.fill_diagonal(overlap, False)
            moved = (cand != pos).any(axis=1) & self.bouncing
            pairs = np.argwhere(overlap & moved[:, None])
            if not len(pairs):
                break
            for j, other in pairs:
                if (cand[j] != pos[j]).any():
                    self._bounce(j, diff[j, other] / max(centre[j, other], 1e-12), pos, cand)
        return touched

    def _bounce(self, j: int, normal: np.ndarray, pos: np.ndarray, cand: np.ndarray) -> None:
        m = self.movers[j]
        cand[j] = pos[j]
        m.heading, changed = _mirror(m.heading, normal)
        m.bounced |= changed
