"""The families of static worlds: passage, corridor, clutter and trap.

Each is ``family(draw) -> Layout``: every parameter goes from its easy value at difficulty 0 to its
hard value at difficulty 1 (:meth:`worlds.layout.Draw.lerp`, jittered by +-0.1 in difficulty), and
every draw comes from the attempt's generator, in a fixed order. The path runs along +x from the
robot's start at the origin; the obstacles lie across it (the controller does not know them).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from worlds.layout import WALL_M, Draw, Layout, box, cylinder, offset_polyline, rotate, wall, wall_with_gaps

PATH_M = 12.0  # length of the straight paths
Obstacle = dict[str, Any]


def _passage_gaps(dr: Draw, chicane: bool, offset: float, width: float, half_h: float) -> list[list[tuple]]:
    """The gaps (lateral offset, width) of each wall: one wall with one gap (a second one far to the
    other side when the level is low), or a chicane of two walls with gaps on opposite sides."""
    side = dr.sign()
    if chicane:
        o = min(max(offset, 0.6), 2.0)
        return [[(side * o, width)], [(-side * o * dr.uniform(0.8, 1.0), width)]]
    gaps = [(side * offset, width)]
    if dr.level() < 0.3:
        far = min(dr.uniform(1.6, 2.6), half_h - 0.3 - width / 2.0)
        gaps.append((-side * far, width))
    return [gaps]


def passage(dr: Draw) -> Layout:
    """A wall right across the path with one or more gaps, or two (a chicane) with offset gaps. Difficulty:
    gap width 2.5 -> 1.3 robot diameters, gap offset 0 -> 2 m from the path, wall angle 0 -> 60 degrees
    from square to the path, a second gap at low levels, and a chicane ever likelier above 0.4."""
    half_h, d = 3.5, dr.robot.diameter_m
    chicane = dr.chance(min(max((dr.difficulty - 0.4) / 0.4, 0.0), 1.0))
    angle = dr.lerp(0.0, 60.0) * dr.sign()
    width = dr.lerp(2.5, 1.3) * d
    offset = dr.lerp(0.0, 2.0)
    walls = _passage_gaps(dr, chicane, offset, width, half_h)
    spacing = dr.uniform(1.6, 2.4) if chicane else 0.0
    th = math.radians(angle)
    normal, along = (math.cos(th), math.sin(th)), (-math.sin(th), math.cos(th))
    statics: list[Obstacle] = []
    for k, gaps in enumerate(walls):
        shift = (k - (len(walls) - 1) / 2.0) * spacing
        cx, cy = PATH_M / 2.0 + shift * normal[0], shift * normal[1]
        span = ((-half_h - cy) / math.cos(th) - WALL_M, (half_h - cy) / math.cos(th) + WALL_M)
        statics += wall_with_gaps((cx, cy), along, span, [((o - cy) / math.cos(th), w) for o, w in gaps])
    params = {"gap_width_m": width, "gap_width_diameters": width / d, "gap_offset_m": abs(walls[0][0][0]),
              "wall_angle_deg": angle, "walls": len(walls), "gaps": sum(len(g) for g in walls),
              "chicane": chicane, "wall_spacing_m": spacing}
    what = "a chicane of two walls" if chicane else "a wall"
    return Layout(f"Passage: {what} across the path at {abs(angle):.0f} deg from square, gaps {width:.2f} m "
                  f"({width / d:.2f} diameters) wide", [(0.0, 0.0), (PATH_M, 0.0)],
                  (-2.0, -half_h, PATH_M + 2.0, half_h), statics, params=params)


def _corridor_path(kind: str, bend: float, side: int) -> list[tuple[float, float]]:
    b = math.radians(bend)
    if kind == "straight":
        return [(0.0, 0.0), (PATH_M, 0.0)]
    if kind == "bent":
        leg = PATH_M / 2.0
        return [(0.0, 0.0), (leg, 0.0), (leg + leg * math.cos(b), side * leg * math.sin(b))]
    leg = PATH_M / 3.0
    turn = (leg + leg * math.cos(b), side * leg * math.sin(b))
    return [(0.0, 0.0), (leg, 0.0), turn, (turn[0] + leg, turn[1])]


def corridor(dr: Draw) -> Layout:
    """A closed corridor with the path down its middle. Difficulty: width 3 -> 1.8 robot diameters, the
    shape straight (level < 1/3), bent once (< 2/3) or S-shaped (two opposite bends), bends 45 -> 90 deg."""
    d = dr.robot.diameter_m
    width = dr.lerp(3.0, 1.8) * d
    shape_level = dr.level()
    kind = "straight" if shape_level < 1 / 3 else "bent" if shape_level < 2 / 3 else "s"
    bend = dr.lerp(45.0, 90.0) if kind != "straight" else 0.0
    side = dr.sign()
    path = _corridor_path(kind, bend, side)
    centre = np.array(path, dtype=float)
    ends = centre[[1, -2]] - centre[[0, -1]]
    centre[0] -= 0.6 * ends[0] / np.linalg.norm(ends[0])  # the caps 0.6 m beyond the start and the goal
    centre[-1] -= 0.6 * ends[1] / np.linalg.norm(ends[1])
    sides = [offset_polyline(centre, s * (width + WALL_M) / 2.0) for s in (1.0, -1.0)]
    statics: list[Obstacle] = []
    for pts in sides:
        statics += [wall(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)]
        statics += [cylinder(x, y, WALL_M / 2.0) for x, y in pts[1:-1]]
    statics += [wall(sides[0][0], sides[1][0]), wall(sides[0][-1], sides[1][-1])]
    corners = np.concatenate(sides)
    lo, hi = corners.min(axis=0) - (WALL_M + 0.5), corners.max(axis=0) + (WALL_M + 0.5)
    params = {"width_m": width, "width_diameters": width / d, "shape": kind, "bend_deg": bend * side}
    shape = {"straight": "straight", "bent": f"bent by {bend:.0f} deg", "s": f"S-shaped, bends of {bend:.0f} deg"}
    return Layout(f"Corridor: {shape[kind]}, {width:.2f} m ({width / d:.2f} diameters) wide, the path down its middle",
                  path, (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])), statics, params=params)


def _bounding_radius(o: Obstacle) -> float:
    return o["size"][0] if o["shape"] == "cylinder" else math.hypot(*o["size"]) / 2.0


def _area(o: Obstacle) -> float:
    return math.pi * o["size"][0] ** 2 if o["shape"] == "cylinder" else o["size"][0] * o["size"][1]


def scatter(dr: Draw, zone: tuple[float, float, float, float], density: float, min_gap: float,
            max_half: float, keep: list[tuple[float, float, float]], tries: int = 3000) -> list[Obstacle]:
    """Cylinders and boxes (radius or half side 0.15 .. ``max_half`` m) dropped uniformly in ``zone`` until they
    cover ``density`` of it, ``min_gap`` [m] apart (bounding circles), each clear of the (x, y, clearance) of
    ``keep``, at most ``tries`` draws."""
    x0, y0, x1, y1 = zone
    target, covered, placed = density * (x1 - x0) * (y1 - y0), 0.0, []
    at = np.zeros((0, 3))  # x, y and bounding radius of each placed one
    for _ in range(tries):
        if covered >= target:
            break
        if dr.chance(0.5):
            o = cylinder(0.0, 0.0, dr.uniform(0.15, max_half))
        else:
            o = box(0.0, 0.0, 2 * dr.uniform(0.15, max_half), 2 * dr.uniform(0.15, max_half), dr.uniform(-90, 90))
        r = _bounding_radius(o)
        o["x"], o["y"] = dr.uniform(x0 + r, x1 - r), dr.uniform(y0 + r, y1 - r)
        if any(math.hypot(o["x"] - kx, o["y"] - ky) < r + c for kx, ky, c in keep):
            continue
        if len(at) and (np.hypot(at[:, 0] - o["x"], at[:, 1] - o["y"]) - at[:, 2] < r + min_gap).any():
            continue
        placed.append(o)
        at = np.vstack([at, [o["x"], o["y"], r]])
        covered += _area(o)
    return placed


def clutter(dr: Draw) -> Layout:
    """Random cylinders and boxes between start and goal. Difficulty: density (share of the zone covered)
    0.04 -> 0.2, smallest gap between bounding circles 2.5 -> 1.3 robot diameters, sizes up to 0.3 -> 0.45 m."""
    d, half_h = dr.robot.diameter_m, 4.0
    density, gap, max_half = dr.lerp(0.04, 0.2), dr.lerp(2.5, 1.3) * d, dr.lerp(0.3, 0.45)
    zone = (1.0, -half_h + 0.2, PATH_M - 1.0, half_h - 0.2)
    keep = [(0.0, 0.0, 1.0), (PATH_M, 0.0, 1.0)]
    statics = scatter(dr, zone, density, gap, max_half, keep)
    covered = sum(_area(o) for o in statics) / ((zone[2] - zone[0]) * (zone[3] - zone[1]))
    params = {"density": density, "density_placed": covered, "min_gap_m": gap, "min_gap_diameters": gap / d,
              "count": len(statics), "max_half_size_m": max_half}
    return Layout(f"Clutter: {len(statics)} statics covering {covered:.0%} of the way, at least {gap:.2f} m apart",
                  [(0.0, 0.0), (PATH_M, 0.0)], (-2.0, -half_h, PATH_M + 2.0, half_h), statics, params=params)


def _pocket(kind: str, dr: Draw) -> tuple[list[tuple[tuple[float, float], tuple[float, float]]], dict[str, float]]:
    """The walls (centre-line segments) of a pocket whose back's inner face is x = 0, open towards -x,
    centred on y = 0, and its sizes (its mouth at x = -depth_m)."""
    t = WALL_M
    if kind == "L":
        back, arm, side = dr.lerp(2.0, 3.0), dr.lerp(1.0, 2.2), dr.sign()
        y = side * (back / 2.0 - t / 2.0)
        return [((t / 2, -back / 2), (t / 2, back / 2)), ((-arm, y), (t / 2, y))], {"back_m": back, "depth_m": arm}
    width, depth = (dr.lerp(2.4, 1.4), dr.lerp(1.0, 2.0)) if kind == "U" else (dr.lerp(1.4, 0.9), dr.lerp(2.0, 3.2))
    y = width / 2.0 + t / 2.0
    segs = [((t / 2, -y - t / 2), (t / 2, y + t / 2)), ((-depth, y), (t / 2, y)), ((-depth, -y), (t / 2, -y))]
    return segs, {"width_m": width, "depth_m": depth}


def trap(dr: Draw) -> Layout:
    """A pocket across the path, open towards the robot: an L (a wall across, one arm along the path),
    a U, or a canyon (narrow, deep). Difficulty: the kind (L below level 1/3, U below 2/3, canyon),
    the pocket deeper and narrower, turned about its mouth by 0 -> 25 deg, up to 0.3 m off the path."""
    level = dr.level()
    kind = "L" if level < 1 / 3 else "U" if level < 2 / 3 else "canyon"
    segs, sizes = _pocket(kind, dr)
    yaw = dr.lerp(0.0, 25.0) * dr.sign()
    back = (7.0, dr.uniform(-0.3, 0.3))
    mouth = (back[0] - sizes["depth_m"], back[1])  # the pocket turns about it: the path still enters it
    statics = []
    for a, b in segs:
        ends = rotate([(a[0] + back[0], a[1] + back[1]), (b[0] + back[0], b[1] + back[1])], mouth, yaw)
        statics.append(wall(*ends))
    params = {"kind": kind, **sizes, "yaw_deg": yaw, "offset_m": back[1]}
    desc = ", ".join(f"{k.removesuffix('_m')} {v:.2f} m" for k, v in sizes.items())
    return Layout(f"Trap: a {kind} pocket across the path, open towards the robot ({desc}), turned {yaw:.0f} deg",
                  [(0.0, 0.0), (PATH_M, 0.0)], (-2.0, -4.0, PATH_M + 2.0, 4.0), statics, params=params)
