"""Static obstacle shapes: one class per shape, and the set of an episode's shapes for distance queries.

A shape class says everything the plant needs about its kind (``StaticObstacle.shape`` in
bus_schemas/scenario.py): how to draw a random one (``random_static``), its bounding radius
(placement), the pybullet collision shape of its body, and its exact signed distance in the plane
(referee, bouncing movers). A new shape is one subclass of :class:`Shape` added to ``SHAPES``, its
name and size in the schema's ``SHAPE_SIZES``, its scalar gap in ``bus_schemas.geometry.disc_gap``
(the load-time check that movers start clear of it) and its drawing in
``orchestrator/record/plot.py`` and ``orchestrator/view/translate.py`` (both draw every shape that
is not a cylinder as a box). Every obstacle stands on the floor, ``height_m`` tall, and turns only
about z.

:class:`Shapes` holds the shapes of an episode as one array per kind, for vectorised queries. The
world message describes each placed :class:`Obstacle` by :meth:`Obstacle.as_map`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

__all__ = ["Box", "Cylinder", "Obstacle", "SHAPES", "Shape", "Shapes", "create_body"]


class Shape:
    """One kind of static obstacle; subclasses implement every method."""

    name: ClassVar[str]
    row_width: ClassVar[int]  # numbers per shape in a :class:`Shapes` array

    @staticmethod
    def row(x: float, y: float, yaw: float, size: tuple[float, ...]) -> list[float]:
        """The shape as one row of numbers (centre first)."""
        raise NotImplementedError

    @staticmethod
    def centre_gaps(rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(N, S) signed distance [m] from each of ``points`` (N, 2) to each shape of ``rows`` (S, width)."""
        raise NotImplementedError

    @staticmethod
    def point_gap(row: list[float], x: float, y: float) -> float:
        """``centre_gaps`` of one point and one shape (a row as a list), in floats: the same operations
        in the same order, np.hypot for the root (math.hypot rounds differently now and then)."""
        raise NotImplementedError

    @staticmethod
    def surface(row: np.ndarray, x: float, y: float) -> tuple[float, np.ndarray]:
        """(signed distance [m], unit normal pointing from the shape to the point) of one point."""
        raise NotImplementedError

    @staticmethod
    def bounding_radius(size: tuple[float, ...]) -> float:
        """Radius [m] of the smallest circle about the centre that holds the shape."""
        raise NotImplementedError

    @staticmethod
    def row_bounding_radii(rows: np.ndarray) -> np.ndarray:
        """``bounding_radius`` of each shape of ``rows`` (S, width): the broad phase of the movers."""
        raise NotImplementedError

    @staticmethod
    def row_inner_radii(rows: np.ndarray) -> np.ndarray:
        """Radius [m] of a circle about each centre that the shape holds (an upper bound of the gaps)."""
        raise NotImplementedError

    @staticmethod
    def collision_shape(p, client: int, size: tuple[float, ...], height_m: float) -> int:
        """A pybullet collision shape of the body, centred on its origin."""
        raise NotImplementedError

    @staticmethod
    def draw(rng: np.random.Generator, min_size_m: float, max_size_m: float) -> tuple[tuple[float, ...], float]:
        """(size, yaw [rad]) of a random one; sizes as ``random_static``'s radius or half side."""
        raise NotImplementedError


class Cylinder(Shape):
    """A disc in the plane; size (radius,)."""

    name = "cylinder"
    row_width = 3  # x, y, radius

    @staticmethod
    def row(x: float, y: float, yaw: float, size: tuple[float, ...]) -> list[float]:
        return [x, y, size[0]]

    @staticmethod
    def centre_gaps(rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        return np.hypot(points[:, 0:1] - rows[:, 0], points[:, 1:2] - rows[:, 1]) - rows[:, 2]

    @staticmethod
    def point_gap(row: list[float], x: float, y: float) -> float:
        return float(np.hypot(x - row[0], y - row[1])) - row[2]

    @staticmethod
    def surface(row: np.ndarray, x: float, y: float) -> tuple[float, np.ndarray]:
        cx, cy, r = row
        centre = math.hypot(x - cx, y - cy)
        normal = np.array([x - cx, y - cy]) / centre if centre > 1e-12 else np.array([1.0, 0.0])
        return centre - r, normal

    @staticmethod
    def bounding_radius(size: tuple[float, ...]) -> float:
        return size[0]

    @staticmethod
    def row_bounding_radii(rows: np.ndarray) -> np.ndarray:
        return rows[:, 2]

    @staticmethod
    def row_inner_radii(rows: np.ndarray) -> np.ndarray:
        return rows[:, 2]

    @staticmethod
    def collision_shape(p, client: int, size: tuple[float, ...], height_m: float) -> int:
        return p.createCollisionShape(p.GEOM_CYLINDER, radius=size[0], height=height_m, physicsClientId=client)

    @staticmethod
    def draw(rng: np.random.Generator, min_size_m: float, max_size_m: float) -> tuple[tuple[float, ...], float]:
        return (rng.uniform(min_size_m, max_size_m),), 0.0


class Box(Shape):
    """A rectangle turned by yaw; size (size_x, size_y) in its own frame."""

    name = "box"
    row_width = 6  # x, y, cos(yaw), sin(yaw), half x, half y

    @staticmethod
    def row(x: float, y: float, yaw: float, size: tuple[float, ...]) -> list[float]:
        return [x, y, math.cos(yaw), math.sin(yaw), size[0] / 2.0, size[1] / 2.0]

    @staticmethod
    def centre_gaps(rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        b = rows
        dx, dy = points[:, 0:1] - b[:, 0], points[:, 1:2] - b[:, 1]
        ax = np.abs(b[:, 2] * dx + b[:, 3] * dy) - b[:, 4]  # box frame
        ay = np.abs(b[:, 2] * dy - b[:, 3] * dx) - b[:, 5]
        return np.hypot(np.maximum(ax, 0.0), np.maximum(ay, 0.0)) + np.minimum(np.maximum(ax, ay), 0.0)

    @staticmethod
    def point_gap(row: list[float], x: float, y: float) -> float:
        bx, by, c, s, hx, hy = row
        dx, dy = x - bx, y - by
        ax = abs(c * dx + s * dy) - hx  # box frame
        ay = abs(c * dy - s * dx) - hy
        return float(np.hypot(max(ax, 0.0), max(ay, 0.0))) + min(max(ax, ay), 0.0)

    @staticmethod
    def surface(row: np.ndarray, x: float, y: float) -> tuple[float, np.ndarray]:
        bx, by, c, s, hx, hy = row
        qx, qy = c * (x - bx) + s * (y - by), c * (y - by) - s * (x - bx)
        ax, ay = abs(qx) - hx, abs(qy) - hy
        ox, oy = max(ax, 0.0), max(ay, 0.0)
        outside = math.hypot(ox, oy)
        sx, sy = math.copysign(1.0, qx), math.copysign(1.0, qy)
        if outside > 1e-12:
            nx, ny = sx * ox / outside, sy * oy / outside
        else:
            nx, ny = (sx, 0.0) if ax >= ay else (0.0, sy)
        return outside + min(max(ax, ay), 0.0), np.array([c * nx - s * ny, s * nx + c * ny])

    @staticmethod
    def bounding_radius(size: tuple[float, ...]) -> float:
        return math.hypot(*size) / 2

    @staticmethod
    def row_bounding_radii(rows: np.ndarray) -> np.ndarray:
        return np.hypot(rows[:, 4], rows[:, 5])

    @staticmethod
    def row_inner_radii(rows: np.ndarray) -> np.ndarray:
        return np.minimum(rows[:, 4], rows[:, 5])

    @staticmethod
    def collision_shape(p, client: int, size: tuple[float, ...], height_m: float) -> int:
        return p.createCollisionShape(p.GEOM_BOX, halfExtents=[size[0] / 2, size[1] / 2, height_m / 2],
                                      physicsClientId=client)

    @staticmethod
    def draw(rng: np.random.Generator, min_size_m: float, max_size_m: float) -> tuple[tuple[float, ...], float]:
        s = rng.uniform(min_size_m, max_size_m)
        size = (2 * s, 2 * rng.uniform(min_size_m, s))
        return size, rng.uniform(-math.pi, math.pi)


# The order is part of the seeded layout: random_static picks SHAPES' values by index.
SHAPES: dict[str, type[Shape]] = {cls.name: cls for cls in (Cylinder, Box)}


@dataclass(frozen=True)
class Obstacle:
    """An obstacle of the episode as built: its pybullet body and where it stood at t = 0."""

    id: int  # pybullet body id
    shape: str  # a key of SHAPES
    x: float  # at the start of the episode [m]
    y: float
    yaw: float  # [rad]; the start heading of a moving obstacle
    size: tuple[float, ...]  # as the shape's size: cylinder (radius,), box (size_x, size_y) [m]
    moving: bool = False

    def as_map(self) -> dict:
        """The obstacle as the world message carries it (bus_schemas.World.obstacles)."""
        return {
            "id": self.id, "shape": self.shape, "x": self.x, "y": self.y, "yaw": self.yaw,
            "size": list(self.size), "moving": self.moving,
        }

    @property
    def bounding_radius(self) -> float:
        return SHAPES[self.shape].bounding_radius(self.size)


def create_body(p, client: int, shape: str, x: float, y: float, yaw: float, size: tuple[float, ...],
                height_m: float) -> int:
    """A static (mass 0) pybullet body of the shape standing on the floor; its body id."""
    col = SHAPES[shape].collision_shape(p, client, size, height_m)
    orn = p.getQuaternionFromEuler([0, 0, yaw])
    return p.createMultiBody(0, col, basePosition=[x, y, height_m / 2], baseOrientation=orn, physicsClientId=client)


@dataclass(frozen=True)
class Shapes:
    """The static shapes of an episode: one (count, row_width) array per kind, in the order of SHAPES."""

    rows: tuple[np.ndarray, ...]

    @classmethod
    def empty(cls) -> Shapes:
        return cls(tuple(np.zeros((0, kind.row_width)) for kind in SHAPES.values()))

    def add(self, shape: str, x: float, y: float, yaw: float, size: tuple[float, ...]) -> Shapes:
        """A copy with one more shape."""
        i = list(SHAPES).index(shape)
        grown = np.vstack([self.rows[i], SHAPES[shape].row(x, y, yaw, size)])
        return Shapes(self.rows[:i] + (grown,) + self.rows[i + 1:])

    def __len__(self) -> int:
        return self.count

    @cached_property
    def count(self) -> int:
        """How many shapes (asked every control period: counted once)."""
        return sum(len(rows) for rows in self.rows)

    @cached_property
    def circles(self) -> np.ndarray:
        """(S, 3): centre x, y and bounding radius [m] of every shape, each kind in turn (a cheap
        lower bound of the gaps: no shape reaches beyond its circle)."""
        parts = [np.column_stack([rows[:, 0], rows[:, 1], kind.row_bounding_radii(rows)])
                 for kind, rows in zip(SHAPES.values(), self.rows, strict=True)]
        return np.vstack(parts).reshape(-1, 3)

    @cached_property
    def inner(self) -> np.ndarray:
        """(S,): ``Shape.row_inner_radii`` of every shape, in the order of ``circles``."""
        return np.concatenate([kind.row_inner_radii(rows) for kind, rows in zip(SHAPES.values(), self.rows,
                                                                                  strict=True)])

    @cached_property
    def listed(self) -> list[tuple[type[Shape], list[float]]]:
        """(kind, row as a list) of every shape, in the order of ``circles``."""
        return [(kind, row) for kind, rows in zip(SHAPES.values(), self.rows, strict=True) for row in rows.tolist()]

    def gaps(self, points: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Signed gap [m] of discs at ``points`` (N, 2) with ``radii`` (N,) to the nearest shape; +inf if none."""
        best = np.full(len(points), np.inf)
        for kind, rows in zip(SHAPES.values(), self.rows, strict=True):
            if len(rows):
                best = np.minimum(best, kind.centre_gaps(rows, points).min(axis=1))
        return best - radii

    def gap(self, x: float, y: float, radius: float) -> float:
        """``gaps`` of one disc, as a float: the same arithmetic without the arrays around it."""
        best, point = math.inf, np.array([[x, y]])
        for kind, rows in zip(SHAPES.values(), self.rows, strict=True):
            if len(rows):
                best = min(best, float(kind.centre_gaps(rows, point).min()))
        return best - radius

    def nearest(self, x: float, y: float, radius: float) -> tuple[float, np.ndarray]:
        """(signed gap [m], unit normal pointing from the shape to the disc) of one disc."""
        best, normal = math.inf, np.array([1.0, 0.0])
        for kind, rows in zip(SHAPES.values(), self.rows, strict=True):
            for row in rows:
                centre, n = kind.surface(row, x, y)
                if centre - radius < best:
                    best, normal = centre - radius, n
        return best, normal

    def distance(self, points: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed gap [m], unit normal pointing away from the shape) of each disc to the nearest shape."""
        out = [self.nearest(float(x), float(y), float(r)) for (x, y), r in zip(points, radii, strict=True)]
        return np.array([g for g, _ in out]), np.array([n for _, n in out]).reshape(-1, 2)
