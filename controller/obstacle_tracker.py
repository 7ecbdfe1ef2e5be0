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
from collections.abc import Sequence
from dataclasses import dataclass, field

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


@dataclass(frozen=True, eq=False)
class Tracks:
    """One scan's result: its hit points, the cluster of each, and the tracks."""

    points_xy: np.ndarray  # (n, 2) world-frame hits of this scan [m]
    point_velocity: np.ndarray  # (n, 2) the velocity of each point's track (0 until confirmed) [m/s]
    tracks: list[Track] = field(default_factory=list)  # the tracks seen this scan, confirmed or not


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
        self._rays_round = int(round(2.0 * math.pi / self.spacing_rad)) if self.spacing_rad > 0 else 0

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 0

    def update(self, ranges_m: Sequence[float], pose: tuple[float, float, float],
               world: tuple[list[float], list[float]] | None = None) -> Tracks:
        """Take one scan at the odometry ``pose`` (x, y, theta); return its points and tracks.

        ``world`` (optional) is (x, y) of every ray in the caller's order, x + r cos(theta + a) and
        y + r sin(theta + a), computed from these ranges, which must then be finite and >= 0
        (:meth:`controller.flc.RayGroups.scan` gives both); without it they are computed here.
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
            wx = [x + v * cos(theta + a) if v < limit else 0.0 for v, a in zip(rl, self._raw_angle_list, strict=True)]
            wy = [y + v * sin(theta + a) if v < limit else 0.0 for v, a in zip(rl, self._raw_angle_list, strict=True)]
        else:
            wx, wy = world
        # Segmentation, in angle order, one hit at a time: the jump-distance rule of cluster(), and each
        # cluster's sums (in hit order, as np.bincount adds them) and bounding box on the way.
        join_m, reach_scale = cfg.join_m, cfg.join_rays * self.spacing_rad
        hypot = math.hypot
        hits: list[int] = []  # rays that hit, in angle order
        labels: list[int] = []
        clusters: list[list] = []  # [sum x, sum y, count, min x, max x, min y, max y, first hit]
        acc: list = []
        prev_place = prev_r = prev_x = prev_y = 0.0
        for place, ray in enumerate(self._sorted):
            r_m = rl[ray]
            if not r_m < limit:
                continue
            px, py = wx[ray], wy[ray]
            if hits:
                reach = reach_scale * (r_m if r_m < prev_r else prev_r)
                joined = hypot(px - prev_x, py - prev_y) < (reach if reach > join_m else join_m) \
                    and place - prev_place <= 2
            else:
                joined = False
            if joined:
                acc[0] += px
                acc[1] += py
                acc[2] += 1
                if px < acc[3]:
                    acc[3] = px
                if px > acc[4]:
                    acc[4] = px
                if py < acc[5]:
                    acc[5] = py
                if py > acc[6]:
                    acc[6] = py
            else:
                acc = [0.0 + px, 0.0 + py, 1, px, px, py, py, len(hits)]
                clusters.append(acc)
            labels.append(len(clusters) - 1)
            hits.append(ray)
            prev_place, prev_r, prev_x, prev_y = place, r_m, px, py
        if len(clusters) > 1 and self.wraps:  # the last cluster may continue the first across the wrap
            first, last = hits[0], hits[-1]
            near_rays = self._rays_round - (self._rank[last] - self._rank[first]) <= 2
            near = math.dist((wx[first], wy[first]), (wx[last], wy[last])) < max(
                join_m, reach_scale * min(rl[first], rl[last]))
            if near_rays and near:
                tail, head = clusters.pop(), clusters[0]
                for j in range(tail[7], len(hits)):  # added after the first cluster's hits, in order
                    px, py = wx[hits[j]], wy[hits[j]]
                    head[0] += px
                    head[1] += py
                    labels[j] = 0
                head[2] += tail[2]
                head[3], head[4] = min(head[3], tail[3]), max(head[4], tail[4])
                head[5], head[6] = min(head[5], tail[5]), max(head[6], tail[6])
        centroids = [(c[0] / c[2], c[1] / c[2]) for c in clusters]
        extents = [hypot(c[4] - c[3], c[6] - c[5]) for c in clusters]
        gate_m, gate_scale = cfg.gate_m, cfg.gate_rays * self.spacing_rad
        gates = []
        for cx, cy in centroids:
            gate = gate_scale * hypot(cx - x, cy - y)
            gates.append(gate if gate > gate_m else gate_m)
        owner = self._associate(centroids, extents, gates)
        # the velocity each cluster's points get (0 until confirmed, and for static structure)
        confirm, static = cfg.confirm_hits, cfg.static_extent_m
        moving = [(t.vx_mps, t.vy_mps) if t.hits >= confirm and t.extent_m <= static else None for t in owner]
        n = len(hits)
        in_order = sorted(range(n), key=hits.__getitem__)  # the hits in the caller's ray order
        points = np.array([v for j in in_order for v in (wx[hits[j]], wy[hits[j]])], dtype=float).reshape(n, 2)
        if any(moving):
            zero = (0.0, 0.0)
            velocity = np.array([v for j in in_order for v in (moving[labels[j]] or zero)],
                                dtype=float).reshape(n, 2)
        else:
            velocity = np.zeros((n, 2))
        return Tracks(points, velocity, owner)

    def _associate(self, centroids: list[tuple[float, float]], extents: list[float],
                   gates: list[float]) -> list[Track]:
        """Match clusters to tracks (greedy nearest neighbour), update, create and drop; the track of
        each cluster, in cluster order."""
        cfg, dt = self.config, self.dt_s
        predicted = [(t.x_m + t.vx_mps * dt, t.y_m + t.vy_mps * dt) for t in self.tracks]
        n_tracks = len(predicted)
        owner: list[Track | None] = [None] * len(centroids)
        used: set[int] = set()
        if n_tracks and centroids:
            # the pairs within their cluster's gate, nearest first (the others are never taken); a
            # pair farther apart than the gate along x or y is outside it
            pairs = []
            for c, ((cx, cy), gate) in enumerate(zip(centroids, gates, strict=True)):
                for t, (tx, ty) in enumerate(predicted):
                    dx, dy = cx - tx, cy - ty
                    if abs(dx) <= gate and abs(dy) <= gate:
                        dist = math.hypot(dx, dy)
                        if dist <= gate:
                            pairs.append((dist, c * n_tracks + t))
            pairs.sort()
            left = min(len(centroids), n_tracks)  # pairs that can still be made
            for _dist, flat in pairs:
                c, t = divmod(flat, n_tracks)
                if owner[c] is not None or t in used:
                    continue
                owner[c] = self._correct(self.tracks[t], predicted[t], centroids[c], extents[c])
                used.add(t)
                left -= 1
                if left == 0:
                    break
        kept = []
        for t, track in enumerate(self.tracks):
            if t not in used:
                track.misses += 1
                track.x_m, track.y_m = predicted[t]
            if track.misses <= cfg.max_misses:
                kept.append(track)
        for c, (cx, cy) in enumerate(centroids):
            if owner[c] is None:
                owner[c] = Track(self._next_id, cx, cy, extent_m=extents[c])
                self._next_id += 1
                kept.append(owner[c])
        self.tracks = kept
        return [t for t in owner if t is not None]

    def _correct(self, track: Track, predicted: tuple[float, float], z: tuple[float, float],
                 extent_m: float) -> Track:
        cfg, dt = self.config, self.dt_s
        rx, ry = z[0] - predicted[0], z[1] - predicted[1]
        track.x_m = predicted[0] + cfg.alpha * rx
        track.y_m = predicted[1] + cfg.alpha * ry
        vx = track.vx_mps + cfg.beta * rx / dt
        vy = track.vy_mps + cfg.beta * ry / dt
        speed = math.hypot(vx, vy)
        if speed > self.max_speed_mps:
            vx, vy = vx * self.max_speed_mps / speed, vy * self.max_speed_mps / speed
        if extent_m > cfg.static_extent_m:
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
