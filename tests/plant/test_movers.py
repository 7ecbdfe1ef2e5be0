"""Moving obstacles (plant/movers.py): the section VI bounds over long runs, bouncing, scripts, Fig. 6
timing, and the referee seeing them (clearance, a mover driving into a standing robot)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.scenario import load
from plant.bullet import import_pybullet
from plant.world import World
from tests.plant.conftest import drive, scenario

STEPS = 2000


def crowded(mode: str) -> dict:
    return {
        "arena": {"bounds": [-2.0, -3.0, 8.0, 3.0]},
        "path": {"vertices": [[0.0, 0.0], [6.0, 0.0]]},
        "random_static": {"count": 4, "min_gap_m": 0.8},
        "random_moving": {"count": 8, "mode": mode, "min_speed_mps": 0.2, "max_speed_mps": 0.5,
                          "turn_rate_max_degps": 45.0, "min_gap_m": 0.2, "keep_clear_m": 0.8},
    }


@pytest.mark.parametrize("mode", ["wander", "straight"])
def test_movers_keep_their_speed_and_turn_rate_bounds_and_stay_in_the_arena(world, mode):
    sc = scenario(**crowded(mode))
    world.reset(sc, seed=7)
    field, dt = world.field, sc.sim.control_dt_s
    v_max = sc.moving_limits.speed_frac_max * sc.robot.max_v_mps
    turn_max = math.radians(sc.random_moving.turn_rate_max_degps) if mode == "wander" else 0.0
    speeds = np.array([m.speed_mps for m in field.movers])
    assert (speeds <= v_max).all() and (speeds >= 0.2).all()
    prev = field.positions()
    headings = np.array([m.heading for m in field.movers])
    bounces = turns = 0
    for k in range(STEPS):
        world.apply(0.3 * math.sin(k / 50.0), 0.8 * math.cos(k / 30.0), k * dt)  # the robot moves about too
        pos = field.positions()
        step = np.hypot(*(pos - prev).T)
        assert (step <= speeds * dt + 1e-12).all()
        new = np.array([m.heading for m in field.movers])
        change = np.abs(np.angle(np.exp(1j * (new - headings))))
        bounced = np.array([m.bounced for m in field.movers])
        assert (change[~bounced] <= turn_max * dt + 1e-9).all(), f"step {k}"
        bounces += int(bounced.sum())
        turns += int((change[~bounced] > 1e-6).sum())
        xmin, ymin, xmax, ymax = sc.arena.bounds
        assert (pos - field.radii[:, None] >= np.array([xmin, ymin]) - 1e-9).all()
        assert (pos + field.radii[:, None] <= np.array([xmax, ymax]) + 1e-9).all()
        assert (field.statics.gaps(pos, field.radii) >= -1e-9).all()
        centre = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(centre, np.inf)
        assert (centre - field.radii[:, None] - field.radii[None, :] >= -1e-9).all()
        prev, headings = pos, new
    assert bounces > 20  # they did meet walls, obstacles and each other
    assert (turns > STEPS) == (mode == "wander")


def test_a_faster_mover_is_rejected_unless_the_scenario_opts_out():
    from bus_schemas.scenario import ScenarioError

    fast = {"moving": [{"mode": "straight", "x": 5.0, "y": 2.0, "speed_mps": 0.6}]}
    with pytest.raises(ScenarioError, match="moving_limits.allow_exceeding"):
        scenario(**fast)
    sc = scenario(**fast, moving_limits={"allow_exceeding": True})
    assert sc.moving[0].speed_mps == 0.6


def test_a_mover_bounces_off_a_wall_by_mirroring_its_heading(world):
    sc = scenario(moving=[{"mode": "straight", "x": 5.0, "y": 3.0, "heading_deg": 45.0, "speed_mps": 0.5,
                           "radius_m": 0.3}], arena={"bounds": [-2.0, -5.0, 12.0, 5.0]})
    world.reset(sc, seed=0)
    m = world.field.movers[0]
    for k in range(80):
        drive(world, 0.0, 0.0, 1, k0=k)
        if m.bounced:
            break
    assert m.bounced and m.heading == pytest.approx(math.radians(-45.0))
    assert 5.0 - 0.3 - 0.025 <= m.y <= 5.0 - 0.3


def test_scripted_mover_follows_its_waypoints_in_time(world):
    pts, times = [[6.0, 2.0], [6.0, -2.0], [8.0, -2.0]], [1.0, 11.0, 15.0]
    world.reset(scenario(moving=[{"mode": "waypoints", "waypoints": pts, "times_s": times}]), seed=0)
    want = lambda t: (np.interp(t, times, [p[0] for p in pts]), np.interp(t, times, [p[1] for p in pts]))  # noqa: E731
    for k in range(1, 200):
        drive(world, 0.0, 0.0, 1, k0=k - 1)
        assert world.movers()[0] == pytest.approx(want(k * 0.1), abs=1e-12)


def test_fig6_mover_blocks_a_robot_driving_the_path_blind(world):
    sc = load("fig6_crossing").with_overrides(sim={"end_on_collision": False})
    world.reset(sc, seed=0)
    assert world.movers()[0] == pytest.approx((5.0, -2.5))
    hits = []
    for k in range(1, 160):
        if drive(world, 0.5, 0.0, 1, k0=k - 1)[0]:  # full speed along the path, ignoring the ranges
            hits.append(k)
    assert hits, "the crossing obstacle missed a robot driving the path at full speed"
    assert 85 <= hits[0] <= 105  # about t = 10 s, at x = 5 m
    world.reset(sc, seed=0)
    assert not any(drive(world, 0.0, 0.0, 160))  # a robot that waits is never touched


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
def test_a_mover_driving_into_a_standing_robot_is_a_collision(world, dynamics):
    sc = scenario(robot={"dynamics": dynamics},
                  moving=[{"mode": "straight", "x": 2.0, "y": 0.0, "heading_deg": 180.0, "speed_mps": 0.3}])
    world.reset(sc, seed=0)
    first = None
    for k in range(1, 80):
        if drive(world, 0.0, 0.0, 1, k0=k - 1)[0] and first is None:
            first = k
    # 2.0 m start, 0.5 m of radii: it reaches the robot after (2.0 - 0.5) / 0.3 = 5 s, then bounces
    assert first is not None and 48 <= first <= 51
    assert world.movers()[0][0] > 1.0 and world.field.movers[0].heading == pytest.approx(0.0, abs=1e-3)


def test_min_clearance_includes_moving_obstacles_and_matches_pybullet(world):
    sc = scenario(moving=[{"mode": "straight", "x": 1.5, "y": 0.7, "speed_mps": 0.0, "radius_m": 0.25}],
                  static=[{"shape": "box", "x": 4.0, "y": 0.0, "size": [0.4, 0.4], "yaw_deg": 30.0}])
    world.reset(sc, seed=0)
    expected = math.hypot(1.5, 0.7) - 0.25 - 0.2
    assert world.min_clearance() == pytest.approx(expected, abs=1e-9)
    p, robot = import_pybullet(), world.body.id
    blocking = [*world.arena.walls, *(o.id for o in world.obstacles)]
    for k in range(30):  # drive along, past the mover towards the box: compare with pybullet's distances
        drive(world, 0.5, 0.3, 1, k0=k)
        bullet = min(cp[8] for body in blocking
                     for cp in p.getClosestPoints(robot, body, 20.0, physicsClientId=world.client))
        assert world.min_clearance() == pytest.approx(bullet, abs=1e-5)  # GJK is good to about 1e-6


def test_movers_are_listed_after_the_static_obstacles_in_world_order():
    with World() as w:
        w.reset(load("random_dynamic"), seed=3)
        kinds = [o.moving for o in w.obstacles]
        assert kinds == sorted(kinds) and sum(kinds) == 3 == len(w.movers())
        assert [(o.x, o.y) for o in w.obstacles if o.moving] == w.movers()
        assert all(o.as_map()["moving"] for o in w.obstacles[-3:])
