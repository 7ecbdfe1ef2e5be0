"""Wheeled mode: the URDF robot on its motors follows the commanded (v, w) through the wheels."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from bus_schemas.scenario import RobotSpec
from plant.bullet import import_pybullet
from plant.robot import diffbot_urdf
from tests.plant.conftest import drive, scenario

WHEELED = {"dynamics": "wheeled"}
# Tolerances of the wheeled body against the command once the ramp is over: measured below 5e-4 m/s
# and 7e-4 rad/s for |v| <= 0.5, |w| <= 1.5; these leave room without hiding a wrong relation.
V_TOL_MPS = 0.005
W_TOL_RADPS = 0.01


def wheel_speeds(world) -> list[float]:
    p, b = import_pybullet(), world.body
    return [p.getJointState(b.id, j, physicsClientId=world.client)[1] for j in b.wheels]


def test_equal_wheel_speeds_drive_straight(world):
    world.reset(scenario(robot={**WHEELED, "start": [0.0, 0.5], "start_heading_deg": 45.0}), seed=0)
    drive(world, 0.4, 0.0, 40)
    left, right = wheel_speeds(world)
    assert left == pytest.approx(right, rel=1e-3) and left == pytest.approx(0.4 / 0.05, rel=0.01)
    s = world.state
    along = s.x * math.cos(math.pi / 4) + (s.y - 0.5) * math.sin(math.pi / 4)
    across = -s.x * math.sin(math.pi / 4) + (s.y - 0.5) * math.cos(math.pi / 4)
    assert along == pytest.approx(0.4 * 4.0 - 0.4**2 / 2, abs=0.02)  # ramp at 1 m/s^2, then cruise
    assert abs(across) < 0.005 and abs(s.theta - math.pi / 4) < 0.005
    assert s.v == pytest.approx(0.4, abs=V_TOL_MPS) and abs(s.w) < W_TOL_RADPS


@pytest.mark.parametrize("w", [1.0, -1.0])
def test_opposite_wheel_speeds_turn_in_place_with_the_right_sign(world, w):
    world.reset(scenario(robot=WHEELED), seed=0)
    drive(world, 0.0, w, 15)
    left, right = wheel_speeds(world)
    assert left == pytest.approx(-right, rel=1e-3)
    assert math.copysign(1.0, right) == math.copysign(1.0, w)  # CCW (w > 0): the right wheel runs forward
    s = world.state
    assert s.w == pytest.approx(w, abs=W_TOL_RADPS)
    assert math.copysign(1.0, s.theta) == math.copysign(1.0, w) and abs(s.theta) > 1.0
    assert math.hypot(s.x, s.y) < 0.02  # it turned on the spot


@pytest.mark.parametrize(("v", "w"), [(0.3, 0.5), (0.5, -1.0), (-0.2, 0.3)])
def test_commanded_v_w_is_reached(world, v, w):
    world.reset(scenario(robot=WHEELED), seed=0)
    drive(world, v, w, 20)
    s = world.state
    assert s.v == pytest.approx(v, abs=V_TOL_MPS)
    assert s.w == pytest.approx(w, abs=W_TOL_RADPS)


def test_torque_limit_slows_the_acceleration(world):
    world.reset(scenario(robot={**WHEELED, "max_wheel_torque_nm": 0.02, "max_acc_v_mps2": 10.0}), seed=0)
    drive(world, 0.5, 0.0, 5)
    weak = world.state.v
    world.reset(scenario(robot={**WHEELED, "max_acc_v_mps2": 10.0}), seed=0)
    drive(world, 0.5, 0.0, 5)
    assert world.state.v == pytest.approx(0.5, abs=V_TOL_MPS)
    assert 0.0 < weak < 0.4  # 2 x 0.02 N m / 0.05 m on 5 kg is 0.16 m/s^2


def test_wheeled_body_is_stopped_by_a_wall_and_counts_it(world):
    world.reset(scenario(robot=WHEELED, static=[{"shape": "box", "x": 2.0, "y": 0.0, "size": [0.4, 2.0]}]), seed=0)
    collided = drive(world, 0.5, 0.0, 60)
    assert world.state.x == pytest.approx(1.6, abs=0.005)
    assert world.collided_last and sum(collided) > 0


def test_urdf_is_rewritten_to_the_scenario_dimensions():
    spec = RobotSpec(radius_m=0.25, track_width_m=0.36, wheel_radius_m=0.07, mass_kg=8.0)
    root = ET.fromstring(diffbot_urdf(spec))
    joint = root.find("joint[@name='left_wheel_joint']/origin").get("xyz").split()
    assert float(joint[1]) == pytest.approx(0.18)
    assert float(root.find("link[@name='right_wheel']/collision/geometry/sphere").get("radius")) == 0.07
    assert float(root.find("link[@name='base']/collision/geometry/cylinder").get("radius")) == 0.25
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert sum(masses) == pytest.approx(8.0)


def test_wheeled_robot_of_other_dimensions_follows_the_command(world):
    robot = {**WHEELED, "radius_m": 0.25, "track_width_m": 0.36, "wheel_radius_m": 0.07, "mass_kg": 8.0}
    world.reset(scenario(robot=robot), seed=0)
    drive(world, 0.3, 0.6, 20)
    assert world.state.v == pytest.approx(0.3, abs=V_TOL_MPS)
    assert world.state.w == pytest.approx(0.6, abs=W_TOL_RADPS)
