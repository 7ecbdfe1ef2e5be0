"""A map of what the scan has seen, and a route through it past what blocks the path: grid mapping and Dijkstra.

Not in Du & Wang: their system reacts to the current reading only, so a wall across the path with
one gap, a doorway off the path or a pocket is met by turning away from whatever is nearest, and
the robot can circle in front of the only way through. Here the readings are kept:

- **The map** (:class:`RouteMap`): an occupancy grid over the arena (Moravec and Elfes, "High
  resolution maps from wide angle sonar", ICRA 1985), one evidence count per cell: a static hit
  adds ``hit``, a ray passing through (up to ``clear_before_m`` short of its hit) takes ``miss``
  away, and a cell with at least ``occupied`` is an obstacle. Two neighbouring rays' hits nearer
  each other than the robot's diameter plus ``join_m`` are joined by a line of hits: the robot
  cannot pass between them, and the sparse rays of a far wall would otherwise leave it porous. Hits
  on tracks at least ``still_mps`` fast are not mapped (movers are the velocity-obstacle filter's);
  a mover that slips in is cleared again by the rays that later pass through where it was. The
  unknown is free: the route is planned optimistically and replanned as the world is seen (the
  free-space assumption of planning in unknown terrain, as in Koenig and Likhachev's D* Lite, 2002).
- **The local goal** (:meth:`RouteMap._local_goal`): the point of the path ``goal_past_m`` past the far
  side of the mapped obstacles that block it ahead (every run of them, joined by less than the
  robot's diameter plus ``join_m``, that starts within ``check_m`` of the robot's progress along the
  path), or ``check_m`` ahead with none. It only moves forward and never past the path's end; a
  route to the final goal would cut off every bend of the path beyond the obstacle.
- **The route** (:meth:`RouteMap.route`): Dijkstra from the local goal over the 8-connected cells whose
  clearance (the exact Euclidean distance transform of the obstacles) leaves the robot's disc
  ``margin_m``, with a cell cost that rises by up to ``clear_cost`` as the clearance falls below
  radius + ``comfort_m`` (the inflation of a navigation costmap, as in ROS navfn) and by
  ``path_cost`` per metre away from the path (capped at ``path_cap_m``), so the route keeps to the
  path wherever the path is free and leaves it only where it must. The search stops a little past
  the robot's own cost (the rest of the grid is searched only when a cell beyond is looked up). It
  is replanned every ``replan_s``, at once when a newly seen obstacle lies on it or on the path near the local goal or
  less than ``check_m`` past it, and when the robot comes within ``renew_m`` of the goal; between plans the route from
  the robot's cell follows the last plan's tree.
- :attr:`Route.deviates`: the route's next ``check_m`` leaves the path by more than ``deviate_m``
  (the path ahead is blocked). :attr:`Route.heading_err_rad`: the robot's heading against the
  direction to the point ``lookahead_m`` along the route, the error the tracking network steers out.

Pure: no I/O, no clock (time is counted in steps of the task's dt).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from bus_schemas.geometry import wrap_angle
from controller.base import ControllerError
from controller.parts.path_geometry import PathLine

# The plan's search stops at a cost of the robot's distance to the goal times the larger of _REACH and
# _REACH_GROW x the ratio of the two last seen at a plan, plus _REACH_PLUS_M (cost-metres): it speeds the
# search and changes nothing it finds
_REACH, _REACH_GROW, _REACH_PLUS_M = 2.0, 1.5, 1.0
_PLAIN_INT = 2.0**62  # a cell coordinate below this in size truncates to the same int in Python as in numpy
_LINE_T = np.linspace(0.0, 1.0, 12)[None, :]  # the carrot's line of sight, sampled from the robot to each point
_LINE_T.setflags(write=False)
_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1))


@functools.lru_cache(maxsize=4)
def _grid_graph(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 8-connected grid's edges in CSR order (read-only, built once per grid size): each edge's
    target cell, half its length in cells, the edges out of each cell (an edge's source cost is
    np.repeat(cost, degree)) and the CSR row pointer."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    ii, jj = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    src, dst, length = [], [], []
    for di, dj in _NEIGHBOURS:
        ok = (ii + di >= 0) & (ii + di < ny) & (jj + dj >= 0) & (jj + dj < nx)
        src.append(idx[ok])
        dst.append(idx[ii[ok] + di, jj[ok] + dj])
        length.append(np.full(int(ok.sum()), math.hypot(di, dj)))
    s, d, ln = np.concatenate(src), np.concatenate(dst), np.concatenate(length)
    order = np.lexsort((d, s))
    n = nx * ny
    structure = csr_matrix((np.zeros(len(d)), d[order], np.searchsorted(s[order], np.arange(n + 1))), shape=(n, n))
    out = (structure.indices, ln[order] * 0.5, np.diff(structure.indptr), structure.indptr)
    for a in out:
        a.setflags(write=False)
    return out


@dataclass(frozen=True)
class RouteConfig:
    """How the map is kept and the route planned and followed."""

    cell_m: float = 0.05  # grid cell edge [m] (coarser when the arena would need more than max_cells)
    max_cells: int = 60_000
    unknown_arena_m: float = 5.0  # without arena bounds: the path's bounding box widened by this [m]
    hit: int = 3  # evidence a static hit adds
    miss: int = 1  # evidence a ray passing through takes away
    occupied: int = 3  # evidence at or above this is an obstacle
    established: int = 9  # a track on a cell with this much evidence is the map's, not a mover
    top: int = 12  # evidence is clipped to [bottom, top]
    bottom: int = -3
    clear_before_m: float = 0.12  # a ray clears its cells up to this short of its hit [m]
    join_m: float = 0.05  # neighbouring hits nearer than the diameter plus this are one surface [m]
    margin_m: float = 0.04  # a cell is free with a clearance of the radius plus this (> half a diagonal) [m]
    comfort_m: float = 0.3  # the cost rises as the clearance falls below the radius plus this [m]
    clear_cost: float = 6.0  # the cost added at the free limit
    path_cost: float = 1.0  # cost added per metre away from the path ...
    path_cap_m: float = 1.5  # ... up to this distance [m]
    replan_s: float = 2.0  # a new plan at least this often [s]
    lookahead_m: float = 1.0  # the farthest route point the heading error is measured to [m]
    check_m: float = 2.0  # the route ahead this long is checked against the path [m]
    detour_m: float = 0.3  # the robot this far off the path is on a detour: the route is followed on [m]
    near_m: float = 0.5  # the route's clearance (which sets the speed) is the least over this much of it [m]
    deviate_m: float = 0.15  # the route leaves the path by more than this: the path ahead is blocked [m]
    still_mps: float = 0.15  # tracks at least this fast are movers, not mapped [m/s]
    goal_past_m: float = 0.5  # the local goal lies this far past the blocking obstacle's far side [m]
    renew_m: float = 0.5  # a robot this near the local goal (along the path) moves it on [m]

    def __post_init__(self) -> None:
        if self.cell_m <= 0.0 or self.max_cells < 100 or self.occupied <= 0 or self.hit <= 0 or self.miss < 0:
            raise ControllerError("route_map: need cell_m > 0, max_cells >= 100, occupied, hit > 0, miss >= 0")
        if not self.bottom < self.occupied <= self.established <= self.top:
            raise ControllerError("route_map: need bottom < occupied <= established <= top")


@dataclass(frozen=True)
class Route:
    """The route from the robot's cell as far as ``check_m`` ahead, and what it says."""

    points: np.ndarray  # (n, 2) cell centres from the robot on [m]
    deviates: bool  # it leaves the path by more than deviate_m within check_m
    heading_err_rad: float  # wrap(heading - direction to the lookahead point)
    clearance_m: float  # the least clearance of the robot's disc along its first near_m [m]


class RouteMap:
    """The occupancy grid of one episode and the routes planned on it."""

    def __init__(self, path: Sequence[tuple[float, float]], arena: Sequence[float], radius_m: float, dt_s: float,
                 config: RouteConfig | None = None) -> None:
        self.config = c = config or RouteConfig()
        pts = np.asarray(path, dtype=float)
        if len(arena) == 4:
            x0, y0, x1, y1 = (float(v) for v in arena)
        else:
            (x0, y0), (x1, y1) = pts.min(axis=0) - c.unknown_arena_m, pts.max(axis=0) + c.unknown_arena_m
        cell = max(c.cell_m, math.sqrt((x1 - x0) * (y1 - y0) / c.max_cells))
        self.cell_m, self.origin = cell, (x0, y0)
        self.nx, self.ny = max(3, math.ceil((x1 - x0) / cell)), max(3, math.ceil((y1 - y0) / cell))
        self.radius_m = float(radius_m)
        self._origin_col = np.array([[x0], [y0]], dtype=float)  # origin and last column and row, as (2, 1)
        self._last_col = np.array([[self.nx - 1], [self.ny - 1]])
        self.margin_m = max(c.margin_m, 0.71 * cell)  # more than half a cell's diagonal, however coarse the cells
        self.evidence = np.zeros((self.ny, self.nx), dtype=np.int16)
        self.walls = np.zeros((self.ny, self.nx), dtype=bool)
        if len(arena) == 4:  # the arena's walls are known: its border cells are obstacles
            self.walls[[0, -1], :] = True
            self.walls[:, [0, -1]] = True
        self._path = pts
        self._line = PathLine(pts)
        self._seg_m, self._cum_m = self._line.seg_m, self._line.cum_m
        self._goal_s = 0.0  # the local goal's arclength: it only moves forward
        self._path_dist, self._path_s = self._distance_to(pts)
        self._join_m = 2.0 * self.radius_m + c.join_m
        self._join_t = np.linspace(0.0, 1.0, max(2, math.ceil(self._join_m / (0.5 * self.cell_m)) + 1))
        self._around = np.array([di * self.nx + dj for di in (-1, 0, 1) for dj in (-1, 0, 1)])
        self._band = np.zeros(0, dtype=int)  # occupied cells seen on the path (flat indices)
        self._step_cache: tuple[float, np.ndarray] | None = None
        self._next_cache = np.zeros(0, dtype=int)
        self._edges()
        self._replan_steps = max(1, round(c.replan_s / dt_s))
        self._since_plan = self._replan_steps  # plan at the first call
        self._pred: np.ndarray | None = None
        self._dist: np.ndarray | None = None
        self._source, self._limit = -1, math.inf  # the last plan's goal cell and the cost its search stopped at
        self._robot = (-1, 1.0)  # the robot's cell at the last plan and its distance to the goal [m]
        self._ratio = 0.0  # the robot's cost to the goal over that distance, last seen
        self._clear: np.ndarray | None = None
        self._blocked_new = False
        self._walked: tuple[tuple[int, int], np.ndarray] | None = None  # the last walk, by (robot cell, plan)
        self.plans = 0

    # --- the grid --------------------------------------------------------------------------------

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of points (n, 2), clipped into the grid."""
        return self._rows_cols(xy[:, 0], xy[:, 1])

    def _rows_cols(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = np.minimum(np.maximum(((x - self.origin[0]) / self.cell_m).astype(int), 0), self.nx - 1)
        i = np.minimum(np.maximum(((y - self.origin[1]) / self.cell_m).astype(int), 0), self.ny - 1)
        return i, j

    def _flat(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The flat cell index of each point (x, y), clipped into the grid."""
        i, j = self._rows_cols(x, y)
        return i * self.nx + j

    def _row_col(self, x: float, y: float) -> tuple[int, int] | None:
        """Row and column of one point, clipped into the grid: :meth:`_rows_cols`'s operations in plain
        floats (the same IEEE arithmetic, and int() truncates as numpy's cast does), without numpy's
        cost per call; None where that cast is no plain truncation (not finite, or too large)."""
        fx, fy = (x - self.origin[0]) / self.cell_m, (y - self.origin[1]) / self.cell_m
        if not (abs(fx) < _PLAIN_INT and abs(fy) < _PLAIN_INT):
            return None
        return min(max(int(fy), 0), self.ny - 1), min(max(int(fx), 0), self.nx - 1)

    def _flat_xy(self, xy: np.ndarray) -> np.ndarray:
        """:meth:`_flat` of points stacked as (2, n) x and y: the same operations, one numpy call for both."""
        q = ((xy - self._origin_col) / self.cell_m).astype(int)
        np.maximum(q, 0, out=q)
        np.minimum(q, self._last_col, out=q)
        return q[1] * self.nx + q[0]

    def _cell_of(self, x: float, y: float) -> int:
        """The flat cell index of one point."""
        rc = self._row_col(x, y)
        if rc is None:
            return int(self._flat(np.array([x]), np.array([y]))[0])
        return rc[0] * self.nx + rc[1]

    def _centres(self, ids: np.ndarray) -> np.ndarray:
        """(n, 2) centres of the cells of flat indices ``ids`` [m]."""
        out = np.empty((len(ids), 2))  # np.stack(..., axis=-1) without its checks
        out[:, 0] = self.origin[0] + (ids % self.nx + 0.5) * self.cell_m
        out[:, 1] = self.origin[1] + (ids // self.nx + 0.5) * self.cell_m
        return out

    def covers(self, x: float, y: float) -> bool:
        """Whether (x, y) lies on the grid."""
        return 0.0 <= x - self.origin[0] < self.nx * self.cell_m and 0.0 <= y - self.origin[1] < self.ny * self.cell_m

    def _distance_to(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each cell's distance to the polyline ``pts`` [m] (the distance transform of its cells) and the
        arclength along it of its nearest point there [m]."""
        seg = np.diff(pts, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        n = np.maximum(np.ceil(length / (0.5 * self.cell_m)).astype(int), 1)
        frac = [np.linspace(0.0, 1.0, k, endpoint=False) for k in n]
        dense = np.concatenate([a + f[:, None] * s for a, s, f in zip(pts[:-1], seg, frac, strict=True)] + [pts[-1:]])
        start = np.concatenate([[0.0], np.cumsum(length)])
        arc = np.concatenate([s0 + f * ln for s0, f, ln in zip(start[:-1], frac, length, strict=True)] + [start[-1:]])
        mask = np.ones((self.ny, self.nx), dtype=bool)
        s_of = np.zeros((self.ny, self.nx))
        i, j = self._cells(dense)
        mask[i, j] = False
        s_of[i, j] = arc
        dist, (ni, nj) = distance_transform_edt(mask, return_indices=True)
        return dist * self.cell_m, s_of[ni, nj]

    def _edges(self) -> None:
        """The 8-connected grid graph: its structure, shared by every map of this grid's size, and its
        own weights, which each plan writes in place."""
        self._dst, self._half_len, self._degree, indptr = _grid_graph(self.nx, self.ny)
        n = self.nx * self.ny
        self._graph = csr_matrix((np.zeros(len(self._dst)), self._dst, indptr), shape=(n, n))

    def mapped(self, points: Sequence[complex]) -> np.ndarray:
        """Whether each point lies on or next to (one cell) a cell of the map seen as an obstacle again and
        again (evidence at least ``established``): a wall, whatever its track's velocity says (a wall
        seen at a grazing angle splits into clusters that slide). A mover is not mapped while it moves,
        so a track that moves away from where it stood is a mover again within a cell."""
        if not len(points):
            return np.zeros(0, dtype=bool)
        cells = [self._row_col(p.real, p.imag) for p in points]  # a few tracks: plain floats, not numpy
        if any(rc is None for rc in cells):
            z = np.asarray(points, dtype=complex)
            i, j = self._cells(np.stack([z.real, z.imag], axis=-1))
            cells = list(zip(i.tolist(), j.tolist(), strict=True))
        ny, nx = self.ny, self.nx  # a cell's eight neighbours lie on the grid (the border is known)
        flat = np.array([min(max(i, 1), ny - 2) * nx + min(max(j, 1), nx - 2) for i, j in cells])
        around = flat[:, None] + self._around[None, :]  # (n, 9): each cell and its neighbours
        near = ((self.evidence.reshape(-1)[around] >= self.config.established) | self.walls.reshape(-1)[around]
                ).any(axis=1)
        return near

    def occupied(self) -> np.ndarray:
        return (self.evidence >= self.config.occupied) | self.walls

    def _any_occupied(self, cells: np.ndarray) -> bool:
        """Whether any of the flat-indexed ``cells`` is an obstacle (without a pass over the grid)."""
        return bool(((self.evidence.reshape(-1)[cells] >= self.config.occupied) | self.walls.reshape(-1)[cells]).any())

    # --- seeing ----------------------------------------------------------------------------------

    def observe(self, pose: tuple[float, float, float], ranges_m: Sequence[float], angles_rad: np.ndarray,
                max_range_m: float, points: Sequence[complex] = (), velocities: Sequence[complex] = ()) -> None:
        """One reading into the map: misses along every ray, hits of what is not a mover."""
        c = self.config
        self._since_plan += 1  # steps, counted whether or not a route is asked for: a plan is never older
        x, y, theta = pose
        r = np.asarray(ranges_m, dtype=float)
        r = np.where(np.isfinite(r), r, max_range_m)
        hit = r < max_range_m - 1e-6
        a = theta + angles_rad
        heading = np.empty((2, len(a)))  # x and y stacked: each step below is one numpy call for both
        heading[0], heading[1] = np.cos(a), np.sin(a)
        base = np.array([[x], [y]])
        steps = self._steps(max_range_m)
        along = steps[None, :] < np.where(hit, r - c.clear_before_m, r)[:, None]
        ev = self.evidence.reshape(-1)  # a view: the grid's cells in flat order
        free = self._flat_xy((base[:, :, None] + steps[None, None, :] * heading[:, :, None])[:, along])
        if free.size:
            ev[free] = np.maximum(ev[free] - c.miss, c.bottom)
        h = base + r * heading  # the hits, (2, n)
        hx, hy = h[0], h[1]
        static = hit.copy()
        movers = np.asarray([p for p, v in zip(points, velocities, strict=True) if abs(v) >= c.still_mps],
                            dtype=complex)
        if movers.size:
            near = np.abs((hx + 1j * hy)[:, None] - movers[None, :]).min(axis=1) < 2.0 * self.cell_m
            static &= ~near
        nxt = self._next_ray(len(r))
        join = static & static[nxt] & (np.hypot(hx[nxt] - hx, hy[nxt] - hy) < self._join_m)
        k = np.flatnonzero(join)  # each joined pair as a line of points half a cell apart (or closer)
        t = self._join_t[None, None, :]
        lines = (h[:, k, None] + t * (h[:, nxt[k], None] - h[:, k, None])).reshape(2, -1)
        cells = self._flat_xy(np.concatenate([h[:, static], lines], axis=1))
        if not cells.size:
            return
        was = ev[cells] >= c.occupied
        ev[cells] = np.minimum(ev[cells] + c.hit, c.top)
        new = cells[~was & (ev[cells] >= c.occupied)]
        if new.size:
            self._seen_near_path(new)
            if self._pred is not None and not self._blocked_new:
                self._blocked_new = self._on_route(new, pose)

    def _next_ray(self, n: int) -> np.ndarray:
        """Each ray's neighbour (the next one round): 1, 2, ..., n - 1, 0."""
        if self._next_cache.size != n:
            self._next_cache = np.roll(np.arange(n), -1)
        return self._next_cache

    def _steps(self, max_range_m: float) -> np.ndarray:
        if self._step_cache is None or self._step_cache[0] != max_range_m:
            self._step_cache = (max_range_m, np.arange(0.0, max_range_m, self.cell_m))
        return self._step_cache[1]

    def _seen_near_path(self, cells: np.ndarray) -> None:
        """Remember the newly occupied cells near enough the path to turn the route off it."""
        c = self.config
        band = cells[self._path_dist.reshape(-1)[cells] < self.radius_m + c.comfort_m]
        if band.size:
            self._band = np.union1d(self._band, band)
            # one near the local goal, or less than check_m past it (what the robot will soon see ahead),
            # may move it: plan again
            s = self._path_s.reshape(-1)[band]
            near = self._goal_s - self.radius_m - c.comfort_m - c.goal_past_m
            past = self._goal_s + c.check_m
            if self._pred is not None and bool(((s > near) & (s < past)).any()):
                self._blocked_new = True

    def progress_m(self, segment: int, fraction: float) -> float:
        """The arclength along the path of a place on it: ``fraction`` of the way along ``segment`` [m]."""
        return self._line.at(segment, fraction)

    def _here_s(self, pose: tuple[float, float, float], progress_s: float | None) -> float:
        """The robot's place along the path: the tracker's progress, else its nearest path point's."""
        if progress_s is not None:
            return float(progress_s)
        return float(self._path_s.reshape(-1)[self._cell_of(pose[0], pose[1])])

    def _band_s(self) -> np.ndarray:
        """The arclengths along the path of the occupied cells seen on it [m]."""
        ev = self.evidence.reshape(-1)
        band = self._band[ev[self._band] >= self.config.occupied] if self._band.size else self._band
        return self._path_s.reshape(-1)[band]

    def blocked_ahead(self, pose: tuple[float, float, float], progress_s: float | None = None) -> bool:
        """Whether an obstacle of the map blocks the path within check_m ahead of the robot's place on
        it (``progress_s``, the tracker's arclength, else the nearest path point's), or the robot is off
        the path by more than detour_m (on a detour, which the route finishes): only then, or when
        avoiding, is a route needed."""
        if not self._band.size or not self.covers(pose[0], pose[1]):
            return False
        robot = self._cell_of(pose[0], pose[1])
        if self._path_dist.reshape(-1)[robot] > self.config.detour_m:
            return True
        ahead = self._band_s() - self._here_s(pose, progress_s)
        return bool(((ahead > -self.radius_m) & (ahead < self.config.check_m)).any())

    def _local_goal(self, here_s: float) -> tuple[float, float]:
        """The point of the path the route runs to: goal_past_m past the far side of the obstacles that
        block the path ahead (every run of them, joined by less than the robot's diameter, that starts
        within check_m), or check_m ahead with none; never behind an earlier one, never past the
        path's end. A route to the final goal would cut every bend of the path beyond the obstacle."""
        c = self.config
        s = np.sort(self._band_s())
        s = s[s > here_s - self.radius_m]
        end = here_s + c.check_m
        if s.size and s[0] < here_s + c.check_m:
            cut = np.flatnonzero(np.diff(s) > 2.0 * self.radius_m + c.join_m)  # the runs: s[start] .. s[last]
            starts, lasts = np.concatenate([[0], cut + 1]), np.concatenate([cut, [s.size - 1]])
            run = int(np.flatnonzero(s[starts] < here_s + c.check_m)[-1])  # the last run that starts in check_m
            end = float(s[lasts[run]]) + self.radius_m + c.comfort_m + c.goal_past_m
        self._goal_s = min(max(self._goal_s, end), float(self._cum_m[-1]))
        k = min(int(np.searchsorted(self._cum_m, self._goal_s, side="right")) - 1, len(self._seg_m) - 1)
        t = (self._goal_s - self._cum_m[k]) / max(self._seg_m[k], 1e-12)
        x, y = self._path[k] + min(max(t, 0.0), 1.0) * (self._path[k + 1] - self._path[k])
        return float(x), float(y)

    def _on_route(self, cells: np.ndarray, pose: tuple[float, float, float]) -> bool:
        """Whether any of the newly occupied ``cells`` (flat indices) comes within the robot's disc of the
        route ahead."""
        route = self._walk(pose)
        if route is None or not len(route):
            return True
        centres = self._centres(cells)
        ci = centres[:, 0] + 1j * centres[:, 1]
        ri = route[:, 0] + 1j * route[:, 1]
        return bool(np.abs(ci[:, None] - ri[None, :]).min() < self.radius_m + self.margin_m)

    # --- planning --------------------------------------------------------------------------------

    def _plan(self, goal: tuple[float, float], pose: tuple[float, float, float]) -> None:
        """Dijkstra from ``goal`` over the free cells, with the cost of clearance and path distance, as
        far as a little past the robot at ``pose``."""
        c = self.config
        occupied = self.occupied()
        clear = distance_transform_edt(~occupied) * self.cell_m if occupied.any() else np.full(occupied.shape, np.inf)
        free = (clear >= self.radius_m + self.margin_m).ravel()
        short = np.clip((self.radius_m + c.comfort_m - clear) / max(c.comfort_m - self.margin_m, 1e-9), 0.0, 1.0)
        cost = (1.0 + c.clear_cost * short * short + c.path_cost * np.minimum(self._path_dist, c.path_cap_m)).ravel()
        cost[~free] = np.inf  # an edge into or out of a cell that is not free costs inf: the sum below is inf
        graph = self._graph
        weight = np.add(np.repeat(cost, self._degree), cost[self._dst], out=graph.data)
        np.multiply(weight, self._half_len, out=weight)
        np.multiply(weight, self.cell_m, out=weight)
        gi, gj = self._goal_cell(clear, goal)
        self._source = gi * self.nx + gj
        # The search stops at a cost a little past the robot's (every edge costs at least its length, so
        # the robot's cost is at least its distance to the goal; mostly less than twice that, more on a
        # detour, as the ratio last seen tells): cells beyond are left unreached, and the search costs
        # a few ms instead of the whole grid's ~14. Where it reaches, it takes the same cells from its
        # queue in the same order as the whole search, so its costs and tree are the same: scipy's
        # Dijkstra (since 1.14, a priority queue) takes equal costs in an order of the cells alone, not
        # of what else is queued (checked cell by cell in 3,135 plans, and in the tests). A look-up of a
        # cell it did not reach runs the whole search.
        gx, gy = self.origin[0] + (gj + 0.5) * self.cell_m, self.origin[1] + (gi + 0.5) * self.cell_m
        self._robot = self._cell_of(pose[0], pose[1]), max(math.hypot(pose[0] - gx, pose[1] - gy), self.cell_m)
        self._limit = max(_REACH, _REACH_GROW * self._ratio) * self._robot[1] + _REACH_PLUS_M
        self._dist, pred = dijkstra(graph, directed=True, indices=self._source, return_predecessors=True,
                                    limit=self._limit)
        self._pred, self._clear = pred, clear
        self._since_plan, self._blocked_new = 0, False
        self.plans += 1
        self._learn()

    def _search_all(self) -> None:
        """The last plan's search over the whole grid (the same weights and source, no limit)."""
        self._dist, self._pred = dijkstra(self._graph, directed=True, indices=self._source,
                                          return_predecessors=True)
        self._limit = math.inf
        self._learn()

    def _learn(self) -> None:
        """The robot's cost to the goal over its distance, at the last plan, where the search reached it."""
        assert self._dist is not None
        cost = float(self._dist[self._robot[0]])
        if math.isfinite(cost):
            self._ratio = cost / self._robot[1]

    def _goal_cell(self, clear: np.ndarray, goal: tuple[float, float]) -> tuple[int, int]:
        """The goal's cell, or the freest cell within a radius of it when the goal's is not free."""
        i, j = divmod(self._cell_of(*goal), self.nx)
        if clear[i, j] >= self.radius_m + self.margin_m:
            return i, j
        k = max(1, round(2.0 * self.radius_m / self.cell_m))
        win = clear[max(0, i - k):i + k + 1, max(0, j - k):j + k + 1]
        di, dj = np.unravel_index(int(np.argmax(win)), win.shape)
        return max(0, i - k) + int(di), max(0, j - k) + int(dj)

    def _start(self, pose: tuple[float, float, float]) -> int | None:
        """The robot's cell, or the best reachable one within its radius (in a tight gap its own cell may
        not leave the margin); None when nothing near the robot reaches the goal.

        After a bounded search the answer is the whole search's: a free cell it did not reach (beyond
        its limit, or cut off) runs the whole search. A cell that is not free (but the goal's) is reached by neither, so
        the window decides; its best score there is the whole search's when it is at most the limit,
        as every cell beyond the limit scores more than the limit; otherwise the whole search runs."""
        assert self._dist is not None and self._clear is not None
        i, j = divmod(self._cell_of(pose[0], pose[1]), self.nx)
        cell = i * self.nx + j
        if (not math.isfinite(self._dist[cell]) and math.isfinite(self._limit)
                and self._clear.reshape(-1)[cell] >= self.radius_m + self.margin_m):
            self._search_all()
        if math.isfinite(self._dist[cell]):
            return cell
        found = self._window(i, j)
        if math.isfinite(self._limit) and not (found is not None and found[1] <= self._limit):
            self._search_all()
            found = self._window(i, j)
        return None if found is None else found[0]

    def _window(self, i: int, j: int) -> tuple[int, float] | None:
        """The reached cell within the robot's radius of cell (i, j) of least cost plus 3 x its distance
        from (i, j), with that score; None when no cell there is reached."""
        assert self._dist is not None
        k = max(1, round(self.radius_m / self.cell_m))
        i0, j0 = max(0, i - k), max(0, j - k)
        win = self._dist.reshape(self.ny, self.nx)[i0:i + k + 1, j0:j + k + 1]
        if not np.isfinite(win).any():
            return None
        ii, jj = np.meshgrid(np.arange(win.shape[0]) + i0, np.arange(win.shape[1]) + j0, indexing="ij")
        score = win + np.hypot(ii - i, jj - j) * self.cell_m * 3.0
        best = int(np.argmin(score))
        di, dj = np.unravel_index(best, win.shape)
        return (i0 + int(di)) * self.nx + j0 + int(dj), float(score.reshape(-1)[best])

    def _walk(self, pose: tuple[float, float, float]) -> np.ndarray | None:
        """The last plan's route from the robot, check_m long (cell centres), or None."""
        if self._pred is None:
            return None
        cell = self._cell_of(pose[0], pose[1])
        if self._walked is not None and self._walked[0] == (cell, self.plans):
            return self._walked[1]
        node = self._start(pose)
        if node is None:
            return None
        cells, travelled = [node], 0.0
        while travelled < self.config.check_m:
            nxt = int(self._pred[node])
            if nxt < 0:
                break
            travelled += self.cell_m * (1.0 if abs(nxt - node) in (1, self.nx) else math.sqrt(2.0))
            cells.append(nxt)
            node = nxt
        points = self._centres(np.asarray(cells))
        self._walked = ((cell, self.plans), points)
        return points

    def _carrot(self, points: np.ndarray, pose: tuple[float, float, float]) -> tuple[float, float]:
        """The farthest route point within lookahead_m that the robot sees in a straight line on the map
        (every point of the line at least as clear as the robot's disc may be, or as the robot is now),
        so the robot does not cut a corner of the route into a wall's end; else the route's second point."""
        assert self._clear is not None
        c = self.config
        dist = np.hypot(points[:, 0] - pose[0], points[:, 1] - pose[1])
        within = dist <= c.lookahead_m
        within[0] = False  # the robot's own cell is no carrot
        ahead = np.flatnonzero(within)
        clear = self._clear.reshape(-1)
        here = clear[self._cell_of(pose[0], pose[1])]
        need = min(self.radius_m + self.margin_m, float(here)) - 1e-9
        if not ahead.size:
            return float(points[1, 0]), float(points[1, 1])
        t = _LINE_T  # every candidate's line at once: (K, 12)
        seen = clear[self._flat(pose[0] + t * (points[ahead, :1] - pose[0]),
                                pose[1] + t * (points[ahead, 1:] - pose[1]))].min(axis=1) >= need
        k = int(ahead[np.flatnonzero(seen)[-1]]) if seen.any() else 1
        return float(points[k, 0]), float(points[k, 1])

    def route(self, pose: tuple[float, float, float], progress_s: float | None = None) -> Route | None:
        """The route from the robot to the local goal (replanned when due, or when the robot nears the
        goal), or None when the map leaves no way there. ``progress_s``: as for :meth:`blocked_ahead`."""
        if not self.covers(pose[0], pose[1]):  # off the map (beyond the arena): nothing to plan on
            return None
        here = self._here_s(pose, progress_s)
        near_goal = self._goal_s < self._cum_m[-1] and here > self._goal_s - self.config.renew_m
        if self._pred is None or self._blocked_new or self._since_plan >= self._replan_steps or near_goal:
            self._plan(self._local_goal(here), pose)
        points = self._walk(pose)
        if points is not None and self._since_plan > 0 and self._any_occupied(
                self._flat(points[:, 0], points[:, 1])):  # the route runs into what was seen since
            self._plan(self._local_goal(here), pose)
            points = self._walk(pose)
        if points is None or len(points) < 2:
            return None
        c = self.config
        i, j = self._cells(points)
        deviates = bool(self._path_dist[i, j].max() > c.deviate_m)
        tx, ty = self._carrot(points, pose)
        err = wrap_angle(pose[2] - math.atan2(ty - pose[1], tx - pose[0]))
        assert self._clear is not None
        near = np.hypot(points[:, 0] - pose[0], points[:, 1] - pose[1]) <= c.near_m
        near[0] = True
        return Route(points, deviates, err, float(self._clear[i[near], j[near]].min() - self.radius_m))
