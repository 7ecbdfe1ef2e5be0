"""The rules of a scenario across its tables, each a small named check ``check(scenario) -> problems``.

A problem is ``(key, text)``: the dotted key it names (from the top level) and what is wrong; the
validator reports the first one as ``<source>: key '<key>' <text>``. A new rule is one function
here and one entry in :data:`CROSS_TABLE_CHECKS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from bus_schemas import geometry
from bus_schemas.limits import MAX_OBSTACLES, MAX_PATH_POINTS, MAX_SUBSTEPS
from bus_schemas.spec import Problem

if TYPE_CHECKING:
    from bus_schemas.scenario import MovingObstacle, Scenario

Point = tuple[float, float]


def _protocol_limits(sc: Scenario) -> Iterator[Problem]:
    points = geometry.resampled_count(sc.path.vertices, sc.path.spacing_m)
    if points > MAX_PATH_POINTS:
        yield "path.spacing_m", f"makes {points} path points, more than {MAX_PATH_POINTS}; use a larger spacing"
    count = len(sc.static) + sc.random_static.count + len(sc.moving) + sc.random_moving.count
    if count > MAX_OBSTACLES:
        yield "random_static.count", f"the scenario asks for {count} obstacles, more than {MAX_OBSTACLES}"


def _whole_substeps(sc: Scenario) -> Iterator[Problem]:
    sub = sc.sim.control_dt_s * sc.sim.physics_hz
    if not sub <= MAX_SUBSTEPS:
        yield "sim.physics_hz", f"makes {sub:g} physics substeps per control step, more than {MAX_SUBSTEPS}"
    elif abs(sub - round(sub)) > 1e-6 or round(sub) < 1:
        yield "sim.control_dt_s", f"times sim.physics_hz must be a whole number of substeps, got {sub:g}"


def _inside_arena(sc: Scenario) -> Iterator[Problem]:
    xmin, ymin, xmax, ymax = sc.arena.bounds
    named = [("robot.start", sc.robot.start)] + [(f"path.vertices[{i}]", v) for i, v in enumerate(sc.path.vertices)]
    for name, (x, y) in named:
        if not (xmin < x < xmax and ymin < y < ymax):
            yield name, f"({x}, {y}) lies outside arena.bounds {list(sc.arena.bounds)}"


def _sensor_fits(sc: Scenario) -> Iterator[Problem]:
    if sc.sensor.height_m >= sc.arena.wall_height_m:
        yield "sensor.height_m", (f"must be below arena.wall_height_m ({sc.arena.wall_height_m}), "
                                  "or the rays pass over the walls")
    mount = math.hypot(sc.sensor.mount_x_m, sc.sensor.mount_y_m)
    if mount >= sc.robot.radius_m:
        yield "sensor.mount_x_m", ("puts the sensor outside the body: |(mount_x_m, mount_y_m)| must be < "
                                   f"robot.radius_m ({sc.robot.radius_m})")
    reach = sc.robot.radius_m + mount
    if sc.sensor.max_range_m <= reach:
        yield "sensor.max_range_m", (f"must reach beyond the body: > robot.radius_m + |mount| = {reach:g} m, "
                                     f"got {sc.sensor.max_range_m}")


def _speed_problem(sc: Scenario, key: str, speed: float) -> Iterator[Problem]:
    lim, v_robot = sc.moving_limits, sc.robot.max_v_mps
    v_max = lim.speed_frac_max * v_robot
    if not lim.allow_exceeding and speed > v_max + 1e-9:
        yield key, (f"asks for {speed:g} m/s, above moving_limits.speed_frac_max ({lim.speed_frac_max:g}) x "
                    f"robot.max_v_mps ({v_robot:g}) = {v_max:g} m/s; lower it or set "
                    "moving_limits.allow_exceeding = true")


def _turn_problem(sc: Scenario, key: str, rate: float) -> Iterator[Problem]:
    lim = sc.moving_limits
    if not lim.allow_exceeding and rate > lim.turn_rate_max_degps + 1e-9:
        yield key, (f"asks for {rate:g} deg/s, above moving_limits.turn_rate_max_degps ({lim.turn_rate_max_degps:g}); "
                    "lower it or set moving_limits.allow_exceeding = true")


def _random_movers_within_limits(sc: Scenario) -> Iterator[Problem]:
    rm = sc.random_moving
    if rm.count:
        yield from _speed_problem(sc, "random_moving.max_speed_mps", rm.max_speed_mps)
        if rm.mode == "wander":
            yield from _turn_problem(sc, "random_moving.turn_rate_max_degps", rm.turn_rate_max_degps)


def _mover_start(sc: Scenario, m: MovingObstacle) -> Point:
    """Where a mover is at t = 0."""
    if m.mode == "waypoints":
        return m.waypoints[0]
    if m.mode == "cross_path":
        x, y, _heading = cross_path_start(sc, m)
        return (x, y)
    return (m.x, m.y)


def _mover_motion(sc: Scenario, i: int, m: MovingObstacle) -> Iterator[Problem]:
    """Mover i moves within the limits and stays wholly inside the arena."""
    key = f"moving[{i}]."
    xmin, ymin, xmax, ymax = sc.arena.bounds
    r = m.radius_m

    def outside(name: str, x: float, y: float) -> Iterator[Problem]:
        if not (xmin + r <= x <= xmax - r and ymin + r <= y <= ymax - r):
            yield name, (f"puts the obstacle (radius {r} m) at ({x:.3g}, {y:.3g}), not wholly inside arena.bounds "
                         f"{list(sc.arena.bounds)}")

    if m.mode == "waypoints":
        for j, (x, y) in enumerate(m.waypoints):
            yield from outside(f"{key}waypoints[{j}]", x, y)
        for j in range(1, len(m.waypoints)):
            leg = math.dist(m.waypoints[j - 1], m.waypoints[j]) / (m.times_s[j] - m.times_s[j - 1])
            yield from _speed_problem(sc, f"{key}times_s[{j}]", leg)
        return
    yield from _speed_problem(sc, key + "speed_mps", m.speed_mps)
    if m.mode == "wander":
        yield from _turn_problem(sc, key + "turn_rate_max_degps", m.turn_rate_max_degps)
    if m.mode == "cross_path":
        total = float(geometry.arc_lengths(np.array(sc.path.vertices, dtype=float))[-1])
        if m.cross_at_m > total:
            yield key + "cross_at_m", f"must be <= the path's length {total:.3g} m, got {m.cross_at_m}"
            return
        yield from outside(key + "lead_m", *_mover_start(sc, m))
    else:
        yield from outside(key + "x", m.x, m.y)


def _movers_start_free(sc: Scenario) -> Iterator[Problem]:
    """Every mover moves within the limits and starts clear of the robot, the statics and the others."""
    starts: list[tuple[Point, float]] = []
    for i, m in enumerate(sc.moving):
        motion = list(_mover_motion(sc, i, m))
        if motion:
            yield from motion
            return
        start = _mover_start(sc, m)
        where = f"(at {start[0]:.3g}, {start[1]:.3g})"
        if math.dist(start, sc.robot.start) < m.radius_m + sc.robot.radius_m:
            yield f"moving[{i}]", f"starts on the robot {where}"
        if any(geometry.disc_gap(*start, m.radius_m, o.shape, o.x, o.y, o.size, math.radians(o.yaw_deg)) < 0.0
               for o in sc.static):
            yield f"moving[{i}]", f"starts inside a static obstacle {where}"
        for j, (other, other_r) in enumerate(starts):
            if math.dist(start, other) < m.radius_m + other_r:
                yield f"moving[{i}]", f"starts on moving[{j}] {where}"
        starts.append((start, m.radius_m))


CROSS_TABLE_CHECKS: tuple[Callable[[Scenario], Iterator[Problem]], ...] = (  # in the order they are checked
    _protocol_limits, _whole_substeps, _inside_arena, _sensor_fits, _random_movers_within_limits, _movers_start_free,
)


def cross_path_start(sc: Scenario, m: MovingObstacle) -> tuple[float, float, float]:
    """(x, y, heading [rad]) from which a ``cross_path`` mover, driving straight at ``speed_mps``,
    reaches the path point at ``cross_at_m`` when a robot driving along the path at ``max_v_mps``
    from the projection of its start would still be ``lead_m`` before that point (paper Fig. 6)."""
    pts = np.array(sc.path.vertices, dtype=float)
    s0 = geometry.project(pts, *sc.robot.start)
    arrive_s = max(0.0, m.cross_at_m - s0 - m.lead_m) / sc.robot.max_v_mps
    point, tangent = geometry.point_at(pts, m.cross_at_m)
    left = np.array([-tangent[1], tangent[0]])
    outward = left if m.side == "left" else -left
    start = point + outward * m.speed_mps * arrive_s
    return float(start[0]), float(start[1]), math.atan2(-outward[1], -outward[0])
