"""Range sensor and odometry (plant/sensor.py): rayTestBatch distances, field of view, mount pose, seeded
noise and dropout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.scenario import RobotSpec
from plant.robot import RobotState
from plant.sensor import Odometry, ray_angles
from tests.plant.conftest import scenario

BOX = [0.4, 0.4]


def ray(world, angle: float) -> int:
    """Index of the ray pointing at ``angle`` in the robot frame."""
    diff = np.abs(np.angle(np.exp(1j * (world.angles - angle))))
    i = int(np.argmin(diff))
    assert diff[i] < 1e-9
    return i


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, -135.0])
def test_rays_read_boxes_in_front_at_the_side_and_behind(world, dynamics, heading_deg):
    th = math.radians(heading_deg)

    def at(forward: float, left: float) -> dict:  # a box placed in the robot's frame
        x = 5.0 + forward * math.cos(th) - left * math.sin(th)
        y = forward * math.sin(th) + left * math.cos(th)
        return {"shape": "box", "x": x, "y": y, "size": BOX, "yaw_deg": heading_deg}

    sc = scenario(
        robot={"start": [5.0, 0.0], "start_heading_deg": heading_deg, "dynamics": dynamics},
        sensor={"rays": 8, "fov_deg": 360.0, "max_range_m": 4.0},
        static=[at(2.0, 0.0), at(0.0, 1.5), at(-2.5, 0.0)],
    )
    world.reset(sc, seed=0)
    r = world.ranges()
    tol = 1e-3 if dynamics == "kinematic" else 2e-3  # the wheeled body settles by a fraction of a mm
    assert r[ray(world, 0.0)] == pytest.approx(2.0 - 0.2, abs=tol)
    assert r[ray(world, math.pi / 2)] == pytest.approx(1.5 - 0.2, abs=tol)
    assert r[ray(world, -math.pi)] == pytest.approx(2.5 - 0.2, abs=tol)
    assert r[ray(world, -math.pi / 2)] == pytest.approx(4.0)  # nothing on the right within range


def test_field_of_view_and_ray_layout(world):
    world.reset(scenario(sensor={"rays": 5, "fov_deg": 120.0}), seed=0)
    assert world.angles == pytest.approx(np.radians([-60.0, -30.0, 0.0, 30.0, 60.0]))
    world.reset(scenario(sensor={"rays": 4, "fov_deg": 360.0}), seed=0)
    assert world.angles == pytest.approx([-math.pi, -math.pi / 2, 0.0, math.pi / 2])


def test_mount_pose_moves_the_sensor_origin(world):
    sc = scenario(
        sensor={"rays": 4, "fov_deg": 360.0, "mount_x_m": 0.1, "mount_yaw_deg": 90.0},
        static=[{"shape": "box", "x": 2.0, "y": 0.0, "size": BOX}, {"shape": "box", "x": -2.5, "y": 0.0, "size": BOX}],
        robot={"start": [0.0, 0.0]}, arena={"bounds": [-5.0, -5.0, 12.0, 5.0]},
    )
    world.reset(sc, seed=0)
    assert world.angles == pytest.approx([-math.pi / 2, 0.0, math.pi / 2, math.pi])
    r = world.ranges()
    assert r[ray(world, 0.0)] == pytest.approx(2.0 - 0.2 - 0.1, abs=1e-3)
    assert r[ray(world, math.pi)] == pytest.approx(2.5 - 0.2 + 0.1, abs=1e-3)


def _readings(world, seed: int, steps: int = 40, **sensor) -> np.ndarray:
    sc = scenario(sensor={"rays": 32, "max_range_m": 3.0, **sensor},
                  arena={"bounds": [-1.0, -1.0, 1.5, 1.0]}, path={"vertices": [[0.0, 0.0], [1.0, 0.0]]})
    world.reset(sc, seed=seed)
    return np.array([world.ranges() for _ in range(steps)])


def test_noise_is_gaussian_with_the_set_std_and_follows_the_seed(world):
    clean = _readings(world, 1, steps=1)[0]
    assert (clean < 2.9).all()  # every ray hits a wall of the small arena
    a = _readings(world, 1, noise_std_m=0.05)
    b = _readings(world, 1, noise_std_m=0.05)
    c = _readings(world, 2, noise_std_m=0.05)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    err = a - clean
    assert abs(err.mean()) < 0.005 and err.std() == pytest.approx(0.05, rel=0.1)


def test_dropout_reads_max_range_with_the_set_probability_and_follows_the_seed(world):
    a = _readings(world, 3, dropout=0.25)
    b = _readings(world, 3, dropout=0.25)
    assert np.array_equal(a, b)
    assert np.mean(a == 3.0) == pytest.approx(0.25, abs=0.04)


def test_ray_angles_without_a_world():
    assert ray_angles(1, 90.0) == pytest.approx([0.0])
    assert ray_angles(3, 90.0) == pytest.approx([-math.pi / 4, 0.0, math.pi / 4])
    assert ray_angles(8, 360.0)[4] == 0.0  # straight ahead is a ray of an even 360 deg count


def test_odometry_without_noise_is_the_truth_and_with_noise_follows_its_stream():
    s = RobotState(1.0, 2.0, 0.5, 0.3, -0.1)
    assert Odometry(RobotSpec(), np.random.default_rng(0)).read(s) is s
    noisy = RobotSpec(odometry_noise_std_m=0.05)
    a, b = (Odometry(noisy, np.random.default_rng(4)).read(s) for _ in range(2))
    assert a == b and a != s and (a.theta, a.v, a.w) == (s.theta, s.v, s.w)
