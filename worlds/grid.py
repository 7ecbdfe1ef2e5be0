"""The occupancy grid of a scenario at t = 0, and the shortest free route from its start to its goal.

The grid covers ``arena.bounds`` with square cells of :data:`CELL_M`; a cell stands for its centre.
:func:`clearance_at` is the exact distance from a point to the nearest obstacle surface (the static
obstacles, the movers where they are at t = 0, the arena walls), negative inside one; the grid keeps
it for every centre. A cell is free when that clearance is at least the inflation, the robot's
radius plus half of :data:`ROUTE_MARGIN_M` (:attr:`Grid.free`): a route through free cells is the
robot's diameter plus 5 cm wide. The route (:func:`shortest_route`) is an A* search over the
8-connected free cells (steps of 1 and sqrt(2) cells) from the start's cell to the goal's, then
shortened, in three passes, by straight segments whose points (every quarter cell) all keep the
inflation's clearance, exactly (:func:`_clear`). Pure numpy and the standard library.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from bus_schemas.scenario import Scenario
from bus_schemas.scenario_rules import cross_path_start

CELL_M = 0.05  # side of a grid cell [m]
ROUTE_MARGIN_M = 0.05  # the free route is the robot's diameter plus this wide
_SQRT2 = math.sqrt(2.0)
_STEPS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
          (1, 1, _SQRT2), (1, -1, _SQRT2), (-1, 1, _SQRT2), (-1, -1, _SQRT2))


def mover_discs(sc: Scenario) -> list[tuple[float, float, float]]:
    """(x, y, radius) of every explicit mover at t = 0."""
    discs = []
    for m in sc.moving:
        if m.mode == "waypoints":
            x, y = m.waypoints[0]
        elif m.mode == "cross_path":
            x, y, _ = cross_path_start(sc, m)
        else:
            x, y = m.x, m.y
        discs.append((float(x), float(y), m.radius_m))
    return discs


def clearance_at(sc: Scenario, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Signed distance [m] from each point (xs, ys) to the nearest obstacle surface or arena wall at t = 0."""
    xmin, ymin, xmax, ymax = sc.arena.bounds
    d = np.minimum(np.minimum(xs - xmin, xmax - xs), np.minimum(ys - ymin, ymax - ys))
    for o in sc.static:
        if o.shape == "cylinder":
            gap = np.hypot(xs - o.x, ys - o.y) - o.size[0]
        else:
            c, s = math.cos(math.radians(o.yaw_deg)), math.sin(math.radians(o.yaw_deg))
            ax = np.abs(c * (xs - o.x) + s * (ys - o.y)) - o.size[0] / 2.0
            ay = np.abs(c * (ys - o.y) - s * (xs - o.x)) - o.size[1] / 2.0
            gap = np.hypot(np.maximum(ax, 0.0), np.maximum(ay, 0.0)) + np.minimum(np.maximum(ax, ay), 0.0)
        d = np.minimum(d, gap)
    for x, y, r in mover_discs(sc):
        d = np.minimum(d, np.hypot(xs - x, ys - y) - r)
    return d


@dataclass(frozen=True)
class Grid:
    """The clearance of every cell centre of the arena, and the inflation that makes the C-space."""

    x0: float  # centre of cell (0, 0) [m]
    y0: float
    clearance: np.ndarray  # (ny, nx) [m], row j is y = y0 + j * CELL_M
    inflate_m: float  # a centre is free when its clearance is at least this

    @property
    def free(self) -> np.ndarray:
        return self.clearance >= self.inflate_m

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of the cell holding the point, clamped to the grid."""
        ny, nx = self.clearance.shape
        i = min(max(int(math.floor((x - self.x0) / CELL_M + 0.5)), 0), nx - 1)
        j = min(max(int(math.floor((y - self.y0) / CELL_M + 0.5)), 0), ny - 1)
        return j, i

    def centre(self, j: int, i: int) -> tuple[float, float]:
        return self.x0 + i * CELL_M, self.y0 + j * CELL_M

    def free_at(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Whether the cell holding each point is free (points outside the grid are not)."""
        ny, nx = self.clearance.shape
        i = np.floor((xs - self.x0) / CELL_M + 0.5).astype(int)
        j = np.floor((ys - self.y0) / CELL_M + 0.5).astype(int)
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        out = np.zeros(xs.shape, dtype=bool)
        out[inside] = self.free[j[inside], i[inside]]
        return out


def make_grid(sc: Scenario, margin_m: float = ROUTE_MARGIN_M) -> Grid:
    """The grid of the scenario at t = 0, inflated by the robot's radius plus ``margin_m`` / 2 (a route
    through free cells is the robot's diameter plus ``margin_m`` wide)."""
    xmin, ymin, xmax, ymax = sc.arena.bounds
    nx = max(1, int(math.floor((xmax - xmin) / CELL_M)))
    ny = max(1, int(math.floor((ymax - ymin) / CELL_M)))
    x0 = xmin + ((xmax - xmin) - (nx - 1) * CELL_M) / 2.0  # the cells centred in the arena
    y0 = ymin + ((ymax - ymin) - (ny - 1) * CELL_M) / 2.0
    xs, ys = np.meshgrid(x0 + CELL_M * np.arange(nx), y0 + CELL_M * np.arange(ny))
    return Grid(x0, y0, clearance_at(sc, xs, ys), sc.robot.radius_m + margin_m / 2.0)


def _astar(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
    """The shortest 8-connected path of free cells from start to goal (both included), None if none.
    A* with the octile distance (exact on an empty grid, so admissible and consistent), on the grid
    padded by one occupied cell (no bounds checks); ties go to the deeper node."""
    if not (free[start] and free[goal]):
        return None
    ny, nx = free.shape
    w = nx + 2
    padded = np.zeros((ny + 2, w), dtype=bool)
    padded[1:-1, 1:-1] = free
    rows, cols = np.divmod(np.arange(padded.size), w)
    dj, di = np.abs(rows - (goal[0] + 1)), np.abs(cols - (goal[1] + 1))
    heur = (np.maximum(dj, di) + (_SQRT2 - 1.0) * np.minimum(dj, di)).tolist()
    ok = padded.ravel().tolist()
    steps = [(dj * w + di, step) for dj, di, step in _STEPS]
    s, g = (start[0] + 1) * w + start[1] + 1, (goal[0] + 1) * w + goal[1] + 1
    best, parent = [math.inf] * padded.size, [-1] * padded.size
    best[s] = 0.0
    heap = [(heur[s], 0.0, s)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        _f, neg_g, k = pop(heap)
        if k == g:
            break
        cost = -neg_g
        if cost > best[k]:
            continue
        for off, step in steps:
            n = k + off
            new = cost + step
            if ok[n] and new < best[n]:
                best[n], parent[n] = new, k
                push(heap, (new + heur[n], -new, n))
    if best[g] == math.inf:
        return None
    cells, k = [], g
    while k != -1:
        j, i = divmod(k, w)
        cells.append((j - 1, i - 1))
        k = parent[k]
    return cells[::-1]


def _clear(sc: Scenario, grid: Grid, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every point of segment a-b, sampled every quarter cell, has at least the inflation's
    clearance. Clearance is 1-Lipschitz, so a point's cell centre bounds it within the distance
    between the two: only the points the bounds leave in doubt are measured exactly."""
    n = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / (CELL_M / 4.0))) + 1)
    t = np.linspace(0.0, 1.0, n)
    xs, ys = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
    ny, nx = grid.clearance.shape
    i = np.floor((xs - grid.x0) / CELL_M + 0.5).astype(int)
    j = np.floor((ys - grid.y0) / CELL_M + 0.5).astype(int)
    if i.min() < 0 or j.min() < 0 or i.max() >= nx or j.max() >= ny:
        return False
    off = np.hypot(xs - (grid.x0 + i * CELL_M), ys - (grid.y0 + j * CELL_M))
    centre = grid.clearance[j, i]
    if (centre + off < grid.inflate_m).any():
        return False
    doubt = centre - off < grid.inflate_m
    return not doubt.any() or bool((clearance_at(sc, xs[doubt], ys[doubt]) >= grid.inflate_m).all())


def _shorten(sc: Scenario, grid: Grid, points: np.ndarray) -> np.ndarray:
    """The polyline through points, shortened greedily: from each kept vertex straight on to the last of
    the following points it sees without a break."""
    out, anchor, k = [points[0]], 0, 1
    while k < len(points):
        if k + 1 < len(points) and _clear(sc, grid, points[anchor], points[k + 1]):
            k += 1
            continue
        out.append(points[k])
        anchor, k = k, k + 1
    return np.array(out)


def _resampled(route: np.ndarray, step: float) -> np.ndarray:
    """The route's vertices with points every ``step`` [m] or less between them."""
    pts = [route[0]]
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / step)))
        pts.extend(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.array(pts)


def shortest_route(sc: Scenario, grid: Grid | None = None) -> np.ndarray | None:
    """The free route (N, 2) [m] from the robot's start to the goal (the last path vertex) at t = 0,
    or None if there is none: the scenario is not solvable.

    The A* path, shortened forwards, then backwards and forwards again over the shortened route
    resampled every two cells (each pass pulls the corners the one before left loose)."""
    grid = grid or make_grid(sc)
    start, goal = np.array(sc.robot.start, dtype=float), np.array(sc.path.vertices[-1], dtype=float)
    cells = _astar(grid.free, grid.cell(*start), grid.cell(*goal))
    if cells is None:
        return None
    pts = np.array([start] + [grid.centre(j, i) for j, i in cells[1:-1]] + [goal], dtype=float)
    route = _shorten(sc, grid, pts)
    for backwards in (True, False):
        if len(route) > 2:
            dense = _resampled(route, 2 * CELL_M)
            route = _shorten(sc, grid, dense[::-1])[::-1] if backwards else _shorten(sc, grid, dense)
    return route


def route_length(route: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
