"""FnnFlc and Flc in closed loop on the kinematic model (eq. (1)): convergence, goal, avoidance."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from bus_schemas import Observation
from controller import kinematic
from controller.base import ControllerError, make
from controller.builtin.paper_system import DEFAULT_PARAMS_FILE, Flc, FnnFlc
from controller.parts import tracking_fnn as fnn
from controller.parts.path_geometry import heading_error, signed_distance
from controller.parts.tracking_fnn import FnnParamsError

LINE = kinematic.polyline_path([(0.0, 0.0), (12.0, 0.0)], 0.25)
TASK = kinematic.make_task(LINE, time_limit_s=60.0)

# (d, heading) starts: the four quadrants of (d, theta), and facing away from the path direction.
STARTS = {
    "d+ theta+": (0.8, 0.6),
    "d+ theta-": (0.8, -0.6),
    "d- theta+": (-0.8, 0.6),
    "d- theta-": (-0.8, -0.6),
    "facing away": (0.5, math.pi),
    "facing away, right": (-0.4, -0.8 * math.pi),
}


def _errors_at(traj: kinematic.Trajectory, k: int) -> tuple[float, float]:
    a, b = (0.0, 0.0), (12.0, 0.0)
    p = (traj.x_m[k], traj.y_m[k])
    return signed_distance(a, b, p), heading_error(traj.theta_rad[k], 0.0)


@pytest.mark.parametrize("cls", [FnnFlc, Flc])
@pytest.mark.parametrize("start", sorted(STARTS))
def test_converges_to_the_path_from_every_quadrant(cls, start):
    d0, h0 = STARTS[start]
    traj = kinematic.simulate(cls(), TASK, (0.0, d0, h0))
    assert traj.outcome == "reached"
    # well before the goal (at x = 8 m of 12) the errors are small ...
    k = next(i for i, x in enumerate(traj.x_m) if x >= 8.0)
    d, h = _errors_at(traj, k)
    assert abs(d) < 0.05 and abs(h) < 0.1, (d, h)
    # ... and stay small to the goal
    for i in range(k, len(traj.x_m)):
        d, h = _errors_at(traj, i)
        assert abs(d) < 0.05 and abs(h) < 0.15


@pytest.mark.parametrize("cls", [FnnFlc, Flc])
def test_stops_at_the_goal_and_respects_the_limits(cls):
    ctrl = cls()
    traj = kinematic.simulate(ctrl, TASK, (0.0, 0.3, 0.0), max_steps=1000)
    assert traj.outcome == "reached"
    assert max(traj.cmd_v_mps) <= TASK.max_v_mps + 1e-12 and min(traj.cmd_v_mps) >= 0.0
    assert max(abs(w) for w in traj.cmd_w_radps) <= TASK.max_w_radps + 1e-12
    # one more step at the goal: stop, behaviour "goal"
    obs = Observation("kinematic", 0, 999, 99.9, 12.0, 0.05, 0.0, 0.1, 0.0, (3.0,) * 32, TASK.ray_angles_rad)
    action = ctrl.act(obs)
    assert (action.v_mps, action.w_radps, action.behaviour) == (0.0, 0.0, "goal")


def test_trained_network_tracks_better_than_the_rule_table():
    # the integral of the squared cross-track error over the same starts
    def ise(cls):
        total = 0.0
        for d0, h0 in STARTS.values():
            traj = kinematic.simulate(cls(), TASK, (0.0, d0, h0))
            total += sum(_errors_at(traj, k)[0] ** 2 for k in range(len(traj.x_m))) * TASK.dt_s
        return total

    assert ise(FnnFlc) < 0.9 * ise(Flc)


@pytest.mark.parametrize("cls", [FnnFlc, Flc])
def test_avoids_a_static_obstacle_on_the_path_and_rejoins(cls):
    obstacle = kinematic.Circle(5.0, 0.05, 0.35)
    traj = kinematic.simulate(cls(), TASK, (0.0, 0.0, 0.0), (obstacle,))
    assert traj.outcome == "reached" and traj.collisions == 0
    assert "avoid" in traj.behaviour
    assert min(traj.clearance_m) > 0.05
    end = max(i for i, b in enumerate(traj.behaviour) if b == "avoid")
    assert any(abs(_errors_at(traj, k)[0]) < 0.05 for k in range(end, len(traj.x_m)))


def test_registry_names_and_options():
    assert isinstance(make("fnn_flc").inner, FnnFlc)
    assert isinstance(make("flc").inner, Flc)
    params = make("fnn_flc", {"on_front_m": 0.4, "off_front_m": 0.9}).params()
    assert params["arbiter"]["on_front_m"] == 0.4 and params["params_file"] == DEFAULT_PARAMS_FILE.name
    # the file by name and digest, never by where it is installed
    assert params["params_sha256"] == hashlib.sha256(DEFAULT_PARAMS_FILE.read_bytes()).hexdigest()
    assert str(DEFAULT_PARAMS_FILE.parent) not in json.dumps(params)
    assert json.loads(json.dumps(params)) == params
    assert make("flc").params()["network"]["w_scale_radps"] is None
    with pytest.raises(ControllerError, match="unknown option"):
        make("flc", {"no_such_gain": 1})
    with pytest.raises(ControllerError, match="hysteresis"):
        make("flc", {"on_front_m": 0.9, "off_front_m": 0.5})


def test_params_file_option(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "fnn-sugeno-path-tracking", "version": 2}')
    with pytest.raises(FnnParamsError, match="version 2"):
        make("fnn_flc", {"params_file": str(bad)})
    # the rule table written to a file (12 significant digits) behaves like Flc
    table = tmp_path / "table.json"
    fnn.save(fnn.initial_params(), table)
    a = kinematic.simulate(FnnFlc(params_file=str(table)), TASK, (0.0, 0.5, 0.3))
    b = kinematic.simulate(Flc(), TASK, (0.0, 0.5, 0.3))
    assert len(a.x_m) == len(b.x_m)
    np.testing.assert_allclose(a.x_m, b.x_m, atol=1e-6)
    np.testing.assert_allclose(a.y_m, b.y_m, atol=1e-6)


def test_the_crowd_additions_save_the_robot_from_a_mover_coming_at_its_side():
    """A mover drops onto the path from the left, timed to hit the robot's side: the paper's system
    (preset "paper") is hit, the default with the crowd additions is not (kinematic model)."""
    task = kinematic.make_task(kinematic.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25), time_limit_s=40.0)
    mover = (kinematic.Circle(2.5, 2.4, 0.3, 0.0, -0.45),)
    start = (0.0, 0.0, 0.0)
    paper = kinematic.simulate(make("fnn_flc", {"preset": "paper"}), task, start, mover, stop_on_collision=True)
    crowd = kinematic.simulate(make("fnn_flc"), task, start, mover, stop_on_collision=True)
    assert paper.outcome == "collision"
    assert crowd.outcome == "reached" and crowd.clearance_m.min() > 0.05
