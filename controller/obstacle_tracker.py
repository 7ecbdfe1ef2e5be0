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
    """Tracks from scan to scan; :meth:`update` once per control step."""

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

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 0

    def update(self, ranges_m: Sequence[float], pose: tuple[float, float, float]) -> Tracks:
        """Take one scan at the odometry ``pose`` (x, y, theta); return its points and tracks."""
        cfg = self.config
        r = np.asarray(ranges_m, dtype=float)[self.order]
        r = np.where(np.isfinite(r), r, self.max_range_m)
        hit = r < self.max_range_m - 1e-6
        index = np.flatnonzero(hit)
        x, y, theta = pose
        a = theta + self.angles[hit]
        pts = _pairs(x + r[hit] * np.cos(a), y + r[hit] * np.sin(a))
        labels = cluster(pts, index, r[hit], self.spacing_rad, cfg, self.wraps)
        n_clusters = int(labels.max()) + 1 if len(labels) else 0
        counts = np.bincount(labels, minlength=n_clusters)
        centroids = _pairs(np.bincount(labels, pts[:, 0], n_clusters),
                           np.bincount(labels, pts[:, 1], n_clusters)) / np.maximum(counts, 1)[:, None]
        extents = _extents(pts, labels, n_clusters)
        gates = np.maximum(cfg.gate_m, cfg.gate_rays * self.spacing_rad * np.hypot(centroids[:, 0] - x,
                                                                                    centroids[:, 1] - y))
        owner = self._associate(centroids, extents, gates)
        per_cluster = np.zeros((n_clusters, 2))  # the velocity each cluster's points get
        for c, track in enumerate(owner):
            if track.hits >= cfg.confirm_hits and track.extent_m <= cfg.static_extent_m:
                per_cluster[c] = (track.vx_mps, track.vy_mps)
        velocity = per_cluster[labels] if n_clusters else np.zeros((0, 2))
        seen = list(owner)
        # the original ray order, as the caller gave the rays
        back = np.argsort(self.order[hit], kind="stable")
        return Tracks(pts[back], velocity[back], seen)

    def _associate(self, centroids: np.ndarray, extents: np.ndarray, gates: np.ndarray) -> list[Track]:
        """Match clusters to tracks (greedy nearest neighbour), update, create and drop; the track of
        each cluster, in cluster order."""
        cfg, dt = self.config, self.dt_s
        predicted = np.array([[t.x_m + t.vx_mps * dt, t.y_m + t.vy_mps * dt] for t in self.tracks]).reshape(-1, 2)
        owner: list[Track | None] = [None] * len(centroids)
        used: set[int] = set()
        if len(predicted) and len(centroids):
            diff = centroids[:, None, :] - predicted[None, :, :]
            dist = np.hypot(diff[..., 0], diff[..., 1])
            order = np.argsort(dist, axis=None)
            # the pairs within their cluster's gate, nearest first (the others are never taken)
            order = order[(dist.ravel()[order] <= np.repeat(gates, len(predicted))[order])]
            left = min(len(centroids), len(predicted))  # pairs that can still be made
            for flat in order.tolist():
                c, t = divmod(flat, len(predicted))
                if owner[c] is not None or t in used:
                    continue
                owner[c] = self._correct(self.tracks[t], predicted[t], centroids[c], float(extents[c]))
                used.add(t)
                left -= 1
                if left == 0:
                    break
        kept = []
        for t, track in enumerate(self.tracks):
            if t not in used:
                track.misses += 1
                track.x_m, track.y_m = float(predicted[t, 0]), float(predicted[t, 1])
            if track.misses <= cfg.max_misses:
                kept.append(track)
        for c in range(len(centroids)):
            if owner[c] is None:
                owner[c] = Track(self._next_id, float(centroids[c, 0]), float(centroids[c, 1]),
                                 extent_m=float(extents[c]))
                self._next_id += 1
                kept.append(owner[c])
        self.tracks = kept
        return [t for t in owner if t is not None]

    def _correct(self, track: Track, predicted: np.ndarray, z: np.ndarray, extent_m: float) -> Track:
        cfg, dt = self.config, self.dt_s
        residual = z - predicted
        track.x_m = float(predicted[0] + cfg.alpha * residual[0])
        track.y_m = float(predicted[1] + cfg.alpha * residual[1])
        vx = track.vx_mps + cfg.beta * residual[0] / dt
        vy = track.vy_mps + cfg.beta * residual[1] / dt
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
