"""The obstacle tracker (controller/parts/obstacle_tracker.py) on synthetic scans of the kinematic model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import kinematic as km
from controller.base import ControllerError
from controller.parts.obstacle_tracker import ObstacleTracker, TrackerConfig, cluster

ANGLES = km.default_ray_angles(32)
DT_S = 0.1


def _run(discs: list[km.Circle], robot_vx_mps: float = 0.0, steps: int = 30, noise_m: float = 0.01,
         dropout: float = 0.02, rays=ANGLES):
    """Scan the discs from a robot driving along +x; the tracker's last result and the discs' centres."""
    rng = np.random.default_rng(1)
    tracker = ObstacleTracker(DT_S, 0.5, rays, 3.0)
    for k in range(steps):
        t = k * DT_S
        x = robot_vx_mps * t
        circles = np.array([[*d.at(t), d.radius_m] for d in discs])
        r = km.ray_cast(x, 0.0, 0.0, rays, circles, 3.0)
        r = np.clip(r + rng.normal(0.0, noise_m, r.shape), 0.0, 3.0)
        r[rng.random(r.shape) < dropout] = 3.0
        out = tracker.update(r, (x, 0.0, 0.0))
    return out, [d.at((steps - 1) * DT_S) for d in discs]


def _nearest(tracks, xy):
    return min(tracks, key=lambda tr: math.hypot(tr.x_m - xy[0], tr.y_m - xy[1]))


@pytest.mark.parametrize(("vx", "vy"), [(-0.45, 0.0), (-0.3, 0.2)])
def test_a_disc_coming_at_the_robot_gets_its_velocity(vx, vy):
    disc = km.Circle(2.6, -0.3, 0.25, vx, vy)
    out, (centre,) = _run([disc], steps=25)
    track = _nearest(out.tracks, centre)
    assert math.hypot(track.vx_mps - vx, track.vy_mps - vy) < 0.12
    # every hit of the disc carries the track's velocity
    near = np.hypot(out.points_xy[:, 0] - centre[0], out.points_xy[:, 1] - centre[1]) < 0.4
    assert near.any() and np.allclose(out.point_velocity[near], (track.vx_mps, track.vy_mps))


def test_a_static_disc_reads_slow_while_the_robot_stands_and_drives():
    for robot_vx in (0.0, 0.3):
        out, (centre,) = _run([km.Circle(1.5, -1.2, 0.3)], robot_vx_mps=robot_vx, steps=25)
        track = _nearest(out.tracks, centre)
        assert math.hypot(track.vx_mps, track.vy_mps) < (0.03 if robot_vx == 0.0 else 0.3)


def test_two_discs_are_two_tracks_and_a_new_track_reports_no_velocity_yet():
    discs = [km.Circle(2.0, 1.0, 0.25, -0.3, 0.0), km.Circle(2.0, -1.0, 0.25)]
    out, centres = _run(discs, steps=20, noise_m=0.0, dropout=0.0)
    a, b = (_nearest(out.tracks, c) for c in centres)
    assert a.ident != b.ident and a.vx_mps < -0.15 and abs(b.vx_mps) < 0.05
    fresh = ObstacleTracker(DT_S, 0.5, ANGLES, 3.0)
    first = fresh.update(km.ray_cast(0.0, 0.0, 0.0, ANGLES, np.array([[1.0, 0.0, 0.3]]), 3.0), (0.0, 0.0, 0.0))
    assert len(first.tracks) == 1 and not first.point_velocity.any()


def test_a_wall_is_static_structure():
    # a long row of touching discs: one cluster, longer than static_extent_m, so no velocity
    rays = km.default_ray_angles(64)
    wall = [km.Circle(x, 1.0, 0.1) for x in np.arange(-1.0, 2.0, 0.15)]
    out, _ = _run(wall, robot_vx_mps=0.4, steps=15, noise_m=0.0, dropout=0.0, rays=rays)
    assert not out.point_velocity.any()


def test_clustering_joins_neighbours_and_bridges_one_lost_ray():
    pts = np.array([[1.0, 0.0], [1.0, 0.1], [1.0, 0.2], [2.5, 2.0]])
    labels = cluster(pts, np.array([0, 1, 3, 4]), np.array([1.0, 1.0, 1.0, 3.0]), 0.1, TrackerConfig(), False)
    assert labels.tolist() == [0, 0, 0, 1]


def test_bad_settings_are_refused():
    with pytest.raises(ControllerError, match="alpha"):
        TrackerConfig(alpha=0.0)
