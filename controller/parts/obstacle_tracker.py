"""Seeing movers as movers: obstacles tracked from the range readings, each with a velocity estimate.

Not in Du & Wang (their FLC reads three ray groups and no more). The steps are the textbook ones
of laser-scan multi-target tracking:

1. Segmentation: the hit points of one scan (world frame, odometry pose) are split into clusters
   by the jump-distance rule (Premebida and Nunes, "Segmentation and geometric primitives
   extraction from 2D laser range data", 2005): neighbouring rays belong to one object when their
   hits are less than ``join_m`` (or ``join_rays`` ray spacings at that range, whichever is larger)
   apart; one lost ray (dropout) between two hits does not split an object.
2. Association: greedy global nearest neighbour between the tracks' predicted positions and the
   clusters' centroids, gated at ``gate_m`` or ``gate_rays`` ray spacings at the cluster's range,
   whichever is larger (Bar-Shalom, Willett and Tian, "Tracking and Data Fusion", 2011, ch. 7). A
   small object far away is hit by one ray at a time; its tangential motion shows only as jumps from
   ray to ray, which the gate must let through and the filter averages into a velocity.
3. Filtering: one alpha-beta filter per track on the centroid (Kalata, "The tracking index",
   IEEE Trans. AES 20(2), 1984): x_p = x + v dt; r = z - x_p; x = x_p + alpha r; v = v + beta r / dt.
   The speed is bounded by ``max_speed_mps`` (the paper's bound on obstacle speed, the robot's top
   speed). A cluster longer than ``static_extent_m`` (a wall, a long box side) is static
   structure: its centroid slides along it as the robot moves, so its velocity is held at zero.
   A track reports its velocity only once it has been seen ``confirm_hits`` times; it is dropped
   after ``max_misses`` scans without a cluster.

The centroid of a disc's visible arc lies on the near side of the disc, but it moves with the disc,
so the velocity estimate is unbiased while the bearing changes slowly. Every hit point of a scan is
given the velocity of the track of its cluster (:attr:`Tracks.point_velocity`), so an avoidance that
predicts the points ahead sees a mover's whole visible outline move. Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from controller.base import ControllerError


@dataclass(frozen=True)
class TrackerConfig:
    """Segmentation, association and filter settings."""

    join_m: float = 0.3  # neighbouring hits closer than this are one object [m]
    join_rays: float = 1.6  # ... or closer than this many ray spacings at their range
    gate_m: float = 0.45  # a cluster farther than this from a track's prediction starts a new track [m]
    gate_rays: float = 1.3  # ... unless within this many ray spacings at its range (a ray jump)
    alpha: float = 0.4  # position gain of the alpha-beta filter
    beta: float = 0.08  # velocity gain
    static_extent_m: float = 1.0  # clusters longer than this are static structure [m]
    confirm_hits: int = 3  # scans before a track reports a velocity
    max_misses: int = 3  # scans without a cluster before a track is dropped

    def __post_init__(self) -> None:
        if min(self.join_m, self.join_rays, self.gate_m, self.static_extent_m) <= 0.0:
            raise ControllerError("tracker: join_m, join_rays, gate_m and static_extent_m must be > 0")
        if not (0.0 < self.alpha <= 1.0 and 0.0 <= self.beta <= 2.0):
            raise ControllerError("tracker: need 0 < alpha <= 1 and 0 <= beta <= 2")
        if self.confirm_hits < 1 or self.max_misses < 0:
            raise ControllerError("tracker: need confirm_hits >= 1 and max_misses >= 0")


@dataclass
class Track:
    """One tracked object."""

    ident: int
    x_m: float
    y_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    extent_m: float = 0.0  # length of its last cluster (first to last hit) [m]
    hits: int = 1
    misses: int = 0


@dataclass(eq=False)  # built every step: not frozen, as a frozen one's __init__ pays an object.__setattr__ per field
class Tracks:
    """One scan's result: its hit points, the velocity of each, and the tracks.

    The points and velocities are complex numbers x + iy (complex subtraction and ``abs`` are
    exactly numpy's componentwise difference and ``np.hypot``, see :mod:`controller.parts.velocity_obstacle`);
    :attr:`points_xy` and :attr:`point_velocity` are the same as (n, 2) arrays, made when asked for.
    """

    points: list[complex]  # world-frame hits of this scan, in the caller's ray order [m]
    velocities: list[complex]  # the velocity of each point's track (0 until confirmed) [m/s]
    tracks: list[Track] = field(default_factory=list)  # the tracks seen this scan, confirmed or not

    @cached_property
    def points_xy(self) -> np.ndarray:
        """(n, 2) world-frame hits of this scan [m]."""
        return complex_xy(self.points)

    @cached_property
    def point_velocity(self) -> np.ndarray:
        """(n, 2) the velocity of each point's track (0 until confirmed) [m/s]."""
        return complex_xy(self.velocities)


def complex_xy(values: list[complex]) -> np.ndarray:
    """(n, 2) x and y of complex numbers x + iy."""
    return np.array(values, dtype=complex).view(float).reshape(-1, 2)


def cluster(points_xy: np.ndarray, ray_index: np.ndarray, ranges_m: np.ndarray, spacing_rad: float,
            config: TrackerConfig, wraps: bool) -> np.ndarray:
    """Cluster label of each hit (hits in ray order; ``ray_index`` their rays; ``wraps``: the last ray
    neighbours the first, a 360-degree sensor)."""
    n = len(points_xy)
    labels = np.zeros(n, dtype=int)
    if n == 0:
        return labels
    step = points_xy[1:] - points_xy[:-1]  # np.diff, without its overhead
    gaps = np.hypot(step[:, 0], step[:, 1])
    reach = np.maximum(config.join_m, config.join_rays * spacing_rad * np.minimum(ranges_m[1:], ranges_m[:-1]))
    joined = (gaps < reach) & (ray_index[1:] - ray_index[:-1] <= 2)
    labels[1:] = np.cumsum(~joined)
    if wraps and n > 1 and labels[-1] > 0:
        total = int(ray_index[-1] - ray_index[0])
        rays = int(round(2.0 * math.pi / spacing_rad)) if spacing_rad > 0 else 0
        near_rays = rays - total <= 2
        near = math.dist(points_xy[0], points_xy[-1]) < max(config.join_m, config.join_rays * spacing_rad *
                                                              min(ranges_m[0], ranges_m[-1]))
        if near_rays and near:
            labels[labels == labels[-1]] = 0
    return labels


class ObstacleTracker:
    """Tracks from scan to scan; :meth:`update` once per control step.

    A scan has a few dozen rays and a handful of objects, so :meth:`update` works on plain floats
    (a numpy call costs more than its arithmetic at that size): the same operations, in the same
    order, as :func:`cluster` and the bincount centroids would do, once per hit.
    """

    def __init__(self, dt_s: float, max_speed_mps: float, ray_angles_rad: Sequence[float], max_range_m: float,
                 config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.dt_s = float(dt_s)
        self.max_speed_mps = float(max_speed_mps)
        self.max_range_m = float(max_range_m)
        angles = np.asarray(ray_angles_rad, dtype=float)
        self.order = np.argsort(np.remainder(angles, 2.0 * math.pi), kind="stable")
        self.angles = angles[self.order]
        sorted_mod = np.remainder(self.angles, 2.0 * math.pi)
        gaps = np.diff(sorted_mod)
        self.spacing_rad = float(np.median(gaps)) if gaps.size else 2.0 * math.pi
        self.wraps = angles.size > 2 and (2.0 * math.pi - (sorted_mod[-1] - sorted_mod[0])) <= 1.5 * self.spacing_rad
        self.tracks: list[Track] = []
        self._next_id = 0
        self._raw_angle_list = angles.tolist()
        self._sorted = self.order.tolist()  # the rays in angle order (indices into the caller's order)
        self._rank = [0] * len(self._sorted)  # each ray's place in that order
        for place, ray in enumerate(self._sorted):
            self._rank[ray] = place
        n = len(self._sorted)
        start = self._sorted[0] if n else 0  # the angle order is usually the caller's, turned round here
        self._turn = start if self._sorted == list(range(start, n)) + list(range(start)) else None
        self._rays_round = int(round(2.0 * math.pi / self.spacing_rad)) if self.spacing_rad > 0 else 0
        # the filter's settings as plain attributes, read for every track every step
        self._alpha, self._beta, self._static_m = self.config.alpha, self.config.beta, self.config.static_extent_m

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 0

    def update(self, ranges_m: Sequence[float], pose: tuple[float, float, float],
               world: tuple[list[complex], list[int]] | None = None) -> Tracks:
        """Take one scan at the odometry ``pose`` (x, y, theta); return its points and tracks.

        ``world`` (optional) is the hits (x + r cos(theta + a)) + i (y + r sin(theta + a)) of every
        ray whose range is below max range, and those rays, in the caller's order, computed from
        these ranges, which must then be finite and >= 0 (:meth:`controller.parts.ray_groups.RayGroups.scan`
        gives both); without it they are computed here.
        """
        cfg = self.config
        max_range = self.max_range_m
        x, y, theta = pose
        if type(ranges_m) is tuple or type(ranges_m) is list:
            rl = ranges_m
        else:
            rl = np.asarray(ranges_m, dtype=float).tolist()
        limit = max_range - 1e-6
        if world is None:
            rl = [v if math.isfinite(v) else max_range for v in rl]
            cos, sin = math.cos, math.sin  # the values np.cos and np.sin give
            rays = [i for i, v in enumerate(rl) if v < limit]
            points = [complex(x + rl[i] * cos(theta + self._raw_angle_list[i]),
                              y + rl[i] * sin(theta + self._raw_angle_list[i])) for i in rays]
        else:
            points, rays = world
            if rays and max(map(rl.__getitem__, rays)) >= limit:  # within 1e-6 of max range: no hit for the tracker
                kept = [j for j, i in enumerate(rays) if rl[i] < limit]
                points, rays = [points[j] for j in kept], [rays[j] for j in kept]
        clusters, label_of = self._segment(rays, points, rl)
        gate_m, gate_scale = cfg.gate_m, cfg.gate_rays * self.spacing_rad
        robot = complex(x, y)
        centroids, extents, gates = [], [], []  # of each cluster, in one pass
        for total, count, x0, x1, y0, y1, _first in clusters:
            c = complex(total.real / count, total.imag / count)
            centroids.append(c)
            extents.append(abs(complex(x1 - x0, y1 - y0)))  # np.hypot of the box
            gate = gate_scale * abs(c - robot)
            gates.append(gate if gate > gate_m else gate_m)
        owner = self._associate(centroids, extents, gates)
        # the velocity each cluster's points get (0 until confirmed, and for static structure)
        confirm, static = cfg.confirm_hits, cfg.static_extent_m
        moving = [complex(t.vx_mps, t.vy_mps) if t.hits >= confirm and t.extent_m <= static else 0j for t in owner]
        if any(moving):
            velocities = [moving[c] for c in label_of]
        else:
            velocities = [0j] * len(points)
        return Tracks(points, velocities, owner)

    def _segment(self, rays: list[int], points: list[complex], rl: Sequence[float]) -> tuple[list[list], list[int]]:
        """Segmentation, in angle order, one hit at a time: the jump-distance rule of :func:`cluster`
        (with its wrap-around), and each cluster's sum (in hit order, as np.bincount adds them),
        count and bounding box on the way. The clusters, and the cluster of each hit."""
        cfg = self.config
        rank = self._rank
        rays_o, points_o, k, order = self._angle_order(rays, points)
        join_m, reach_scale = cfg.join_m, cfg.join_rays * self.spacing_rad
        labels_o = []  # cluster of each hit (angle order)
        clusters: list[list] = []  # [sum, count, min x, max x, min y, max y, first place in order]
        # the open cluster in locals (cheaper than list items), stored when the next one starts
        total, count, x0, x1, y0, y1, first = 0j, 0, 0.0, 0.0, 0.0, 0.0, 0
        prev_place = -10  # so that the first hit starts a cluster
        prev_r = 0.0
        prev_p = 0j
        for place_in_order, (ray, p) in enumerate(zip(rays_o, points_o, strict=True)):
            r_m = rl[ray]
            place = rank[ray]
            reach = reach_scale * (r_m if r_m < prev_r else prev_r)
            px, py = p.real, p.imag
            if place - prev_place <= 2 and abs(p - prev_p) < (reach if reach > join_m else join_m):
                total += p
                count += 1
                if px < x0:
                    x0 = px
                if px > x1:
                    x1 = px
                if py < y0:
                    y0 = py
                if py > y1:
                    y1 = py
            else:
                if count:
                    clusters.append([total, count, x0, x1, y0, y1, first])
                total, count, x0, x1, y0, y1, first = 0.0 + p, 1, px, px, py, py, place_in_order
            labels_o.append(len(clusters))
            prev_place, prev_r, prev_p = place, r_m, p
        if count:
            clusters.append([total, count, x0, x1, y0, y1, first])
        if len(clusters) > 1 and self.wraps:  # the last cluster may continue the first across the wrap
            self._join_across_wrap(clusters, labels_o, rays_o, points_o, rl)
        return clusters, self._caller_order(labels_o, k, order)

    def _angle_order(self, rays: list[int], points: list[complex]
                     ) -> tuple[list[int], list[complex], int, list[int] | None]:
        """The hits in angle order: the caller's order turned round at the first ray of the angle order
        (at place ``k`` of the caller's hits), or, when the caller's order is not the angle order
        turned round, sorted by angle (``order``: the caller's index of each hit in angle order)."""
        if self._turn is not None:
            k = bisect_left(rays, self._turn)
            return rays[k:] + rays[:k], points[k:] + points[:k], k, None  # slices: no index loop
        rank = self._rank
        order = sorted(range(len(rays)), key=lambda j: rank[rays[j]])
        return [rays[j] for j in order], [points[j] for j in order], 0, order

    @staticmethod
    def _caller_order(labels_o: list[int], k: int, order: list[int] | None) -> list[int]:
        """The labels of :meth:`_angle_order`'s hits back in the caller's order."""
        n = len(labels_o)
        if order is None:
            return labels_o[n - k:] + labels_o[:n - k]
        label_of = [0] * n
        for j, label in zip(order, labels_o, strict=True):
            label_of[j] = label
        return label_of

    def _join_across_wrap(self, clusters: list[list], labels_o: list[int], rays_o: list[int],
                          points_o: list[complex], rl: Sequence[float]) -> None:
        """:meth:`_segment`'s wrap-around: the last cluster joins the first when their end hits are
        near in ray and in distance (the jump-distance rule across the wrap); ``clusters`` and
        ``labels_o`` (angle order) are changed in place."""
        cfg = self.config
        n = len(rays_o)
        rank = self._rank
        join_m, reach_scale = cfg.join_m, cfg.join_rays * self.spacing_rad
        near_rays = self._rays_round - (rank[rays_o[-1]] - rank[rays_o[0]]) <= 2
        gap = points_o[0] - points_o[-1]
        near = math.hypot(gap.real, gap.imag) < max(  # math.dist(first, last)
            join_m, reach_scale * min(rl[rays_o[0]], rl[rays_o[-1]]))
        if near_rays and near:
            tail, head = clusters.pop(), clusters[0]
            for place_in_order in range(tail[6], n):  # added after the first cluster's hits, in order
                head[0] += points_o[place_in_order]
                labels_o[place_in_order] = 0
            head[1] += tail[1]
            head[2], head[3] = min(head[2], tail[2]), max(head[3], tail[3])
            head[4], head[5] = min(head[4], tail[4]), max(head[5], tail[5])

    def _associate(self, centroids: list[complex], extents: list[float], gates: list[float]) -> list[Track]:
        """Match clusters to tracks (greedy nearest neighbour), update, create and drop; the track of
        each cluster, in cluster order."""
        cfg, dt = self.config, self.dt_s
        tracks = self.tracks
        predicted = [complex(t.x_m + t.vx_mps * dt, t.y_m + t.vy_mps * dt) for t in tracks]
        owner: list[Track | None] = [None] * len(centroids)
        used = [False] * len(tracks)
        matched = 0
        if tracks and centroids:
            # the pairs within their cluster's gate, nearest first (the others are never taken);
            # ties go to the lower cluster, then the lower track
            pairs = [(dist, c, t) for c, (z, gate) in enumerate(zip(centroids, gates, strict=True))
                     for t, q in enumerate(predicted) if (dist := abs(z - q)) <= gate]  # np.hypot of the differences
            pairs.sort()
            most = min(len(centroids), len(tracks))  # pairs that can be made
            correct = self._correct
            for _dist, c, t in pairs:
                if used[t] or owner[c] is not None:
                    continue
                owner[c] = correct(tracks[t], predicted[t], centroids[c], extents[c])
                used[t] = True
                matched += 1
                if matched == most:
                    break
        kept = []
        max_misses = cfg.max_misses
        for t, track in enumerate(tracks):
            if not used[t]:
                track.misses += 1
                track.x_m, track.y_m = predicted[t].real, predicted[t].imag
            if track.misses <= max_misses:
                kept.append(track)
        if matched < len(centroids):  # (not `None in owner`: that calls Track.__eq__ per track)
            for c, z in enumerate(centroids):
                if owner[c] is None:
                    owner[c] = Track(self._next_id, z.real, z.imag, extent_m=extents[c])
                    self._next_id += 1
                    kept.append(owner[c])
        self.tracks = kept
        return owner  # type: ignore[return-value]  # every cluster has its track now

    def _correct(self, track: Track, predicted: complex, z: complex, extent_m: float) -> Track:
        alpha, beta, dt, top = self._alpha, self._beta, self.dt_s, self.max_speed_mps
        rx, ry = z.real - predicted.real, z.imag - predicted.imag
        track.x_m = predicted.real + alpha * rx
        track.y_m = predicted.imag + alpha * ry
        vx = track.vx_mps + beta * rx / dt
        vy = track.vy_mps + beta * ry / dt
        speed = math.hypot(vx, vy)
        if speed > top:
            vx, vy = vx * top / speed, vy * top / speed
        if extent_m > self._static_m:
            vx = vy = 0.0
        track.vx_mps, track.vy_mps = vx, vy
        track.extent_m = extent_m
        track.hits += 1
        track.misses = 0
        return track


def _extents(points: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """Diagonal of each cluster's bounding box [m]."""
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    np.minimum.at(lo, labels, points)
    np.maximum.at(hi, labels, points)
    return np.hypot(*(hi - lo).T) if n else np.zeros(0)


def _pairs(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n, 2) from two (n,) arrays (``np.column_stack`` without its generality)."""
    out = np.empty((len(x), 2))
    out[:, 0], out[:, 1] = x, y
    return out
