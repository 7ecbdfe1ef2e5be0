"""The plant's broad phases change no number: the movers tested against everything every substep
give the same positions, headings, bounces and touches, and the clearance of the walls and statics
from a neighbour list equals the one measured against every static (plant/movers.py, plant/referee.py)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bus_schemas.scenario import load
from plant.referee import FixedClearance, fixed_clearance_m
from tests.plant.conftest import scenario

CROWD = {
    "arena": {"bounds": [-2.0, -3.0, 8.0, 3.0]},
    "path": {"vertices": [[0.0, 0.0], [6.0, 0.0]]},
    "random_static": {"count": 6, "min_gap_m": 0.5},
    "random_moving": {"count": 8, "mode": "wander", "min_speed_mps": 0.2, "max_speed_mps": 0.5,
                      "turn_rate_max_degps": 45.0, "min_gap_m": 0.2, "keep_clear_m": 0.8},
    "moving": [{"mode": "waypoints", "radius_m": 0.3, "waypoints": [[1.0, 2.0], [1.0, -2.0], [5.0, 0.0]],
                "times_s": [0.0, 8.0, 20.0]}],
}


@pytest.mark.parametrize("scripted", [False, True])
def test_movers_with_the_broad_phase_move_as_if_tested_against_everything(world, scripted):
    sc = scenario(**(CROWD if scripted else {k: v for k, v in CROWD.items() if k != "moving"}))
    world.reset(sc, seed=3)
    fast = world.field
    full = copy.deepcopy(fast)
    n = len(full.movers)
    full._near = lambda reach, robot_xy, robot_r: (np.arange(n), full.bouncing.copy(), n > 1)  # test everything
    skipped = [0]
    near = fast._near

    def counted(*args):
        rows, static_rows, pairs = near(*args)
        skipped[0] += rows is None and not pairs
        return rows, static_rows, pairs

    fast._near = counted
    rng_fast, rng_full = np.random.default_rng(11), np.random.default_rng(11)
    dt, bounces, touches = sc.sim.control_dt_s, 0, 0
    for k in range(1500):
        robot = (3.0 + 2.5 * np.sin(k / 40.0), 1.5 * np.cos(k / 55.0))  # the robot sweeps through the crowd
        touched = fast.advance(k * dt, dt, rng_fast, robot, 0.2)
        assert touched == full.advance(k * dt, dt, rng_full, robot, 0.2)
        assert [(m.x, m.y, m.heading, m.bounced) for m in fast.movers] == \
            [(m.x, m.y, m.heading, m.bounced) for m in full.movers]
        bounces += sum(m.bounced for m in fast.movers)
        touches += touched
    assert bounces > 50 and touches > 0 and skipped[0] > 0  # it was tested where it matters


@pytest.mark.parametrize("name", ["bench", "trap_u", "trap_wall", "fig4_static"])
def test_fixed_clearance_from_neighbours_is_the_full_measure(world, name):
    sc = load(name)
    world.reset(sc, seed=0)
    statics, bounds, r = world.field.statics, sc.arena.bounds, sc.robot.radius_m
    measure = FixedClearance(r, bounds, statics)
    rng = np.random.default_rng(5)
    xmin, ymin, xmax, ymax = bounds
    x, y = sc.robot.start
    for i in range(3000):
        if i % 500 == 0:  # a jump as well as the walk
            x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        x = min(max(x + rng.normal(0.0, 0.05), xmin), xmax)
        y = min(max(y + rng.normal(0.0, 0.05), ymin), ymax)
        assert measure(x, y) == fixed_clearance_m(x, y, r, bounds, statics)


def test_a_longer_period_measures_the_movers_room_again():
    """The room between two movers is kept from one period to the next; a period of another length
    (``advance`` takes dt_s per call) has another reach, so the room is measured again and two
    movers heading at each other still bounce rather than pass through each other."""
    from plant.movers import Mover, MoverField, Straight
    from plant.obstacles import Shapes

    field = MoverField([Mover(Straight, 0.1, 0.5, 0.0, 0.0, 0.0, 0.0), Mover(Straight, 0.1, 0.5, 0.0, 1.0, 0.0, np.pi)],
                       Shapes.empty(), (-10.0, -10.0, 10.0, 10.0))
    rng = np.random.default_rng(0)
    field.advance(0.0, 0.1, rng, (5.0, 5.0), 0.2)
    field.advance(0.1, 2.0, rng, (5.0, 5.0), 0.2)
    a, b = field.movers
    assert a.bounced and b.bounced
    assert a.x < b.x  # never through each other
