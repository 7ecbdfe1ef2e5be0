"""Plane geometry every participant shares: the one angle wrap, and the reference polyline.

Pure functions, no I/O. The plant uses them to build and judge a world, the scenario schema to
check one, the controller to read its task.

Sign conventions (paper section II, eq. (3) without the absolute value): angles are radians,
counter-clockwise positive; a point's lateral offset from a segment A -> B is
cross(B - A, P - A) / |B - A|, positive left of the direction of travel.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def wrap_angle(angle_rad: float) -> float:
    """The angle wrapped to [-pi, pi), exactly (no rounding: fmod is exact, and so is the one
    correction by 2 pi, by Sterbenz's lemma)."""
    r = math.fmod(angle_rad, TAU)
    if r >= math.pi:
        return r - TAU
    if r < -math.pi:
        return r + TAU
    return r


def wrap_angles(angles_rad: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` of every element (the same values, vectorised)."""
    r = np.fmod(np.asarray(angles_rad, dtype=float), TAU)
    return np.where(r >= math.pi, r - TAU, np.where(r < -math.pi, r + TAU, r))


def resample(vertices: tuple[tuple[float, float], ...], spacing_m: float) -> np.ndarray:
    """Points along the polyline every ``spacing_m`` metres at most, keeping every vertex (corners
    stay sharp): each edge is split into ceil(length / spacing) equal parts."""
    pts = [np.asarray(vertices[0], dtype=float)]
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing_m - 1e-9))
        for i in range(1, n + 1):
            pts.append(a + (b - a) * (i / n))
    return np.array(pts)


def resampled_count(vertices: tuple[tuple[float, float], ...], spacing_m: float) -> int:
    """How many points :func:`resample` makes, without making them (any count beyond 10**12, or one
    too large to compute, reads 10**12)."""
    cap = 10**12
    total = 1
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        parts = math.dist(a, b) / spacing_m - 1e-9
        total += max(1, math.ceil(parts)) if math.isfinite(parts) and parts < cap else cap
    return min(total, cap)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Distance along the polyline from its first point to each point [m]."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def tracking_error(points: np.ndarray, x: float, y: float, theta: float) -> tuple[float, float, int]:
    """(signed cross-track [m], heading error path angle minus heading [rad], segment index)
    against the nearest segment of the path."""
    a, b = points[:-1], points[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    p = np.array([x, y])
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / length2, 0.0, 1.0)
    nearest = a + ab * s[:, None]
    dist2 = np.einsum("ij,ij->i", p - nearest, p - nearest)
    i = int(np.argmin(dist2))
    cross = ab[i, 0] * (y - a[i, 1]) - ab[i, 1] * (x - a[i, 0])
    d = math.copysign(math.sqrt(dist2[i]), cross) if cross != 0 else math.sqrt(dist2[i])
    heading = wrap_angle(math.atan2(ab[i, 1], ab[i, 0]) - theta)
    return float(d), float(heading), i


def project(points: np.ndarray, x: float, y: float) -> float:
    """Distance along the polyline [m] of the point of the path nearest to (x, y)."""
    a, b = points[:-1], points[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    p = np.array([x, y], dtype=float)
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / length2, 0.0, 1.0)
    nearest = a + ab * s[:, None]
    i = int(np.argmin(np.einsum("ij,ij->i", p - nearest, p - nearest)))
    return float(arc_lengths(points)[i] + s[i] * math.sqrt(length2[i]))


def point_at(points: np.ndarray, s_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit tangent) at distance ``s_m`` along the polyline, clamped to its ends."""
    along = arc_lengths(points)
    s_m = min(max(s_m, 0.0), float(along[-1]))
    i = min(int(np.searchsorted(along, s_m, side="right")) - 1, len(points) - 2)
    ab = points[i + 1] - points[i]
    seg = float(np.linalg.norm(ab))
    return points[i] + ab * ((s_m - along[i]) / seg), ab / seg


def disc_gap(x: float, y: float, radius: float, shape: str, cx: float, cy: float, size: tuple[float, ...],
             yaw: float = 0.0) -> float:
    """Signed gap [m] between a disc at (x, y) and a static ``cylinder`` (size (r,)) or ``box``
    (size (sx, sy), full sides, rotated by yaw [rad]) centred at (cx, cy); negative when they overlap."""
    if shape == "cylinder":
        return math.hypot(x - cx, y - cy) - size[0] - radius
    c, s = math.cos(yaw), math.sin(yaw)
    ax = abs(c * (x - cx) + s * (y - cy)) - size[0] / 2.0  # in the box frame
    ay = abs(c * (y - cy) - s * (x - cx)) - size[1] / 2.0
    return math.hypot(max(ax, 0.0), max(ay, 0.0)) + min(max(ax, ay), 0.0) - radius
