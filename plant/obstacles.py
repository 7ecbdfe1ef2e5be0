"""Obstacles in the plane: signed distances to the arena's static shapes, and moving cylinders.

Moving obstacles follow the paper's section VI: their speed never exceeds a set fraction of the
robot's maximum speed and their heading changes at a bounded rate (checked on load, see
bus_schemas/scenario.py). They are kinematic: this module moves them in 2D, the world teleports their
pybullet bodies. Modes:

- ``straight``: constant speed and heading.
- ``wander``: constant speed, turn rate a bounded random walk, |turn rate| <= turn_rate_max.
- ``cross_path``: ``straight`` from a start computed so that it crosses the path in front of the
  robot (paper Fig. 6, :func:`bus_schemas.scenario.cross_path_start`).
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

    def gaps(self, points: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Signed gap [m] of discs at ``points`` (N, 2) with ``radii`` (N,) to the nearest shape; +inf if none."""
        best = np.full(len(points), np.inf)
        if len(self.circles):
            c = self.circles
            gap = np.hypot(points[:, 0:1] - c[:, 0], points[:, 1:2] - c[:, 1]) - c[:, 2]
            best = gap.min(axis=1)
        if len(self.boxes):
            b = self.boxes
            dx, dy = points[:, 0:1] - b[:, 0], points[:, 1:2] - b[:, 1]
            ax = np.abs(b[:, 2] * dx + b[:, 3] * dy) - b[:, 4]  # box frame
            ay = np.abs(b[:, 2] * dy - b[:, 3] * dx) - b[:, 5]
            gap = np.hypot(np.maximum(ax, 0.0), np.maximum(ay, 0.0)) + np.minimum(np.maximum(ax, ay), 0.0)
            best = np.minimum(best, gap.min(axis=1))
        return best - radii

    def nearest(self, x: float, y: float, radius: float) -> tuple[float, np.ndarray]:
        """(signed gap [m], unit normal pointing from the shape to the disc) of one disc."""
        best, normal = math.inf, np.array([1.0, 0.0])
        for cx, cy, r in self.circles:
            centre = math.hypot(x - cx, y - cy)
            if centre - r - radius < best:
                best = centre - r - radius
                normal = np.array([x - cx, y - cy]) / centre if centre > 1e-12 else np.array([1.0, 0.0])
        for bx, by, c, s, hx, hy in self.boxes:
            qx, qy = c * (x - bx) + s * (y - by), c * (y - by) - s * (x - bx)
            ax, ay = abs(qx) - hx, abs(qy) - hy
            ox, oy = max(ax, 0.0), max(ay, 0.0)
            outside = math.hypot(ox, oy)
            gap = outside + min(max(ax, ay), 0.0) - radius
            if gap < best:
                best = gap
                sx, sy = math.copysign(1.0, qx), math.copysign(1.0, qy)
                if outside > 1e-12:
                    nx, ny = sx * ox / outside, sy * oy / outside
                else:
                    nx, ny = (sx, 0.0) if ax >= ay else (0.0, sy)
                normal = np.array([c * nx - s * ny, s * nx + c * ny])
        return best, normal

    def distance(self, points: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed gap [m], unit normal pointing away from the shape) of each disc to the nearest shape."""
        out = [self.nearest(float(x), float(y), float(r)) for (x, y), r in zip(points, radii, strict=True)]
        return np.array([g for g, _ in out]), np.array([n for _, n in out]).reshape(-1, 2)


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
        self.speeds = np.array([m.speed_mps if m.mode != "waypoints" else 0.0 for m in movers], dtype=float)
        self.bouncing = np.array([m.mode != "waypoints" for m in movers], dtype=bool)
        self.scripted = [j for j, m in enumerate(movers) if m.mode == "waypoints"]
        self.wandering = [j for j, m in enumerate(movers) if m.mode == "wander"]
        self._walls = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])

    def positions(self) -> np.ndarray:
        return np.array([[m.x, m.y] for m in self.movers], dtype=float).reshape(-1, 2)

    def advance(self, t_s: float, dt_s: float, rng: np.random.Generator, robot_xy: tuple[float, float],
                robot_radius_m: float) -> bool:
        """Move every mover from time t_s to t_s + dt_s; True if one of them touched the robot."""
        if not self.movers:
            return False
        kicks = iter(rng.standard_normal(len(self.wandering)).tolist()) if self.wandering else iter(())
        for m in self.movers:
            m.bounced = False
            if m.mode == "wander":  # bounded random walk of the turn rate, then the heading
                top = m.turn_rate_max_radps
                m.turn_rate = min(max(m.turn_rate + 0.5 * top * next(kicks), -top), top)
                m.heading = math.remainder(m.heading + m.turn_rate * dt_s, math.tau)
        n_sub = max(1, math.ceil(float(self.speeds.max()) * dt_s / SUBMOVE_M))
        robot = np.array(robot_xy, dtype=float)
        pos = self.positions()
        heading = np.array([m.heading for m in self.movers])
        step = self.speeds * (dt_s / n_sub)
        touched = False
        for i in range(1, n_sub + 1):
            cand = pos + step[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
            for j in self.scripted:
                cand[j] = self.movers[j].scripted_at(t_s + dt_s * i / n_sub)
            touched |= self._resolve(pos, cand, heading, robot, robot_radius_m)
            for j in self.scripted:
                if (cand[j] != pos[j]).any():
                    heading[j] = math.atan2(cand[j, 1] - pos[j, 1], cand[j, 0] - pos[j, 0])
            pos = cand
        for j, m in enumerate(self.movers):
            m.x, m.y, m.heading = float(pos[j, 0]), float(pos[j, 1]), float(heading[j])
        return touched

    def _resolve(self, pos: np.ndarray, cand: np.ndarray, heading: np.ndarray, robot: np.ndarray,
                 robot_r: float) -> bool:
        """Undo and mirror the candidate moves that make contact (in place); True if one touched the robot."""
        r = self.radii
        xmin, ymin, xmax, ymax = self.bounds
        walls = np.stack([cand[:, 0] - xmin, xmax - cand[:, 0], cand[:, 1] - ymin, ymax - cand[:, 1]], axis=1)
        walls -= r[:, None]
        to_robot = cand - robot
        centre = np.hypot(to_robot[:, 0], to_robot[:, 1])
        robot_gap = centre - r - robot_r
        static_gap = self.statics.gaps(cand, r)
        touched = bool((robot_gap < 0.0).any())
        hit = self.bouncing & ((static_gap < 0.0) | (walls.min(axis=1) < 0.0) | (robot_gap < 0.0))
        for j in np.flatnonzero(hit):
            options = [(float(walls[j].min()), self._walls[int(np.argmin(walls[j]))])]
            if robot_gap[j] < 0.0:
                options.append((float(robot_gap[j]), to_robot[j] / max(centre[j], 1e-12)))
            if static_gap[j] < 0.0:
                options.append(self.statics.nearest(float(cand[j, 0]), float(cand[j, 1]), float(r[j])))
            self._bounce(j, min(options, key=lambda o: o[0])[1], pos, cand, heading)
        if len(self.movers) > 1:  # mover against mover, until no pair overlaps (an undone move can uncover one)
            for _ in range(len(self.movers) + 1):
                diff = cand[:, None, :] - cand[None, :, :]
                dist = np.hypot(diff[..., 0], diff[..., 1])
                overlap = dist - r[:, None] - r[None, :] < 0.0
                np.fill_diagonal(overlap, False)
                moved = (cand != pos).any(axis=1) & self.bouncing
                pairs = np.argwhere(overlap & moved[:, None])
                if not len(pairs):
                    break
                for j, other in pairs:
                    if (cand[j] != pos[j]).any():
                        self._bounce(j, diff[j, other] / max(dist[j, other], 1e-12), pos, cand, heading)
        return touched

    def _bounce(self, j: int, normal: np.ndarray, pos: np.ndarray, cand: np.ndarray, heading: np.ndarray) -> None:
        cand[j] = pos[j]
        heading[j], changed = _mirror(float(heading[j]), normal)
        self.movers[j].bounced |= changed
