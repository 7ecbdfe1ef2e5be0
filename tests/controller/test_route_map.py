"""The route map (controller/parts/route_map.py): what the readings put into the grid, and the route
it plans, on readings ray-cast here against known walls (the closed loop runs in the gate)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.base import ControllerError
from controller.parts.route_map import RouteConfig, RouteMap

ANGLES = np.linspace(-math.pi, math.pi, 32, endpoint=False)
MAX_RANGE = 3.0
RADIUS = 0.2
GAP = (1.0, 1.6)  # the one gap in the wall x = 3 [m]
WALL = [((3.0, -3.0), (3.0, GAP[0])), ((3.0, GAP[1]), (3.0, 3.0))]


def cast(pose, segments):
    """Each ray's range to the nearest segment (MAX_RANGE where it meets none)."""
    x, y, th = pose
    out = np.full(len(ANGLES), MAX_RANGE)
    for k, a in enumerate(ANGLES):
        dx, dy = math.cos(th + a), math.sin(th + a)
        for (ax, ay), (bx, by) in segments:
            ex, ey = bx - ax, by - ay
            den = dx * ey - dy * ex
            if abs(den) < 1e-12:
                continue
            t = ((ax - x) * ey - (ay - y) * ex) / den
            u = ((ax - x) * dy - (ay - y) * dx) / den
            if 0.0 <= u <= 1.0 and 0.0 < t < out[k]:
                out[k] = t
    return out


def seen(poses, segments=WALL, **kw):
    m = RouteMap([(0.0, 0.0), (6.0, 0.0)], (-1.0, -3.0, 7.0, 3.0), RADIUS, 0.1, RouteConfig(**kw))
    for pose in poses:
        m.observe(pose, cast(pose, segments), ANGLES, MAX_RANGE)
    return m


APPROACH = [(x, 0.0, 0.0) for x in np.arange(0.0, 2.01, 0.1)]


def occupied(m, *points):
    i, j = m._cells(np.array(points, dtype=float))
    return m.occupied()[i, j]


def test_the_wall_is_mapped_and_the_open_side_is_not():
    m = seen(APPROACH)
    assert occupied(m, (3.0, 0.0), (3.0, -0.8)).all()
    assert not occupied(m, (2.0, 0.0), (3.0, 1.3)).any()  # free space, the gap's middle
    assert m.mapped([complex(3.0, 0.0), complex(3.0, -0.8)]).all()  # seen again and again: the map's
    assert not m.mapped([complex(2.0, 0.0), complex(3.0, 1.3)]).any()
    once = seen(APPROACH[10:11])  # from x = 1 m
    assert occupied(once, (3.0, 0.0)).all() and not once.mapped([complex(3.0, 0.0)]).any()  # seen once


def test_the_route_leaves_the_blocked_path_through_the_gap():
    m = seen(APPROACH)
    route = m.route((2.0, 0.0, 0.0))
    assert route is not None and route.deviates
    through = [y for x, y in m._walk((2.0, 0.0, 0.0)).tolist() if abs(x - 3.0) < 0.05]
    assert through, "the first 2 m of the route reach the wall's line"
    assert all(GAP[0] + RADIUS <= y <= GAP[1] - RADIUS for y in through), through
    assert route.heading_err_rad < 0.0  # the gap is to the left: the heading is right of the route


def test_a_free_path_is_the_route():
    m = seen(APPROACH, segments=[])
    route = m.route((1.0, 0.0, 0.0))
    assert route is not None and not route.deviates
    assert np.abs(route.points[:, 1]).max() < 0.05
    assert abs(route.heading_err_rad) < 0.1


def test_hits_on_a_mover_are_not_mapped():
    box = [((2.5, -0.3), (2.5, 0.3))]
    pose = (1.0, 0.0, 0.0)
    ranges = cast(pose, box)
    hits = [complex(1.0 + r * math.cos(a), r * math.sin(a))
            for r, a in zip(ranges, ANGLES, strict=True) if r < MAX_RANGE]
    still = seen([pose], segments=box)
    moving = RouteMap([(0.0, 0.0), (6.0, 0.0)], (-1.0, -3.0, 7.0, 3.0), RADIUS, 0.1)
    moving.observe(pose, ranges, ANGLES, MAX_RANGE, hits, [complex(0.0, 0.5)] * len(hits))
    assert occupied(still, (2.5, 0.0)).all()
    assert not occupied(moving, (2.5, 0.0)).any()


def test_rays_through_a_cell_clear_what_a_mover_left():
    box = [((2.5, -0.3), (2.5, 0.3))]
    m = seen([(1.0, 0.0, 0.0)] * 2, segments=box)
    assert occupied(m, (2.5, 0.0)).all()
    for y in np.tile(np.linspace(-0.5, 0.5, 21), 8):  # the box has gone: the rays sweep where it stood
        m.observe((1.0, y, 0.0), cast((1.0, y, 0.0), []), ANGLES, MAX_RANGE)
    assert not occupied(m, (2.5, 0.0)).any()


def test_no_route_when_the_wall_has_no_gap():
    closed = [((3.0, -3.0), (3.0, 3.0))]
    m = seen([(x, y, th) for x in (1.5, 2.0, 2.5) for y in (-1.5, 0.0, 1.5) for th in (0.0, 1.5, -1.5)],
             segments=closed)
    assert m.route((2.0, 0.0, 0.0)) is None


def test_off_the_map_there_is_no_route():
    m = seen(APPROACH)
    assert m.route((1000.0, -1000.0, 0.0)) is None


@pytest.mark.parametrize("bad", [{"cell_m": 0.0}, {"occupied": 20}, {"hit": 0}, {"established": 2}])
def test_a_bad_configuration_is_refused(bad):
    with pytest.raises(ControllerError):
        RouteConfig(**bad)


def test_the_plan_searches_only_as_far_as_a_little_past_the_robot_and_agrees_there_with_the_whole_search():
    from scipy.sparse.csgraph import dijkstra

    m = RouteMap([(0.0, 0.0), (14.0, 0.0)], (-1.0, -6.0, 15.0, 6.0), RADIUS, 0.1)
    for pose in APPROACH:
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    assert m.route((2.0, 0.0, 0.0)) is not None  # the first plan: a detour dearer than twice its length
    for pose in [(2.2, 0.2, 0.5)] * 25:  # 2.5 s on: the next plan, bounded by what the first one cost
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    assert m.route((2.2, 0.2, 0.5)) is not None and m.plans == 2 and math.isfinite(m._limit)
    dist, pred = dijkstra(m._graph, directed=True, indices=m._source, return_predecessors=True)
    reached = np.isfinite(m._dist)
    assert reached.sum() < 0.6 * np.isfinite(dist).sum()  # a bounded search: much of the free grid unreached
    assert np.array_equal(m._dist[reached], dist[reached]) and np.array_equal(m._pred[reached], pred[reached])
    far = (-0.5, 5.5, 0.0)  # the robot where the bounded search did not reach: the whole search answers
    assert not np.isfinite(m._dist[m._cell_of(far[0], far[1])])
    walked = m._walk(far)
    assert walked is not None and np.array_equal(m._dist, dist) and np.array_equal(m._pred, pred)


def test_a_robot_on_a_cell_that_is_not_free_gets_the_whole_search_s_start_from_the_bounded_one():
    from scipy.sparse.csgraph import dijkstra

    m = RouteMap([(0.0, 0.0), (14.0, 0.0)], (-1.0, -6.0, 15.0, 6.0), RADIUS, 0.1)
    for pose in APPROACH:
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    m.route((2.0, 0.0, 0.0))
    for pose in [(2.2, 0.2, 0.5)] * 25:
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    assert m.route((2.2, 0.2, 0.5)) is not None and math.isfinite(m._limit)  # a bounded plan
    full, _ = dijkstra(m._graph, directed=True, indices=m._source, return_predecessors=True)

    def whole_search_start(x, y):  # the start the whole search's costs give
        i, j = divmod(m._cell_of(x, y), m.nx)
        k = max(1, round(RADIUS / m.cell_m))
        i0, j0 = max(0, i - k), max(0, j - k)
        win = full.reshape(m.ny, m.nx)[i0:i + k + 1, j0:j + k + 1]
        ii, jj = np.meshgrid(np.arange(win.shape[0]) + i0, np.arange(win.shape[1]) + j0, indexing="ij")
        di, dj = np.unravel_index(int(np.argmin(win + np.hypot(ii - i, jj - j) * m.cell_m * 3.0)), win.shape)
        return (i0 + int(di)) * m.nx + j0 + int(dj)

    tight = (2.86, 0.5, 0.0)  # 14 cm from the wall: its cell leaves the disc no margin
    assert m._clear.reshape(-1)[m._cell_of(tight[0], tight[1])] < RADIUS + m.margin_m
    assert m._start(tight) == whole_search_start(*tight[:2])  # the whole search's answer ...
    assert math.isfinite(m._limit)  # ... without running it
    corner = (-0.9, 5.9, 0.0)  # against the arena's corner, far beyond the limit: nothing near it reached
    assert m._clear.reshape(-1)[m._cell_of(corner[0], corner[1])] < RADIUS + m.margin_m
    assert m._start(corner) == whole_search_start(*corner[:2]) and not math.isfinite(m._limit)  # the whole search ran


def test_a_plan_is_never_older_than_replan_s_and_never_runs_into_what_was_seen_since():
    m = seen(APPROACH[:1], segments=[])  # nothing seen yet
    assert m.route((0.5, 0.0, 0.0)) is not None and m.plans == 1
    for pose in APPROACH[5:15]:  # the wall seen, the route not asked for (10 steps, under replan_s)
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    route = m.route((1.4, 0.0, 0.0))
    assert m.plans == 2 and route is not None and route.deviates  # the old plan ran through the wall
    for pose in [(1.4, 0.0, 0.0)] * 25:  # 2.5 s of readings without asking
        m.observe(pose, cast(pose, WALL), ANGLES, MAX_RANGE)
    m.route((1.4, 0.0, 0.0))
    assert m.plans == 3


def test_an_unknown_arena_and_readings_without_hits():
    m = RouteMap([(0.0, 0.0), (2.0, 0.0)], (), RADIUS, 0.1)
    m.observe((0.0, 0.0, 0.0), np.full(len(ANGLES), np.inf), ANGLES, MAX_RANGE)
    route = m.route((0.0, 0.0, 0.0))
    assert route is not None and not route.deviates and not m.blocked_ahead((0.0, 0.0, 0.0))
    assert route.clearance_m == math.inf  # nothing seen: nothing near


def test_the_route_runs_back_to_the_path_past_the_obstacle_not_across_the_bend_to_the_goal():
    path = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]  # a U: the goal lies 4 m left of the first leg
    box = [((2.0, -0.3), (2.0, 0.3)), ((2.0, 0.3), (2.4, 0.3)), ((2.4, 0.3), (2.4, -0.3)), ((2.4, -0.3), (2.0, -0.3))]
    m = RouteMap(path, (-1.0, -2.0, 6.0, 6.0), RADIUS, 0.1)
    for x in np.arange(0.0, 1.21, 0.1):
        m.observe((x, 0.0, 0.0), cast((x, 0.0, 0.0), box), ANGLES, MAX_RANGE)
    pose = (1.2, 0.0, 0.0)
    assert m.blocked_ahead(pose, progress_s=1.2)
    route = m.route(pose, progress_s=1.2)
    assert route is not None and route.deviates
    walk = m._walk(pose)
    assert abs(walk[:, 1]).max() > 0.3 and walk[:, 0].max() > 2.4  # round the box, on along the first leg
    end = np.asarray(m._local_goal(1.2))
    assert end[0] > 2.4 + RADIUS and abs(end[1]) < 1e-9  # on the first leg, past the box's far side
    assert m._goal_s <= 4.0  # not beyond the bend: the route does not cut it towards the goal
    assert m.progress_m(1, 0.5) == pytest.approx(6.0) and m.progress_m(9, 2.0) == pytest.approx(12.0)


def test_the_local_goal_lies_past_every_obstacle_that_starts_within_check_m():
    def box(x0, x1):
        return [((x0, -0.3), (x0, 0.3)), ((x0, 0.3), (x1, 0.3)), ((x1, 0.3), (x1, -0.3)), ((x1, -0.3), (x0, -0.3))]

    m = RouteMap([(0.0, 0.0), (8.0, 0.0)], (-1.0, -3.0, 9.0, 3.0), RADIUS, 0.1)
    two = box(2.0, 2.4) + box(3.0, 3.4)  # 0.6 m apart: the robot fits between, but both block the path
    for pose in [(1.2, y, a) for y in (-0.8, 0.0, 0.8) for a in (0.0, 0.5, -0.5)]:
        m.observe(pose, cast(pose, two), ANGLES, MAX_RANGE)
    x, y = m._local_goal(1.2)
    assert x > 3.4 + RADIUS and y == 0.0, (x, y)  # past the second box, not between the two


ARENA_MAP = RouteMap([(0.0, 0.0), (6.0, 0.0)], (-1.0, -3.0, 7.0, 3.0), RADIUS, 0.1)
OPEN_MAP = RouteMap([(0.3, -0.7), (6.1, 1.9)], (), RADIUS, 0.1)  # no arena: a numpy origin off the cell grid
for _m in (ARENA_MAP, OPEN_MAP):  # walls seen again and again, in 3 % of the cells
    _m.evidence[np.random.default_rng(5).random(_m.evidence.shape) < 0.03] = _m.config.top
NEAR = st.floats(-12.0, 12.0) | st.floats(allow_nan=True, allow_infinity=True, width=64)
ON_EDGE = st.builds(lambda k, e: -1.0 + k * 0.05 + e, st.integers(-10, 200),  # cell edges, and a hair off them
                    st.sampled_from([0.0, 1e-15, -1e-15, 5e-324]))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from([ARENA_MAP, OPEN_MAP]), NEAR | ON_EDGE, NEAR | ON_EDGE)
def test_one_point_s_cell_in_plain_floats_is_numpy_s(m, x, y):
    with np.errstate(all="ignore"):  # numpy warns of what it casts from huge and non-finite values
        assert m._cell_of(x, y) == int(m._flat(np.array([x]), np.array([y]))[0])


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([ARENA_MAP, OPEN_MAP]), st.lists(st.tuples(NEAR | ON_EDGE, NEAR | ON_EDGE), max_size=12))
def test_stacked_cells_and_the_tracks_cells_are_numpy_s(m, points):
    xy = np.array(points, dtype=float).reshape(-1, 2)
    with np.errstate(all="ignore"):
        assert np.array_equal(m._flat_xy(xy.T.copy()), m._flat(xy[:, 0], xy[:, 1]))
        finite = [complex(x, y) for x, y in points if math.isfinite(x) and math.isfinite(y)]
        i, j = m._cells(np.array([[z.real, z.imag] for z in finite]).reshape(-1, 2))
        flat = np.clip(i, 1, m.ny - 2) * m.nx + np.clip(j, 1, m.nx - 2)  # the old way: numpy's clip of numpy's cells
        expected = ((m.evidence.reshape(-1)[flat[:, None] + m._around] >= m.config.established)
                    | m.walls.reshape(-1)[flat[:, None] + m._around]).any(axis=1)
        assert np.array_equal(m.mapped(finite), expected)
