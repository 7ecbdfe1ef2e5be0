"""The families with movers: doorway, crossing and crowd (conventions as in :mod:`worlds.static_families`).

Movers keep within the scenario's ``[moving_limits]`` (never faster than the robot); scripted
pacers (``waypoints``) pace for :data:`PACE_S`, longer than any generated episode lasts.
"""

from __future__ import annotations

import math
from typing import Any

from bus_schemas import geometry
from bus_schemas.scenario import RobotSpec
from worlds.layout import WALL_M, Draw, Layout, wall_with_gaps
from worlds.static_families import PATH_M, scatter

PACE_S = 300.0  # pacers pace this long (generate caps sim.time_limit_s below it)
MEET_SPEED_FRAC = 0.9  # crossing movers are timed for a robot cruising at this x its top speed
Mover = dict[str, Any]


def _doors(dr: Draw, half_h: float) -> list[tuple[float, float]]:
    """The doors (lateral centre, width) of one wall: the main one, offset from the path with the level,
    and maybe a second one far to the other side."""
    d = dr.robot.diameter_m
    width = dr.lerp(2.5, 1.5) * d
    centre = dr.lerp(0.0, 2.0) * dr.sign()
    doors = [(min(max(centre, -half_h + 0.4 + width / 2), half_h - 0.4 - width / 2), width)]
    if dr.chance(0.5):
        other = dr.uniform(1.5, 2.5) * d
        y = -math.copysign(1.0, centre or 1.0) * dr.uniform(2.0, half_h - 0.4 - other / 2)
        if abs(y - doors[0][0]) >= (width + other) / 2 + 0.6:
            doors.append((y, other))
    return doors


def _pacer(dr: Draw, wall_x: float, door: tuple[float, float], half_h: float) -> Mover:
    """A cylinder pacing up and down beside a wall, across the mouth of a door but never into it, from
    one end of its beat (clear of the door) for PACE_S."""
    r = dr.uniform(0.2, 0.3)
    x = wall_x + dr.sign() * (WALL_M / 2 + r + dr.uniform(0.3, 0.7))
    y_door, width = door
    reach = width / 2 + r + dr.uniform(0.8, 1.4)
    lo, hi = max(y_door - reach, -half_h + r + 0.1), min(y_door + reach, half_h - r - 0.1)
    speed = dr.lerp(0.3, 0.8) * dr.robot.max_v_mps
    leg = (hi - lo) / speed
    ends = [(x, lo), (x, hi)] if dr.chance(0.5) else [(x, hi), (x, lo)]
    n = int(math.ceil(PACE_S / leg)) + 1
    return {"mode": "waypoints", "radius_m": r, "waypoints": [ends[k % 2] for k in range(n)],
            "times_s": [k * leg for k in range(n)]}


def doorway(dr: Draw) -> Layout:
    """Rooms in a row across the path, joined by doors in the walls between them, some off the path, and
    movers pacing beside the doors. Difficulty: 1 wall (2 rooms) below level 0.5, else 2; doors
    2.5 -> 1.5 robot diameters wide and 0 -> 2 m off the path; 0 -> 2 pacers at 0.3 -> 0.8 x robot speed."""
    half_h = 4.0
    walls = [6.0] if dr.level() < 0.5 else [4.5, 8.5]
    statics, doors = [], []
    for x in walls:
        doors.append(_doors(dr, half_h))
        statics += wall_with_gaps((x, 0.0), (0.0, 1.0), (-half_h - WALL_M, half_h + WALL_M), doors[-1])
    movers = [_pacer(dr, walls[k % len(walls)], doors[k % len(walls)][0], half_h)
              for k in range(int(round(dr.lerp(0.0, 2.4))))]
    params = {"walls": len(walls), "doors": sum(len(g) for g in doors), "door_width_m": doors[0][0][1],
              "door_offset_m": abs(doors[0][0][0]), "pacers": len(movers)}
    return Layout(f"Doorway: {len(walls) + 1} rooms joined by {params['doors']} doors, the first "
                  f"{params['door_offset_m']:.1f} m off the path, {len(movers)} pacers beside them",
                  [(0.0, 0.0), (PATH_M, 0.0)], (-2.0, -half_h, PATH_M + 2.0, half_h), statics, movers, params)


def crossing(dr: Draw) -> Layout:
    """Cylinders driving straight across the path, each timed so that its centre reaches the path just
    when a robot cruising along it at MEET_SPEED_FRAC x its top speed (after accelerating at
    robot.max_acc_v_mps2 from rest) gets there, give or take 0.2 m of the robot's travel. Difficulty:
    1 mover below level 1/3, 2 below 2/3, else 3; speed 0.5 -> 1.0 x the robot's top speed; the side
    flips between movers ever more often."""
    v = dr.robot.max_v_mps
    cruise = MEET_SPEED_FRAC * v
    delay = cruise / (2.0 * RobotSpec().max_acc_v_mps2)  # lost to accelerating from rest
    level = dr.level()
    count = 1 if level < 1 / 3 else 2 if level < 2 / 3 else 3
    frac = dr.lerp(0.5, 1.0)
    at, side, movers, reach = dr.uniform(4.0, 5.0), dr.sign(), [], 4.0
    for _ in range(count):
        speed = min(max(frac + dr.uniform(-0.05, 0.05), 0.5), 1.0) * v
        r, early = dr.uniform(0.25, 0.35), dr.uniform(-0.2, 0.2)
        y = side * speed * ((at - early) / cruise + delay)  # where it starts, on its side of the path
        movers.append({"mode": "straight", "x": at, "y": y, "radius_m": r, "speed_mps": speed,
                       "heading_deg": -90.0 * side})
        reach = max(reach, abs(y) + r + 0.6)
        at += dr.uniform(1.0, 2.0)
        side = -side if dr.chance(0.5 + 0.5 * dr.difficulty) else side
    half_h = math.ceil(reach * 2.0) / 2.0
    params = {"movers": count, "speed_frac": frac, "first_cross_at_m": movers[0]["x"]}
    return Layout(f"Crossing: {count} cylinders cross the path at about {frac:.2f} x the robot's top speed, "
                  "timed to meet it", [(0.0, 0.0), (PATH_M, 0.0)], (-2.0, -half_h, PATH_M + 2.0, half_h),
                  [], movers, params)


def _free_spot(dr: Draw, bounds: tuple[float, ...], r: float, statics: list[dict], movers: list[Mover],
               keep: list[tuple[float, float, float]]) -> tuple[float, float] | None:
    """A uniform centre for a disc of radius r inside bounds, 0.3 m clear of the statics and the movers and
    clear of each (x, y, clearance) of keep; None after 2000 draws."""
    xmin, ymin, xmax, ymax = bounds
    for _ in range(2000):
        x, y = dr.uniform(xmin + r + 0.1, xmax - r - 0.1), dr.uniform(ymin + r + 0.1, ymax - r - 0.1)
        if any(math.hypot(x - kx, y - ky) < r + c for kx, ky, c in keep):
            continue
        if any(geometry.disc_gap(x, y, r, o["shape"], o["x"], o["y"], tuple(o["size"]),
                                 math.radians(o.get("yaw_deg", 0.0))) < 0.3 for o in statics):
            continue
        if all(math.hypot(x - m["x"], y - m["y"]) >= r + m["radius_m"] + 0.3 for m in movers):
            return x, y
    return None


def crowd(dr: Draw) -> Layout:
    """Wandering cylinders among random statics. Difficulty: 3 -> 10 movers at up to 0.5 -> 1.0 x the robot's
    speed (each drawn from 0.2 x up to that), statics covering 0.02 -> 0.08 of the way, 2.5 -> 1.6
    robot diameters apart."""
    d, v, half_h = dr.robot.diameter_m, dr.robot.max_v_mps, 5.0
    bounds = (-2.0, -half_h, PATH_M + 2.0, half_h)
    density, gap = dr.lerp(0.02, 0.08), dr.lerp(2.5, 1.6) * d
    keep = [(0.0, 0.0, 1.0), (PATH_M, 0.0, 1.0)]
    statics = scatter(dr, (1.0, -half_h + 0.3, PATH_M - 1.0, half_h - 0.3), density, gap, 0.35, keep)
    count, top = int(round(dr.lerp(3.0, 10.0))), dr.lerp(0.5, 1.0)
    movers: list[Mover] = []
    for _ in range(count):
        r = dr.uniform(0.2, 0.3)
        spot = _free_spot(dr, bounds, r, statics, movers, [(0.0, 0.0, 1.5), (PATH_M, 0.0, 1.5)])
        if spot is None:
            break
        movers.append({"mode": "wander", "x": spot[0], "y": spot[1], "radius_m": r,
                       "speed_mps": dr.uniform(0.2, top) * v, "heading_deg": dr.uniform(-180.0, 180.0),
                       "turn_rate_max_degps": 30.0})
    params = {"movers": len(movers), "speed_frac_max": top, "statics": len(statics), "density": density,
              "min_gap_m": gap}
    return Layout(f"Crowd: {len(movers)} wandering cylinders at up to {top:.2f} x the robot's speed among "
                  f"{len(statics)} statics", [(0.0, 0.0), (PATH_M, 0.0)], bounds, statics, movers, params)
