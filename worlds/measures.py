"""Difficulty measures of a world, after BARN (Perille et al., "Benchmarking Metric Ground Navigation", 2020).

BARN measures a world on its C-space occupancy grid along the shortest collision-free path, each
measure averaged over the path's cells (dperille/jackal-map-creation, ``difficulty_quant.py``).
Here the grid is :mod:`worlds.grid`'s: cells of ``CELL_M`` = 5 cm over the arena; a cell is
*occupied* when its centre lies closer than rho = robot radius + 2.5 cm (half of the robot's diameter
plus 5 cm) to a static obstacle, a mover at t = 0 or the arena wall, else *free*. The *route* is the
shortest free route from the start to the goal as the grid finds it (:func:`worlds.grid.shortest_route`:
A* over the free cells, then pulled taut by straight cuts), and the *route points* are the points
along it every ``CELL_M`` (both ends included). With d(p) the exact distance
from p to the nearest obstacle surface or wall, and the cell of p the one holding it:

``route_length_m``
    Length of the route [m] (an episode's time can be scored against it / robot.max_v_mps).
``tortuosity``
    route_length_m divided by the straight distance from start to goal (BARN: arc over chord); 1 for
    a straight route.
``closest_obstacle_m``
    Mean over the route points of d(p) - rho: the distance from the point to the nearest occupied
    part of the C-space (BARN: distance to the closest obstacle cell), in metres.
``clearance_min_m``
    The least d(p) - rho over the route points: the spare clearance at the route's narrowest place
    (not a BARN measure). Near 0 wherever the route touches the C-space obstacles (round a corner,
    through a gap); it can dip a millimetre or so below 0 between two neighbouring free cells.
``visibility_m``
    Mean over the route points of the mean over the 8 grid directions (the axes and diagonals) of
    the free length seen from the point: the number of consecutive free cells from the point's cell
    (itself included) to the first occupied cell along the direction, times the step (CELL_M, or
    sqrt(2) CELL_M on a diagonal) (BARN: average visibility). The arena wall ends every ray.
``dispersion``
    Mean over the route points of the number of changes, going once round the circle, between rays
    that meet an occupied cell within ``DISPERSION_RADIUS_M`` and rays that do not, over 16 rays
    every 22.5 degrees, sampled every half cell (BARN: dispersion, 16 rays, a fixed radius): an even
    number from 0 (all open or all blocked) to 16; more openings around the robot, more choices.
``characteristic_dimension_m``
    Mean over the route points of the narrowest free width through the point: the least, over the
    4 axes (x, y and the two diagonals), of the free length seen in the two opposite directions
    along the axis, counting the point's cell once (BARN: characteristic dimension).

Every measure is a function of the scenario at t = 0 alone (movers where they start), so the same
file always measures the same.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bus_schemas.scenario import Scenario
from worlds.grid import CELL_M, Grid, clearance_at, make_grid, route_length, shortest_route

DISPERSION_RADIUS_M = 1.0  # how far the dispersion rays look [m]
MEASURE_NAMES = ("route_length_m", "tortuosity", "closest_obstacle_m", "clearance_min_m", "visibility_m",
                 "dispersion", "characteristic_dimension_m")
_AXES = ((1, 0), (0, 1), (1, 1), (1, -1))  # (di, dj): x, y and the diagonals


@dataclass(frozen=True)
class Measures:
    route_length_m: float
    tortuosity: float
    closest_obstacle_m: float
    clearance_min_m: float
    visibility_m: float
    dispersion: float
    characteristic_dimension_m: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def route_points(route: np.ndarray) -> np.ndarray:
    """Points along the route every CELL_M (each segment split evenly, so at most that apart), ends included."""
    pts = [route[0]]
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / CELL_M - 1e-9)))
        t = np.arange(1, n + 1)[:, None] / n
        pts.extend(a + t * (b - a))
    return np.array(pts)


def free_run(grid: Grid, cells: np.ndarray, di: int, dj: int) -> np.ndarray:
    """For each (row, column) of cells, how many consecutive free cells from it (itself included) along
    the grid direction (di, dj) before the first occupied cell or the grid's edge."""
    free = grid.free
    ny, nx = free.shape
    j, i = cells[:, 0].copy(), cells[:, 1].copy()
    count = np.zeros(len(cells), dtype=int)
    going = free[j, i]
    while going.any():
        count += going
        j, i = j + dj, i + di
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        going &= inside
        going[going] = free[j[going], i[going]]
    return count


def _visibility(grid: Grid, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean free length over the 8 directions, least free width over the 4 axes) of each cell [m]."""
    total = np.zeros(len(cells))
    width = np.full(len(cells), np.inf)
    for di, dj in _AXES:
        step = CELL_M * math.hypot(di, dj)
        ahead, behind = free_run(grid, cells, di, dj), free_run(grid, cells, -di, -dj)
        total += (ahead + behind) * step
        width = np.minimum(width, (np.maximum(ahead + behind - 1, 0)) * step)
    return total / 8.0, width


def _dispersion(grid: Grid, points: np.ndarray) -> np.ndarray:
    """Number of blocked/open changes round 16 rays of DISPERSION_RADIUS_M from each point."""
    angles = np.arange(16) * (math.tau / 16.0)
    t = np.arange(1, int(math.ceil(DISPERSION_RADIUS_M / (CELL_M / 2.0))) + 1) * (CELL_M / 2.0)
    t = np.minimum(t, DISPERSION_RADIUS_M)
    xs = points[:, 0, None, None] + np.cos(angles)[None, :, None] * t[None, None, :]
    ys = points[:, 1, None, None] + np.sin(angles)[None, :, None] * t[None, None, :]
    blocked = ~grid.free_at(xs, ys).all(axis=2)  # (N, 16); outside the grid counts as blocked
    return (blocked != np.roll(blocked, 1, axis=1)).sum(axis=1).astype(float)


def measure(sc: Scenario, route: np.ndarray, grid: Grid) -> Measures:
    """The measures of a scenario along its route (:func:`worlds.grid.shortest_route` on ``grid``)."""
    pts = route_points(route)
    length = route_length(route)
    chord = math.dist(route[0], route[-1])
    gap = clearance_at(sc, pts[:, 0], pts[:, 1]) - grid.inflate_m
    cells = np.array([grid.cell(x, y) for x, y in pts.tolist()], dtype=int)
    vis, width = _visibility(grid, cells)
    return Measures(
        route_length_m=length,
        tortuosity=length / chord if chord > 0 else 1.0,
        closest_obstacle_m=float(gap.mean()),
        clearance_min_m=float(gap.min()),
        visibility_m=float(vis.mean()),
        dispersion=float(_dispersion(grid, pts).mean()),
        characteristic_dimension_m=float(width.mean()),
    )


def measure_scenario(sc: Scenario) -> Measures | None:
    """The measures of a scenario, None if no free route joins its start and goal."""
    grid = make_grid(sc)
    route = shortest_route(sc, grid)
    return None if route is None else measure(sc, route, grid)
