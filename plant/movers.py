"""Moving obstacles: one class per motion mode, and the field that steps them all once per control period.

They follow the paper's section VI: their speed never exceeds a set fraction of the robot's maximum
speed and their heading changes at a bounded rate (checked on load, bus_schemas/scenario_rules.py).
They are cylinders moved kinematically in 2D by this module; the world teleports their pybullet bodies.
Modes (``MovingObstacle.mode``; a new one is a subclass of :class:`Motion` added to ``MOTIONS``):

- ``straight``: constant speed and heading.
- ``wander``: constant speed, turn rate a bounded random walk, |turn rate| <= turn_rate_max.
- ``cross_path``: ``straight`` from a start computed so that it crosses the path in front of the
  robot (paper Fig. 6, :func:`bus_schemas.scenario_rules.cross_path_start`).
- ``waypoints``: scripted, piecewise linear in time between ``waypoints`` at ``times_s``, holding
  the first point before the first time and the last point after the last time. Scripted movers
  follow their script through everything (they do not bounce).

The modes that bounce: a move that would touch an arena wall, a static obstacle, another mover or
the robot is not taken and the heading is mirrored about the contact normal (speed kept). A bounce
is the one heading change exempt from the turn-rate bound; it is flagged in ``Mover.bounced``.
Touching the robot is reported, and the referee counts it as a collision.

All randomness comes from the numpy Generator passed in (derived from the episode seed).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from bus_schemas.scenario import MovingObstacle, Scenario
from bus_schemas.scenario_rules import cross_path_start
from plant.obstacles import Shapes

__all__ = ["MOTIONS", "CrossPath", "Motion", "Mover", "MoverField", "Straight", "Waypoints", "Wander"]

SUBMOVE_M = 0.025  # longest straight move between two contact checks
NEAR_MARGIN_M = 1e-6  # the broad phase's allowance for rounding (plane geometry in metres)


@dataclass
class Mover:
    """One moving cylinder: its fixed parameters and its state."""

    motion: type[Motion]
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


class Motion:
    """How one mode moves; the defaults are a constant heading at a constant speed that bounces."""

    name: ClassVar[str]
    bounces: ClassVar[bool] = True  # False: scripted (:meth:`position_at`), followed through everything
    kicks: ClassVar[int] = 0  # standard normal draws per control period

    @classmethod
    def start(cls, spec: MovingObstacle, sc: Scenario) -> Mover:
        """The mover of an explicit ``[[moving]]`` entry, at its start."""
        return Mover(cls, spec.radius_m, spec.speed_mps, cls.turn_bound_radps(spec.turn_rate_max_degps),
                     spec.x, spec.y, math.radians(spec.heading_deg))

    @staticmethod
    def turn_bound_radps(turn_rate_max_degps: float) -> float:
        """The bound on the mode's own turn rate [rad/s]."""
        return 0.0

    @staticmethod
    def steer(m: Mover, dt_s: float, kicks: Iterator[float]) -> None:
        """Change the heading before the period's move, taking ``kicks`` of the period's normal draws."""

    @staticmethod
    def position_at(m: Mover, t_s: float) -> tuple[float, float]:
        """Where a scripted mover is at time t_s."""
        raise NotImplementedError


class Straight(Motion):
    name = "straight"


class Wander(Motion):
    name = "wander"
    kicks = 1

    @staticmethod
    def turn_bound_radps(turn_rate_max_degps: float) -> float:
        return math.radians(turn_rate_max_degps)

    @staticmethod
    def steer(m: Mover, dt_s: float, kicks: Iterator[float]) -> None:
        """A bounded random walk of the turn rate, then the heading."""
        top = m.turn_rate_max_radps
        m.turn_rate = min(max(m.turn_rate + 0.5 * top * next(kicks), -top), top)
        m.heading = math.remainder(m.heading + m.turn_rate * dt_s, math.tau)


class CrossPath(Motion):
    name = "cross_path"

    @classmethod
    def start(cls, spec: MovingObstacle, sc: Scenario) -> Mover:
        x, y, heading = cross_path_start(sc, spec)
        return Mover(cls, spec.radius_m, spec.speed_mps, 0.0, x, y, heading)


class Waypoints(Motion):
    name = "waypoints"
    bounces = False

    @classmethod
    def start(cls, spec: MovingObstacle, sc: Scenario) -> Mover:
        pts, times = np.array(spec.waypoints, dtype=float), np.array(spec.times_s, dtype=float)
        m = Mover(cls, spec.radius_m, 0.0, 0.0, float(pts[0, 0]), float(pts[0, 1]), 0.0, pts, times)
        if len(pts) > 1:
            d = pts[1] - pts[0]
            m.heading = math.atan2(d[1], d[0])
        return m

    @staticmethod
    def position_at(m: Mover, t_s: float) -> tuple[float, float]:
        return float(np.interp(t_s, m.times_s, m.waypoints[:, 0])), float(np.interp(t_s, m.times_s, m.waypoints[:, 1]))


MOTIONS: dict[str, type[Motion]] = {cls.name: cls for cls in (Straight, Wander, CrossPath, Waypoints)}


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
        self.bouncing = np.array([m.motion.bounces for m in movers], dtype=bool)
        self.speeds = np.array([m.speed_mps if m.motion.bounces else 0.0 for m in movers], dtype=float)
        self.scripted = [j for j, m in enumerate(movers) if not m.motion.bounces]
        self.kicks = sum(m.motion.kicks for m in movers)
        self._walls = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        self._top_speed_mps = float(self.speeds.max()) if movers else 0.0
        # the broad phase's scalars, and each mover's anchor (:meth:`_near`)
        self._radii, self._bounces, self._speeds = self.radii.tolist(), self.bouncing.tolist(), self.speeds.tolist()
        self._anchors: list[tuple[float, float, float] | None] = [None] * len(movers)
        self._has_statics = len(statics) > 0
        self._room_m = -math.inf  # no two movers' discs nearer than this (:meth:`_near`) when they were at
        self._room_xy: list[tuple[float, float]] = []
        self._per_period: tuple[float, int, np.ndarray, list[float]] | None = None  # :meth:`_substeps`
        self._keep(np.array([[m.x, m.y] for m in movers], dtype=float).reshape(-1, 2))

    def positions(self) -> np.ndarray:
        """(M, 2) centres [m], read-only: as built, then as :meth:`advance` left them (asked several
        times per control period: kept, not rebuilt)."""
        return self._xy

    def _keep(self, xy: np.ndarray) -> None:
        xy.setflags(write=False)
        self._xy = xy

    def advance(self, t_s: float, dt_s: float, rng: np.random.Generator, robot_xy: tuple[float, float],
                robot_radius_m: float) -> bool:
        """Move every mover from time t_s to t_s + dt_s; True if one of them touched the robot.

        A broad phase first bounds what each mover can touch within the period (:meth:`_near`), so
        the substeps test only those: the same contacts, bounces and positions as testing all."""
        if not self.movers:
            return False
        kicks = iter(rng.standard_normal(self.kicks).tolist()) if self.kicks else iter(())
        for m in self.movers:
            m.bounced = False
            m.motion.steer(m, dt_s, kicks)
        n_sub, step, reach = self._substeps(dt_s)
        pos = self.positions()
        heading = np.array([m.heading for m in self.movers])
        script = self._script(t_s, dt_s, n_sub, reach)
        rows, static_rows, pairs = self._near(reach, robot_xy, robot_radius_m)
        robot = np.array(robot_xy, dtype=float) if rows is not None else None
        touched = False
        direction = np.empty((len(self.movers), 2))  # np.stack([cos, sin], axis=1) without its checks
        move = None  # each mover's move of a substep, while no heading changes
        for i in range(1, n_sub + 1):
            if move is None:
                direction[:, 0], direction[:, 1] = np.cos(heading), np.sin(heading)
                move = step * direction
            cand = pos + move
            for j in self.scripted:
                cand[j] = script[j][i - 1]
            if rows is not None and self._resolve(pos, cand, heading, robot, robot_radius_m, rows, static_rows):
                touched = True
            if pairs:
                self._separate(pos, cand, heading)
            if self.scripted or ((rows is not None or pairs) and any(m.bounced for m in self.movers)):
                move = None  # a scripted mover turns along its script, a bounce mirrors the heading
            for j in self.scripted:
                if (cand[j] != pos[j]).any():
                    heading[j] = math.atan2(cand[j, 1] - pos[j, 1], cand[j, 0] - pos[j, 0])
            pos = cand
        for m, (x, y), h in zip(self.movers, pos.tolist(), heading.tolist(), strict=True):
            m.x, m.y, m.heading = x, y, h
        self._keep(pos)
        return touched

    def _script(self, t_s: float, dt_s: float, n_sub: int, reach: list[float]) -> dict[int, list]:
        """Where each scripted mover is at each substep of the period; its reach within it into ``reach``."""
        script = {}
        for j in self.scripted:
            m = self.movers[j]
            script[j] = [m.motion.position_at(m, t_s + dt_s * i / n_sub) for i in range(1, n_sub + 1)]
            reach[j] = max(math.hypot(x - m.x, y - m.y) for x, y in script[j])
        return script

    def _substeps(self, dt_s: float) -> tuple[int, np.ndarray, list[float]]:
        """(substeps of a period of dt_s, each bouncing mover's step (M, 1) [m], the farthest it gets
        from its start within the period [m] (a fresh list)); the same every period of an episode."""
        if self._per_period is None or self._per_period[0] != dt_s:
            n_sub = max(1, math.ceil(self._top_speed_mps * dt_s / SUBMOVE_M))
            self._per_period = (dt_s, n_sub, (self.speeds * (dt_s / n_sub))[:, None], [v * dt_s for v in self._speeds])
            self._room_m = -math.inf  # measured with another period's reach: measure again
        _, n_sub, step, reach = self._per_period
        return n_sub, step, list(reach)

    def _near(self, reach: list[float], robot_xy: tuple[float, float],
              robot_r: float) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
        """The broad phase of one period, the movers where ``self.movers`` has them and at most
        ``reach`` [m] from there within it: (the movers that may touch a wall, a static or the robot,
        in index order, None if none; which of those may touch a static; whether two movers may touch).
        Conservative by NEAR_MARGIN_M, so no contact the substeps would find is left out.

        The statics never move: each mover keeps an anchor (x, y, room), no static's bounding circle
        nearer than room [m] to (x, y), and the circles are measured again (for all such movers at
        once) only when that no longer shows the mover clear of them. Likewise the smallest room
        between two movers' discs, less what they can have moved since it was measured."""
        xmin, ymin, xmax, ymax = self.bounds
        rx, ry = robot_xy
        movers, n = self.movers, len(self.movers)
        near, outs, unsure = [False] * n, [0.0] * n, []
        for j, m in enumerate(movers):
            x, y = m.x, m.y
            out = outs[j] = self._radii[j] + reach[j] + NEAR_MARGIN_M  # how far the mover's disc gets from (x, y)
            near[j] = math.hypot(x - rx, y - ry) < out + robot_r
            if self._bounces[j]:
                near[j] |= min(x - xmin, xmax - x, y - ymin, ymax - y) < out
                anchor = self._anchors[j]
                if self._has_statics and (anchor is None or anchor[2] - math.hypot(x - anchor[0], y - anchor[1]) < out):
                    unsure.append(j)
        static = [False] * n
        if unsure:
            c = self.statics.circles
            xy = np.array([[movers[j].x, movers[j].y] for j in unsure])
            rooms = (np.hypot(xy[:, :1] - c[:, 0], xy[:, 1:] - c[:, 1]) - c[:, 2]).min(axis=1).tolist()
            for j, (x, y), room in zip(unsure, xy.tolist(), rooms, strict=True):
                self._anchors[j] = (x, y, room)
                static[j] = room < outs[j]
        if self.scripted:  # a script can move its mover any distance: measure every period
            pairs = self._pair_room(outs) < 0.0
        else:  # a pair's room shrinks by no more than what its two movers moved since it was measured
            room = self._room_m
            if room > 0.0:
                room -= 2.0 * max(math.hypot(m.x - x, m.y - y) for m, (x, y) in zip(movers, self._room_xy,
                                                                                    strict=True))
            if room <= 0.0:
                room = self._room_m = self._pair_room(outs)
                self._room_xy = [(m.x, m.y) for m in movers]
            pairs = room < 0.0
        rows = [j for j in range(n) if near[j] or static[j]]
        if not rows:
            return None, None, pairs
        return np.array(rows, dtype=int), np.array([static[j] for j in rows], dtype=bool), pairs

    def _pair_room(self, outs: list[float]) -> float:
        """The smallest gap [m] between the discs ``outs`` about the movers' centres, of the pairs with a
        bouncing mover (+inf if none): below zero, two movers may touch within the period."""
        movers, n, room = self.movers, len(self.movers), math.inf
        for a in range(n - 1):
            xa, ya, oa, ba = movers[a].x, movers[a].y, outs[a], self._bounces[a]
            for b in range(a + 1, n):
                if ba or self._bounces[b]:
                    mb = movers[b]
                    room = min(room, math.hypot(xa - mb.x, ya - mb.y) - oa - outs[b])
        return room

    def _resolve(self, pos: np.ndarray, cand: np.ndarray, heading: np.ndarray, robot: np.ndarray,
                 robot_r: float, rows: np.ndarray, static_rows: np.ndarray) -> bool:
        """Undo and mirror the candidate moves of ``rows`` that touch a wall, a static or the robot (in
        place); True if one touched the robot. Only ``static_rows`` of them are tested against the
        statics (:meth:`_near`: the others cannot reach one)."""
        r = self.radii[rows]
        at = cand[rows]
        xmin, ymin, xmax, ymax = self.bounds
        walls = np.empty((len(rows), 4))  # the gap to each wall, left, right, bottom, top
        walls[:, 0], walls[:, 1], walls[:, 2], walls[:, 3] = (at[:, 0] - xmin, xmax - at[:, 0], at[:, 1] - ymin,
                                                              ymax - at[:, 1])
        walls -= r[:, None]
        to_robot = at - robot
        centre = np.hypot(to_robot[:, 0], to_robot[:, 1])
        robot_gap = centre - r - robot_r
        static_gap = np.full(len(rows), np.inf)
        if static_rows.any():
            static_gap[static_rows] = self.statics.gaps(at[static_rows], r[static_rows])
        touched = bool((robot_gap < 0.0).any())
        hit = self.bouncing[rows] & ((static_gap < 0.0) | (walls.min(axis=1) < 0.0) | (robot_gap < 0.0))
        for i in np.flatnonzero(hit):
            j = int(rows[i])
            options = [(float(walls[i].min()), self._walls[int(np.argmin(walls[i]))])]
            if robot_gap[i] < 0.0:
                options.append((float(robot_gap[i]), to_robot[i] / max(centre[i], 1e-12)))
            if static_gap[i] < 0.0:
                options.append(self.statics.nearest(float(cand[j, 0]), float(cand[j, 1]), float(r[i])))
            self._bounce(j, min(options, key=lambda o: o[0])[1], pos, cand, heading)
        return touched

    def _separate(self, pos: np.ndarray, cand: np.ndarray, heading: np.ndarray) -> None:
        """Mover against mover, until no pair overlaps (an undone move can uncover one), in place."""
        r = self.radii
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

    def _bounce(self, j: int, normal: np.ndarray, pos: np.ndarray, cand: np.ndarray, heading: np.ndarray) -> None:
        cand[j] = pos[j]
        heading[j], changed = _mirror(float(heading[j]), normal)
        self.movers[j].bounced |= changed
