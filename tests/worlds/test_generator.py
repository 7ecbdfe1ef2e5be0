"""The world generator: deterministic, valid, solvable worlds, their header, and the measures on
worlds whose answers can be worked out by hand."""

from __future__ import annotations

import math

import pytest

import worlds
from bus_schemas.scenario import Scenario, load
from worlds.grid import make_grid, shortest_route
from worlds.layout import Layout

DIFFICULTIES = (0.0, 0.5, 1.0)
SEEDS = (0, 1)
RHO = 0.2 + 0.025  # the default robot's radius plus half of the 5 cm margin


@pytest.fixture(scope="module")
def generated():
    """Every family at three difficulties and two seeds, generated once for the module."""
    return {(f, d, s): worlds.generate(f, d, s) for f in worlds.FAMILIES for d in DIFFICULTIES for s in SEEDS}


def test_the_same_arguments_give_the_same_bytes_and_other_seeds_other_worlds(generated):
    for family in worlds.FAMILIES:
        again = worlds.generate(family, 1.0, 1)
        assert again.toml == generated[family, 1.0, 1].toml
        assert generated[family, 1.0, 0].toml != again.toml
        assert generated[family, 0.0, 1].toml != again.toml


@pytest.mark.parametrize("family", list(worlds.FAMILIES))
def test_every_world_loads_through_the_scenario_validation_and_has_a_free_route(generated, tmp_path, family):
    for d in DIFFICULTIES:
        for s in SEEDS:
            world = generated[family, d, s]
            path = worlds.write(world, tmp_path)
            assert path.name == f"{family}_d{d:.2f}_s{s:04d}.toml"
            loaded = load(str(path))  # what cosim run does with the file
            assert loaded == world.scenario
            assert shortest_route(loaded) is not None, world.name
            m = world.measures
            assert m.route_length_m >= math.dist(loaded.robot.start, loaded.path.vertices[-1]) - 1e-9
            assert m.tortuosity >= 1.0 - 1e-9 and m.clearance_min_m > -0.005
            assert loaded.sim.time_limit_s >= 2.5 * m.route_length_m / loaded.robot.max_v_mps


def test_difficulty_makes_the_worlds_harder(generated):
    """Per family, the mean over seeds of a measure that the difficulty is meant to move."""
    def mean(family, d, name):
        return sum(getattr(generated[family, d, s].measures, name) for s in SEEDS) / len(SEEDS)

    assert mean("passage", 1.0, "tortuosity") > mean("passage", 0.0, "tortuosity") + 0.2
    assert mean("corridor", 1.0, "characteristic_dimension_m") < mean("corridor", 0.0, "characteristic_dimension_m")
    assert mean("clutter", 1.0, "closest_obstacle_m") < mean("clutter", 0.0, "closest_obstacle_m")
    assert len(generated["crossing", 1.0, 0].scenario.moving) == 3 > len(generated["crossing", 0.0, 0].scenario.moving)
    assert len(generated["crowd", 1.0, 0].scenario.moving) > len(generated["crowd", 0.0, 0].scenario.moving)
    assert generated["trap", 0.0, 0].params["kind"] == "L" and generated["trap", 1.0, 0].params["kind"] == "canyon"
    doors = generated["doorway", 1.0, 0]
    assert doors.params["pacers"] >= 1 and all(m.mode == "waypoints" for m in doors.scenario.moving)


def test_the_header_reads_back(generated, tmp_path):
    world = generated["passage", 0.5, 1]
    fields = worlds.read_header(worlds.write(world, tmp_path))
    head = (fields["family"], fields["difficulty"], fields["seed"], fields["attempt"])
    assert head == ("passage", 0.5, 1, world.attempt)
    for name, value in world.measures.as_dict().items():
        assert fields[name] == pytest.approx(value, abs=1e-4)
    assert fields["param_chicane"] == world.params["chicane"]
    assert set(worlds.HEADER_FIELDS) <= set(fields)


def test_a_file_without_the_header_is_refused(tmp_path):
    plain = tmp_path / "plain.toml"
    plain.write_text('name = "x"\n')
    with pytest.raises(worlds.WorldError, match="no world header"):
        worlds.read_header(plain)
    with pytest.raises(worlds.WorldError, match="cannot read"):
        worlds.read_header(tmp_path / "missing.toml")


@pytest.mark.parametrize("args", [("nope", 0.5, 0), ("passage", 1.5, 0), ("passage", 0.5, -1), ("passage", "0.5", 0)])
def test_bad_arguments_are_refused(args):
    with pytest.raises(worlds.WorldError):
        worlds.generate(*args)


# ---- solvability and measures on hand-built worlds --------------------------------------------------


def _scenario(statics=(), half_h=1.01, moving=()) -> Scenario:
    return Scenario.from_dict({
        "path": {"vertices": [[0.0, 0.0], [8.0, 0.0]]},
        "arena": {"bounds": [-1.01, -half_h, 9.01, half_h]},
        "static": list(statics), "moving": list(moving),
    })


def _wall_with_gap(gap_m: float, centre_y: float = 0.0, half_h: float = 2.01) -> list[dict]:
    """A 0.2 m wall at x = 4 from arena wall to arena wall, but for a gap of gap_m centred on centre_y."""
    lo, hi = centre_y - gap_m / 2.0, centre_y + gap_m / 2.0
    return [{"shape": "box", "x": 4.0, "y": (lo - half_h) / 2.0, "size": [0.2, lo + half_h]},
            {"shape": "box", "x": 4.0, "y": (hi + half_h) / 2.0, "size": [0.2, half_h - hi]}]


def test_a_blocked_world_has_no_route_and_a_gap_must_be_the_diameter_plus_5_cm():
    assert shortest_route(_scenario([{"shape": "box", "x": 4.0, "y": 0.0, "size": [0.2, 2.2]}])) is None
    assert shortest_route(_scenario(_wall_with_gap(0.44), half_h=2.01)) is None  # < 0.4 m + 5 cm
    assert shortest_route(_scenario(_wall_with_gap(0.52), half_h=2.01)) is not None  # 1.3 diameters
    # a mover standing in the gap at t = 0 closes it
    mover = {"mode": "straight", "x": 4.0, "y": 0.0, "radius_m": 0.2, "speed_mps": 0.0}
    assert shortest_route(_scenario(_wall_with_gap(0.8), half_h=2.01, moving=[mover])) is None
    assert worlds.measure_scenario(_scenario([{"shape": "box", "x": 4.0, "y": 0.0, "size": [0.2, 2.2]}])) is None


def test_a_world_that_has_no_route_is_drawn_again(monkeypatch):
    draws = []

    def blocked_first(draw) -> Layout:
        draws.append(draw.rng.random())
        wall = [{"shape": "box", "x": 6.0, "y": 0.0, "size": [0.2, 9.0], "yaw_deg": 0.0}] if len(draws) == 1 else []
        return Layout("test", [(0.0, 0.0), (12.0, 0.0)], (-2.0, -4.0, 14.0, 4.0), wall)

    monkeypatch.setitem(worlds.FAMILIES, "passage", blocked_first)
    world = worlds.generate("passage", 0.5, 3)
    assert world.attempt == 1 and not world.scenario.static
    assert draws[0] != draws[1]  # each attempt draws from its own generator
    assert "# attempt = 1" in world.toml


def test_the_measures_of_an_empty_corridor_of_an_arena():
    """A 10.02 x 2.02 m arena, the path along its middle: the C-space is |y| <= 1.01 - rho."""
    m = worlds.measure_scenario(_scenario())
    free = 1.01 - RHO
    assert m.route_length_m == pytest.approx(8.0) and m.tortuosity == pytest.approx(1.0)
    assert m.closest_obstacle_m == pytest.approx(free) and m.clearance_min_m == pytest.approx(free)
    assert m.characteristic_dimension_m == pytest.approx(2 * free, abs=0.05)  # across the arena, in whole cells
    # along x the rays see 10.02 - 2 rho in all, across 2 free, on each diagonal 2 free sqrt(2)
    expected = ((10.02 - 2 * RHO) + 2 * free + 4 * math.sqrt(2) * free) / 8
    assert m.visibility_m == pytest.approx(expected, abs=0.08)
    # 1 m rays reach past |y| = free only within 38 degrees of the y axis: two blocked arcs, 4 changes;
    # within 1 m of an end's C-space (x < 0.215 or x > 7.785, 5 % of the route) a third arc, 6
    assert 4.0 <= m.dispersion <= 4.0 + 2 * 0.06


def test_the_measures_of_a_wall_with_a_gap():
    straight = worlds.measure_scenario(_scenario(_wall_with_gap(0.8), half_h=2.01))
    assert straight.route_length_m == pytest.approx(8.0, abs=0.01)
    assert straight.clearance_min_m == pytest.approx(0.4 - RHO, abs=0.005)  # the middle of the gap
    # a gap from y = 0.6 to 1.4: round the inflated corner (3.9, 0.6) and (4.1, 0.6), 2 tangents, 2 arcs
    offset = worlds.measure_scenario(_scenario(_wall_with_gap(0.8, centre_y=1.0), half_h=2.01))
    c = math.hypot(3.9, 0.6)
    turn = math.atan2(0.6, 3.9) + math.asin(RHO / c)
    exact = 2 * math.sqrt(c * c - RHO * RHO) + 2 * RHO * turn + 0.2
    assert offset.route_length_m == pytest.approx(exact, abs=0.05)
    assert offset.tortuosity == pytest.approx(exact / 8.0, abs=0.01)
    assert offset.clearance_min_m == pytest.approx(0.0, abs=0.005)  # the shortest route grazes the corners


def test_the_route_keeps_its_clearance_exactly():
    sc = _scenario(_wall_with_gap(0.6, centre_y=0.7), half_h=2.01)
    grid = make_grid(sc)
    route = shortest_route(sc, grid)
    from worlds.grid import clearance_at
    from worlds.measures import route_points

    pts = route_points(route)
    assert (clearance_at(sc, pts[:, 0], pts[:, 1]) >= grid.inflate_m - 0.003).all()


def test_the_generator_imports_no_plant_controller_or_orchestrator():
    import subprocess
    import sys

    code = ("import sys, worlds; worlds.generate('crowd', 0.5, 0); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'plant', 'controller', 'orchestrator', "
            "'matplotlib', 'pybullet', 'zenoh'}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
