"""Scenario files: every validation error names the source, the key and what is wrong."""

from __future__ import annotations

import copy

import pytest

from bus_schemas.scenario import Scenario, ScenarioError, builtin_names, builtin_text, describe, load

BASE = {
    "path": {"vertices": [[0.0, 0.0], [10.0, 0.0]]},
    "robot": {"start": [0.0, 0.0]},
}
MOVER = {"mode": "straight", "x": 5.0, "y": 2.0, "speed_mps": 0.3}


def _set(data: dict, dotted: str, value) -> None:
    *head, last = dotted.split(".")
    for part in head:
        data = data.setdefault(part, {})
    data[last] = value


# (key to set, value, key named in the error, words of the message)
CASES = [
    ("colour", "red", "colour", "is not known here; known keys:"),
    ("robot.speed", 1.0, "robot.speed", "is not known here"),
    ("robot", 3, "robot", "must be a table"),
    ("robot.max_v_mps", "fast", "robot.max_v_mps", "must be a number, got str"),
    ("robot.max_v_mps", float("inf"), "robot.max_v_mps", "must be finite"),
    ("sensor.rays", True, "sensor.rays", "must be an integer"),
    ("sensor.rays", 3.5, "sensor.rays", "must be an integer, got 3.5"),
    ("robot.radius_m", 0.0, "robot.radius_m", "must be > 0"),
    ("sensor.noise_std_m", -0.1, "sensor.noise_std_m", "must be >= 0"),
    ("robot.dynamics", "legs", "robot.dynamics", "must be one of kinematic, wheeled"),
    ("robot.start", [0.0, 0.0, 0.0], "robot.start", "must be [x_m, y_m]"),
    ("robot.start", "origin", "robot.start", "must be an array"),
    ("robot.start", [20.0, 0.0], "robot.start", "lies outside arena.bounds"),
    ("robot.track_width_m", 0.4, "robot.track_width_m", "puts the wheels outside the body"),
    ("robot.wheel_radius_m", 0.005, "robot.wheel_radius_m", "must be in [0.01, 0.15] m"),
    ("robot.mass_kg", 0.3, "robot.mass_kg", "must be >= 0.5 kg"),
    ("robot.odometry_noise_std_rad", -1.0, "robot.odometry_noise_std_rad", "must be >= 0"),
    ("robot.max_wheel_torque_nm", 0.0, "robot.max_wheel_torque_nm", "must be > 0"),
    ("path.vertices", [[0.0, 0.0]], "path.vertices", "needs at least 2 points"),
    ("path.vertices", [[0.0, 0.0], [0.0, 0.0]], "path.vertices[1]", "repeats the previous vertex"),
    ("path.vertices", [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "path.vertices[0]", "must be an array of 2 numbers"),
    ("path.vertices", [[0.0, 0.0], [30.0, 0.0]], "path.vertices[1]", "lies outside arena.bounds"),
    ("path.spacing_m", -1.0, "path.spacing_m", "must be > 0"),
    ("sensor.fov_deg", 400.0, "sensor.fov_deg", "must be <= 360"),
    ("sensor.dropout", 1.5, "sensor.dropout", "is a probability, must be <= 1"),
    ("sensor.rays", 5000, "sensor.rays", "must be <= 4096"),
    ("sensor.height_m", 0.6, "sensor.height_m", "must be below the obstacles' height 0.5 m"),
    ("sensor.height_m", 0.0, "sensor.height_m", "must be > 0"),
    ("sensor.mount_x_m", 0.25, "sensor.mount_x_m", "puts the sensor outside the body"),
    ("sensor.max_range_m", 0.2, "sensor.max_range_m", "must reach beyond the body"),
    ("arena.bounds", [0.0, 0.0, -1.0, 5.0], "arena.bounds", "must be [xmin, ymin, xmax, ymax]"),
    ("arena.wall_height_m", 0.05, "sensor.height_m", "must be below arena.wall_height_m"),
    ("sim.physics_hz", 245.0, "sim.control_dt_s", "must be a whole number of substeps, got 24.5"),
    ("sim.end_on_collision", "yes", "sim.end_on_collision", "must be true or false"),
    ("static", {"shape": "box"}, "static", "must be an array of tables ([[static]] in TOML)"),
    ("static", [{"shape": "cone"}], "static[0].shape", "must be one of box, cylinder"),
    ("static", [{"shape": "box", "size": [1.0]}], "static[0].size", "of a box must be [size_x_m, size_y_m]"),
    ("static", [{"shape": "cylinder", "size": [-1.0]}], "static[0].size", "of a cylinder must be [radius_m]"),
    ("random_static.count", -1, "random_static.count", "must be >= 0"),
    ("random_static.max_size_m", 0.1, "random_static.max_size_m", "must be >= min_size_m"),
    ("random_static.min_gap_m", -0.5, "random_static.min_gap_m", "must be >= 0"),
    ("moving", [3], "moving[0]", "must be a table"),
    ("moving", [{**MOVER, "mode": "teleport"}], "moving[0].mode",
     "must be one of straight, wander, waypoints, cross_path"),
    ("moving", [{**MOVER, "speed_mps": 0.8}], "moving[0].speed_mps",
     "asks for 0.8 m/s, above moving_limits.speed_frac_max (1) x robot.max_v_mps (0.5) = 0.5 m/s"),
    ("moving", [{**MOVER, "speed_mps": -0.1}], "moving[0].speed_mps", "must be >= 0"),
    ("moving", [{**MOVER, "mode": "wander", "turn_rate_max_degps": 120.0}], "moving[0].turn_rate_max_degps",
     "asks for 120 deg/s, above moving_limits.turn_rate_max_degps (90)"),
    ("moving", [{**MOVER, "x": 11.9}], "moving[0].x", "not wholly inside arena.bounds"),
    ("moving", [{**MOVER, "x": 0.3, "y": 0.0}], "moving[0]", "starts on the robot"),
    ("moving", [{**MOVER, "radius_m": 0.0}], "moving[0].radius_m", "must be > 0"),
    ("moving", [MOVER, {**MOVER, "x": 5.5}], "moving[1]", "starts on moving[0]"),
    ("moving", [{**MOVER, "waypoints": [[1.0, 1.0]]}], "moving[0].waypoints", "is only used with mode = \"waypoints\""),
    ("moving", [{"mode": "waypoints"}], "moving[0].waypoints", "needs at least 1 point in mode 'waypoints'"),
    ("moving", [{"mode": "waypoints", "waypoints": [[5.0, 2.0], [6.0, 2.0]], "times_s": [0.0]}],
     "moving[0].times_s", "must give one time per waypoint (2), got 1"),
    ("moving", [{"mode": "waypoints", "waypoints": [[5.0, 2.0], [6.0, 2.0]], "times_s": [2.0, 2.0]}],
     "moving[0].times_s[1]", "must be greater than the time before it"),
    ("moving", [{"mode": "waypoints", "waypoints": [[5.0, 2.0]], "times_s": [-1.0]}],
     "moving[0].times_s[0]", "must be >= 0"),
    ("moving", [{"mode": "waypoints", "waypoints": [[5.0, 2.0], [6.0, 2.0]], "times_s": [0.0, 1.0]}],
     "moving[0].times_s[1]", "asks for 1 m/s, above moving_limits.speed_frac_max"),
    ("moving", [{"mode": "waypoints", "waypoints": [[5.0, 2.0], [5.0, 4.9]], "times_s": [0.0, 10.0]}],
     "moving[0].waypoints[1]", "not wholly inside arena.bounds"),
    ("moving", [{"mode": "cross_path", "cross_at_m": 12.0}], "moving[0].cross_at_m",
     "must be <= the path's length 10 m"),
    ("moving", [{"mode": "cross_path", "cross_at_m": 9.0, "speed_mps": 0.5}], "moving[0].lead_m",
     "puts the obstacle (radius 0.3 m) at (9, -8), not wholly inside arena.bounds"),
    ("moving", [{"mode": "cross_path", "side": "above"}], "moving[0].side", "must be one of left, right"),
    ("random_moving.mode", "waypoints", "random_moving.mode", "must be one of straight, wander, got 'waypoints'"),
    ("random_moving", {"count": 1, "max_speed_mps": 0.7}, "random_moving.max_speed_mps", "asks for 0.7 m/s, above"),
    ("random_moving", {"count": 1, "turn_rate_max_degps": 100.0}, "random_moving.turn_rate_max_degps",
     "asks for 100 deg/s"),
    ("random_moving.max_radius_m", 0.1, "random_moving.max_radius_m", "must be >= min_radius_m"),
    ("random_moving.min_speed_mps", 0.35, "random_moving.max_speed_mps", "must be >= min_speed_mps"),
    ("moving_limits.speed_frac_max", 0.0, "moving_limits.speed_frac_max", "must be > 0"),
    ("moving_limits.allow_exceeding", 1, "moving_limits.allow_exceeding", "must be true or false"),
]


@pytest.mark.parametrize(("key", "value", "named", "words"), CASES, ids=[f"{c[0]}:{c[3][:30]}" for c in CASES])
def test_validation_error_names_source_key_and_problem(key, value, named, words):
    data = copy.deepcopy(BASE)
    _set(data, key, value)
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, source="case.toml")
    assert str(info.value).startswith(f"case.toml: key '{named}' ")
    assert words in str(info.value)


def test_speed_frac_max_tightens_the_bound():
    data = copy.deepcopy(BASE)
    data["moving"] = [MOVER]  # 0.3 m/s
    data["moving_limits"] = {"speed_frac_max": 0.5}
    with pytest.raises(ScenarioError, match=r"key 'moving\[0\].speed_mps' asks for 0.3 m/s.*= 0.25 m/s"):
        Scenario.from_dict(data, source="case.toml")


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nradius_m = 1")
    with pytest.raises(ScenarioError, match=rf"^{bad}: not valid TOML"):
        load(str(bad))
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[robot]\nradius_m = -1\n")
    with pytest.raises(ScenarioError, match=rf"^{wrong}: key 'robot.radius_m' must be > 0"):
        load(str(wrong))
    with pytest.raises(ScenarioError, match="does not exist"):
        load(str(tmp_path / "missing.toml"))
    with pytest.raises(ScenarioError, match="unknown scenario 'nowhere': use one of"):
        load("nowhere")


def test_builtin_names_and_descriptions():
    names = builtin_names()
    assert {"straight", "fig4_static", "fig6_crossing", "random_dynamic", "polyline"} <= set(names)
    assert {"crowd", "head_on", "overtake", "crossing_pair"} <= set(names)  # the stress scenarios
    for name in names:
        text = describe(name)
        assert text and "\n" not in text


def test_the_stress_scenarios_are_at_least_as_hard_as_asked():
    crowd = load("crowd")
    rs, rm = crowd.random_static, crowd.random_moving
    assert crowd.arena.bounds == (-2.0, -5.0, 14.0, 5.0) and crowd.path.vertices == ((0.0, 0.0), (12.0, 0.0))
    assert rs.count >= 10 and (rs.min_size_m, rs.max_size_m) == (0.2, 0.4) and rs.min_gap_m <= 0.8
    assert rm.count >= 8 and (rm.min_radius_m, rm.max_radius_m) == (0.2, 0.3) and rm.keep_clear_m == 1.5
    assert rm.max_speed_mps >= crowd.robot.max_v_mps and rm.turn_rate_max_degps >= 30.0
    assert crowd.sensor.noise_std_m >= 0.01 and crowd.sensor.dropout >= 0.02
    v_max = load("head_on").robot.max_v_mps
    assert load("head_on").moving[0].speed_mps >= 0.9 * v_max
    overtake = load("overtake")
    assert overtake.moving[0].speed_mps >= v_max and overtake.moving[0].x < overtake.robot.start[0] and overtake.static
    pair = load("crossing_pair").moving
    assert {m.side for m in pair} == {"left", "right"} and min(m.speed_mps for m in pair) >= 0.8 * v_max


@pytest.mark.parametrize("name", builtin_names())
def test_builtins_round_trip_through_a_plain_map(name):
    sc = load(name)
    assert sc.name == name
    assert Scenario.from_dict(sc.to_dict(), source="reset") == sc


def test_a_file_copied_from_a_builtin_can_switch_to_wheeled(tmp_path):

    text = builtin_text("fig4_static")
    path = tmp_path / "mine.toml"
    path.write_text(text.replace("[robot]\n", '[robot]\ndynamics = "wheeled"\n'))
    sc = load(str(path))
    assert sc.robot.dynamics == "wheeled" and sc.name == "mine" and sc.static == load("fig4_static").static


def _doc() -> str:
    """docs/scenarios.md, the reference for the file format."""
    from tests.helpers import REPO

    return (REPO / "docs" / "scenarios.md").read_text()


def test_docs_document_every_scenario_key():
    import dataclasses

    from bus_schemas.scenario import MovingObstacle, StaticObstacle

    doc = _doc().split("\n## Keys\n", 1)[1]  # the keys' tables, not the prose around them
    missing = []
    for cls in (Scenario, StaticObstacle, MovingObstacle):
        for f in dataclasses.fields(cls):
            default = getattr(cls(), f.name)
            if dataclasses.is_dataclass(default) or f.name in ("static", "moving"):
                missing += [] if f"[{f.name}]" in doc else [f"[{f.name}]"]  # a section, [x] or [[x]]
            names = [g.name for g in dataclasses.fields(default)] if dataclasses.is_dataclass(default) else [f.name]
            missing += [n for n in names if f"`{n}`" not in doc and n not in ("static", "moving")]
    assert not missing


def test_scenarios_md_example_loads_and_builds(tmp_path):
    from plant.world import World

    text = _doc().split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "example.toml"
    path.write_text(text)
    sc = load(str(path))
    assert sc.robot.dynamics == "wheeled" and len(sc.moving) == 1 and sc.random_moving.count == 2
    with World() as w:
        w.reset(sc, seed=0)
        w.apply(0.3, 0.0, 0.0)
        assert len(w.movers()) == 3


def test_a_mover_starting_inside_a_static_obstacle_is_rejected():
    data = copy.deepcopy(BASE)
    data["static"] = [{"shape": "box", "x": 5.0, "y": 2.5, "size": [1.0, 0.5], "yaw_deg": 90.0}]
    data["moving"] = [MOVER]
    with pytest.raises(ScenarioError, match=r"^case.toml: key 'moving\[0\]' starts inside a static obstacle"):
        Scenario.from_dict(data, source="case.toml")
    data["static"][0]["yaw_deg"] = 0.0  # now it ends at y = 2.25: a gap of -0.05 still
    with pytest.raises(ScenarioError, match="inside a static obstacle"):
        Scenario.from_dict(data, source="case.toml")
    data["static"][0]["y"] = 2.6
    assert Scenario.from_dict(data, source="case.toml").moving[0] == Scenario.from_dict(data).moving[0]
