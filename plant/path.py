"""The reference path: a polyline resampled into equally spaced points (the paper's section II),
and the ground-truth tracking errors against it, used by the referee.

Sign convention (eq. (3) without the absolute value): the lateral error is
cross(B - A, P - A) / |B - A|, positive when the robot is left of the direction A -> B.
"""

from __future__ import annotations

import math

import numpy as np


def resample(vertices: tuple[tuple[float, float], ...], spacing_m: float) -> np.ndarray:
    """Points along the polyline every ``spacing_m`` metres, keeping every vertex (corners stay sharp).

    Each edge is split into ceil(length / spacing) equal parts, so spacing is at most ``spacing_m``
    and exactly equal within an edge.
    """
    pts = [np.asarray(vertices[0], dtype=float)]
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, math.ceil(np.linalg.norm(b - a) / spacing_m - 1e-9))
        for i in range(1, n + 1):
            pts.append(a + (b - a) * (i / n))
    return np.array(pts)


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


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


def length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
