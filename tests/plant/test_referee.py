"""The referee (plant/referee.py): outcome rules in their order, and the clearance it measures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.scenario import SimSpec
from plant.obstacles import Shapes
from plant.referee import CLEARANCE_CAP_M, collision_kind, goal_distance_m, judge, min_clearance_m

SIM = SimSpec(time_limit_s=12.0, goal_radius_m=0.25, end_on_collision=True)
NO_MOVERS = (np.zeros((0, 2)), np.zeros(0))


def test_outcomes_in_their_order():
    assert judge(3, 0.3, False, 5.0, SIM) == (None, "")
    assert judge(3, 0.3, True, 0.1, SIM) == ("collision", "robot touched an obstacle before step 3 (t = 0.30 s)")
    assert judge(3, 0.3, False, 0.25, SIM) == ("reached", "within 0.25 m of the last path point at step 3")
    assert judge(120, 12.0, False, 0.1, SIM)[0] == "reached"  # reaching wins over the time limit
    assert judge(120, 12.0, False, 1.0, SIM) == ("timeout", "time limit of 12.0 s reached at step 120")
    assert judge(120, 120 * 0.1, False, 1.0, SIM)[0] == "timeout"  # k * dt just below the limit still counts
    assert judge(119, 11.9, False, 1.0, SIM) == (None, "")


def test_a_collision_goes_on_when_the_scenario_says_so():
    sim = SimSpec(end_on_collision=False, goal_radius_m=0.25)
    assert judge(0, 0.0, True, 5.0, sim) == (None, "")
    assert judge(4, 0.4, True, 0.2, sim)[0] == "reached"


def test_clearance_to_walls_statics_and_movers():
    bounds = (-2.0, -5.0, 12.0, 5.0)
    assert min_clearance_m(5.0, 0.0, 0.2, bounds, Shapes.empty(), *NO_MOVERS) == 4.8  # the walls at y = +-5
    assert min_clearance_m(0.0, 0.0, 0.2, (-50.0, -50.0, 50.0, 50.0), Shapes.empty(), *NO_MOVERS) == CLEARANCE_CAP_M
    box = Shapes.empty().add("box", 2.0, 0.0, 0.0, (0.4, 2.0))
    assert min_clearance_m(1.0, 0.0, 0.2, bounds, box, *NO_MOVERS) == pytest.approx(0.6)
    movers = (np.array([[1.0, 0.7]]), np.array([0.25]))
    assert min_clearance_m(0.0, 0.0, 0.2, bounds, box, *movers) == pytest.approx(math.hypot(1.0, 0.7) - 0.45)
    assert min_clearance_m(1.0, 0.5, 0.2, bounds, box, *movers) == pytest.approx(0.2 - 0.45)  # overlapping


def test_goal_distance():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    assert goal_distance_m(0.0, 0.0, path) == 5.0


BOUNDS = (-2.0, -5.0, 12.0, 5.0)
MOVER_AHEAD = (np.array([[0.5, 0.0]]), np.array([0.3]))  # overlapping a robot of radius 0.2 at the origin


def test_a_wall_or_static_is_always_driven_into():
    box = Shapes.empty().add("box", 0.4, 0.0, 0.0, (0.2, 1.0))
    assert collision_kind(0.0, 0.0, 0.0, 0.0, 0.2, BOUNDS, box, *NO_MOVERS) == "static"
    assert collision_kind(-1.85, 0.0, math.pi, 0.3, 0.2, BOUNDS, Shapes.empty(), *NO_MOVERS) == "static"
    # a mover farther than the box it touches does not change the kind
    movers = (np.array([[-1.0, 0.0]]), np.array([0.3]))
    assert collision_kind(0.0, 0.0, 0.0, 0.0, 0.2, BOUNDS, box, *movers) == "static"


@pytest.mark.parametrize(("theta", "v", "kind"), [
    (0.0, 0.3, "into_mover"),  # driving at it
    (0.0, 0.0, "by_mover"),  # stopped
    (math.pi, 0.3, "by_mover"),  # driving away
    (0.0, -0.3, "by_mover"),  # backing away
    (math.pi / 2, 0.4, "by_mover"),  # passing it sideways: no component towards it
    (math.pi / 4, 0.3, "into_mover"),  # at an angle towards it
    (0.0, 0.01, "by_mover"),  # creeping, below the tolerance
])
def test_a_mover_collision_says_who_moved_into_whom(theta, v, kind):
    assert collision_kind(0.0, 0.0, theta, v, 0.2, BOUNDS, Shapes.empty(), *MOVER_AHEAD) == kind
