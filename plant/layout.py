"""Where the obstacles of an episode stand at t = 0: the scenario's own, then the random ones from the seed.

Pure planning (no pybullet): the world builds one body per placement, in the order given here (the
statics, then the movers), which fixes their pybullet body ids.

Random statics (``random_static``) and random movers (``random_moving``) are placed by the same
rejection sampling (:func:`_rejection_sample`): draw a candidate, keep it if it stays
``keep_clear_m`` from the start and the goal, clear of the first ``path_clear_m`` of the path by the
robot's radius and a margin, and ``min_gap_m`` from everything placed before; else draw again, up to
PLACEMENT_TRIES times per obstacle. The two kinds differ only in what they draw and in how the gap to
the statics is measured: between bounding circles for a static, exactly (plant/obstacles.py) for a
mover. The random statics avoid the scenario's movers; the random movers avoid every static.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bus_schemas.scenario import RandomMoving, RandomStatic, Scenario, ScenarioError
from plant.movers import MOTIONS, Mover
from plant.obstacles import SHAPES, Shapes

__all__ = ["PLACEMENT_TRIES", "Layout", "Placement", "plan_layout"]

PLACEMENT_TRIES = 2000
PATH_MARGIN_M = 0.05  # added to the robot's radius around the kept-clear start of the path


@dataclass(frozen=True)
class Placement:
    """A static obstacle where it stands."""

    shape: str  # a key of plant.obstacles.SHAPES
    x: float  # [m]
    y: float
    yaw: float  # [rad]
    size: tuple[float, ...]  # [m], as the shape's size

    @property
    def bounding_radius(self) -> float:
        return SHAPES[self.shape].bounding_radius(self.size)


@dataclass
class Layout:
    """The obstacles of an episode at t = 0, statics and movers each in body order."""

    statics: list[Placement] = field(default_factory=list)
    shapes: Shapes = field(default_factory=Shapes.empty)  # the statics, for distance queries
    movers: list[Mover] = field(default_factory=list)

    def add_static(self, o: Placement) -> None:
        self.statics.append(o)
        self.shapes = self.shapes.add(o.shape, o.x, o.y, o.yaw, o.size)


@dataclass(frozen=True)
class _Candidate:
    x: float  # [m]
    y: float
    radius_m: float  # bounding radius
    item: Placement | Mover


def plan_layout(sc: Scenario, path: np.ndarray, rng_static: np.random.Generator,
                rng_moving: np.random.Generator) -> Layout:
    """The layout of ``sc`` on the resampled ``path``; random statics drawn from ``rng_static``, random
    movers from ``rng_moving``. Raises ScenarioError when the random obstacles find no room."""
    out = Layout()
    for spec in sc.static:
        out.add_static(Placement(spec.shape, spec.x, spec.y, math.radians(spec.yaw_deg), tuple(spec.size)))
    out.movers = [MOTIONS[spec.mode].start(spec, sc) for spec in sc.moving]
    rs, rm = sc.random_static, sc.random_moving

    def static_clear(c: _Candidate) -> bool:  # bounding circles
        return not any(math.hypot(o.x - c.x, o.y - c.y) < c.radius_m + o.bounding_radius + rs.min_gap_m
                       for o in out.statics)

    def mover_clear(c: _Candidate) -> bool:  # exact shapes
        return not out.shapes.gaps(np.array([[c.x, c.y]]), np.array([c.radius_m]))[0] < rm.min_gap_m

    _rejection_sample(sc, path, rs, out.movers, lambda: _draw_static(sc, rng_static), static_clear,
                      lambda c: out.add_static(c.item),
                      lambda n: f"random obstacle {n} of {rs.count} in the arena after {PLACEMENT_TRIES} tries; "
                                "lower random_static.count or the sizes")
    _rejection_sample(sc, path, rm, out.movers, lambda: _draw_mover(sc, rng_moving), mover_clear,
                      lambda c: out.movers.append(c.item),
                      lambda n: f"random moving obstacle {n} of {rm.count} after {PLACEMENT_TRIES} tries; "
                                "lower random_moving.count or the radii")
    return out


def _draw_static(sc: Scenario, rng: np.random.Generator) -> _Candidate:
    spec, kinds = sc.random_static, list(SHAPES.values())
    kind = kinds[int(rng.random() * len(kinds))]
    size, yaw = kind.draw(rng, spec.min_size_m, spec.max_size_m)
    br = kind.bounding_radius(size)
    x, y = _draw_centre(sc, rng, br)
    return _Candidate(x, y, br, Placement(kind.name, x, y, yaw, size))


def _draw_mover(sc: Scenario, rng: np.random.Generator) -> _Candidate:
    spec = sc.random_moving
    r = rng.uniform(spec.min_radius_m, spec.max_radius_m)
    x, y = _draw_centre(sc, rng, r)
    speed = rng.uniform(spec.min_speed_mps, spec.max_speed_mps)
    heading = rng.uniform(-math.pi, math.pi)
    motion = MOTIONS[spec.mode]
    return _Candidate(x, y, r, Mover(motion, r, speed, motion.turn_bound_radps(spec.turn_rate_max_degps),
                                     x, y, heading))


def _draw_centre(sc: Scenario, rng: np.random.Generator, radius_m: float) -> tuple[float, float]:
    """A centre drawn uniformly where a disc of ``radius_m`` lies inside the arena."""
    xmin, ymin, xmax, ymax = sc.arena.bounds
    return rng.uniform(xmin + radius_m, xmax - radius_m), rng.uniform(ymin + radius_m, ymax - radius_m)


def _rejection_sample(sc: Scenario, path: np.ndarray, spec: RandomStatic | RandomMoving, movers: list[Mover],
                      draw: Callable[[], _Candidate], statics_clear: Callable[[_Candidate], bool],
                      place: Callable[[_Candidate], None], what: Callable[[int], str]) -> None:
    """Place ``spec.count`` candidates from ``draw``, each clear of the start, the goal, the start of the
    path, the statics (``statics_clear``) and ``movers``, all as they stand when it is drawn."""
    keep = [np.array(sc.robot.start), path[-1]]
    clear_pts = _path_prefix(path, spec.path_clear_m)
    margin = sc.robot.radius_m + PATH_MARGIN_M

    def fits(c: _Candidate) -> bool:
        q = np.array([c.x, c.y])
        if any(np.linalg.norm(q - k) < c.radius_m + spec.keep_clear_m for k in keep):
            return False
        if len(clear_pts) and np.min(np.linalg.norm(clear_pts - q, axis=1)) < c.radius_m + margin:
            return False
        if not statics_clear(c):
            return False
        return not any(math.hypot(m.x - c.x, m.y - c.y) < c.radius_m + m.radius_m + spec.min_gap_m for m in movers)

    for n in range(spec.count):
        for _ in range(PLACEMENT_TRIES):
            candidate = draw()
            if fits(candidate):
                place(candidate)
                break
        else:
            raise ScenarioError(f"scenario {sc.name}: cannot place {what(n + 1)}, or enlarge arena.bounds")


def _path_prefix(path: np.ndarray, metres: float) -> np.ndarray:
    """The points of the resampled path within ``metres`` of its start along it."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    return path[along <= metres]
