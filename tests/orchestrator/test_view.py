"""The view for Foxglove, without processes: a run.mcap written the way the orchestrator writes
one, turned into view.mcap with the Foxglove SDK and read back with the mcap library."""

from __future__ import annotations

import json
import math
import socket

import pytest

from bus_schemas import Command, End, Observation, StepRecord, Task, World, encode
from bus_schemas.scenario import load
from orchestrator.errors import LogError
from orchestrator.record.inspect import load_log
from orchestrator.record.recorder import Recorder
from orchestrator.view import translate
from orchestrator.view.foxglove_log import episode_order, write_view
from orchestrator.view.panels import LAYOUT_FILE, layout_json
from tests.foxglove_wire import read_view, seconds
from tests.helpers import cosim

N = 25  # step records 0..N
DT = 0.1
RANGES = (3.0, 1.25, 3.0, 0.5)  # max_range_m is 3: two hits
ANGLES = (-math.pi / 2, 0.0, math.pi / 2, math.pi)
EXPECTED = {"/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransform", "/robot/pose": "foxglove.PoseInFrame",
            "/robot/trajectory": "foxglove.PosesInFrame", "/tracking": "cosim.Tracking", "/command": "cosim.Command"}


def _step(k: int) -> StepRecord:
    cmd = {} if k == 0 else {"cmd_v_mps": 0.01 * k, "cmd_w_radps": -0.02 * k,
                             "cmd_behaviour": "avoid" if k % 7 == 0 else "track"}
    return StepRecord(run_id="v", episode=0, k=k, t_s=k * DT, x_m=0.05 * k, y_m=-1.0 + 0.01 * k,
                      theta_rad=0.03 * k - 0.5, v_mps=0.3, w_radps=0.1, cross_track_m=-1.0 + 0.01 * k,
                      heading_err_rad=0.5 - 0.03 * k, segment=k // 10, min_clearance_m=1.0 + 0.1 * k,
                      collision=k == 13, movers=((4.0, 0.1 * k),), cmd_v_mps=cmd.get("cmd_v_mps"),
                      cmd_w_radps=cmd.get("cmd_w_radps"), cmd_behaviour=cmd.get("cmd_behaviour"),
                      collision_kind="static" if k == 13 else None)


def _episode() -> list:
    sc = load("fig6_crossing")
    world = World(run_id="v", episode=0, k=0, arena=sc.arena.bounds, start=(0.0, -1.0, 0.0), config=sc, obstacles=(
        {"id": 0, "shape": "cylinder", "x": 3.0, "y": 0.0, "yaw": 0.0, "size": [0.3], "moving": False},
        {"id": 1, "shape": "box", "x": 6.0, "y": 0.5, "yaw": 0.3, "size": [0.6, 0.4], "moving": False},
        {"id": 2, "shape": "cylinder", "x": 4.0, "y": 0.0, "yaw": 0.0, "size": [0.25], "moving": True}))
    task = Task(run_id="v", episode=0, k=0, dt_s=DT, path=((0.0, 0.0), (1.0, 0.0)), path_spacing_m=0.25,
                goal_radius_m=0.25, time_limit_s=60.0, robot_radius_m=0.2, max_v_mps=0.5, max_w_radps=1.5,
                max_acc_v_mps2=1.0, max_acc_w_radps2=4.0, ray_angles_rad=ANGLES, max_range_m=3.0)
    out = [world, task]
    for k in range(N + 1):
        out.append(_step(k))
        if k < N:
            out.append(Observation(run_id="v", episode=0, k=k, t_s=k * DT, x_m=0.0, y_m=0.0, theta_rad=0.0,
                                   v_mps=0.0, w_radps=0.0, ranges_m=RANGES, ray_angles_rad=ANGLES))
            out.append(Command(run_id="v", episode=0, k=k, v_mps=0.1, w_radps=0.0, behaviour="track"))
    out.append(End(run_id="v", episode=0, k=N, sim_time_s=N * DT, outcome="timeout", reason="t", collisions=1,
                   rejected_messages=0))
    return out


@pytest.fixture
def run_log(tmp_path):
    """A run.mcap of a made-up episode, with a duplicated step record and another episode's
    observation in it (both must change nothing), at wall-clock log times."""
    msgs = _episode()
    msgs.insert(8, _step(1))  # a second step record 1, after the first
    msgs.insert(6, Observation(run_id="v", episode=9, k=1, t_s=0.1, x_m=0.0, y_m=0.0, theta_rad=0.0, v_mps=0.0,
                               w_radps=0.0, ranges_m=(0.1,) * 4, ray_angles_rad=ANGLES))
    rec = Recorder(tmp_path / "run.mcap")
    for i, m in enumerate(msgs):
        rec.write(f"cosim/v/{m.TYPE}", encode(m), 1_700_000_000_000_000_000 + i * 1_000_000)
    rec.close()
    return tmp_path / "run.mcap"


@pytest.fixture
def viewed(run_log):
    write_view(run_log, run_log.with_name("view.mcap"))
    return read_view(run_log.with_name("view.mcap"))


def _on(messages, topic):
    return [m for m in messages if m["topic"] == topic]


def test_channels_schemas_and_simulated_time(viewed):
    assert {m["topic"]: m["schema"] for m in viewed} == EXPECTED
    for m in viewed:
        assert m["log_time"] == m["publish_time"] < 10**11, "log time is simulated time, not the wall clock"
        if m["encoding"] == "protobuf" and "timestamp" in m["value"]:
            assert seconds(m["value"]["timestamp"]) == m["log_time"]


def test_one_scene_per_step_with_everything_in_it(viewed):
    scenes = _on(viewed, "/scene")
    assert [m["log_time"] for m in scenes] == [round(k * DT * 1e9) for k in range(N + 1)]
    for k, m in enumerate(scenes):
        entities = {e["id"]: e for e in m["value"]["entities"]}
        assert set(entities) == {"arena", "path", "obstacles", "movers", "robot", "rays"}
        assert all(seconds(e.get("timestamp", {})) == m["log_time"] for e in entities.values())
        assert len(entities["arena"]["cubes"]) == 4
        assert len(entities["obstacles"]["cylinders"]) == 1 and len(entities["obstacles"]["cubes"]) == 1
        mover = entities["movers"]["cylinders"][0]["pose"]["position"]
        assert mover.get("x") == 4.0 and mover.get("y", 0.0) == pytest.approx(0.1 * k)
        robot = entities["robot"]["cylinders"][0]["pose"]
        assert robot["position"].get("x", 0.0) == pytest.approx(0.05 * k)
        assert 2 * math.atan2(robot["orientation"].get("z", 0.0), robot["orientation"]["w"]) == pytest.approx(
            0.03 * k - 0.5)
        assert len(entities["robot"]["arrows"]) == 1
        rays = entities["rays"]
        if k < N:  # the rays of observation k (not the other episode's), drawn from the true pose
            assert len(rays["lines"][0]["points"]) == 2 * len(RANGES) and len(rays["spheres"]) == 2
            hit = rays["spheres"][1]["pose"]["position"]  # the 0.5 m reading straight behind
            theta = 0.03 * k - 0.5
            assert hit["x"] == pytest.approx(0.05 * k + 0.5 * math.cos(theta + math.pi))
        else:  # the end has no observation
            assert "lines" not in rays and "spheres" not in rays


def test_values_equal_the_step_records(viewed):
    steps = [_step(k) for k in range(N + 1)]
    tracking = [m["value"] for m in _on(viewed, "/tracking")]
    assert tracking == [{"k": s.k, "t_s": s.k * DT, "cross_track_m": s.cross_track_m,
                         "heading_err_rad": s.heading_err_rad, "min_clearance_m": s.min_clearance_m,
                         "segment": s.segment, "collision": s.collision} for s in steps]
    commands = _on(viewed, "/command")
    assert [(m["log_time"], m["value"]) for m in commands] == [
        (round((s.k - 1) * DT * 1e9), {"k": s.k - 1, "t_s": (s.k - 1) * DT, "v_mps": s.cmd_v_mps,
                                       "w_radps": s.cmd_w_radps, "behaviour": s.cmd_behaviour})
        for s in steps[1:]], "the command applied over [k dt, (k+1) dt], from step record k + 1"
    poses = [m["value"]["pose"]["position"] for m in _on(viewed, "/robot/pose")]
    assert [(p.get("x", 0.0), p["y"]) for p in poses] == [(s.x_m, s.y_m) for s in steps]
    tf = [m["value"] for m in _on(viewed, "/tf")]
    assert {(t["parent_frame_id"], t["child_frame_id"]) for t in tf} == {("world", "robot")}


def test_trajectory_once_a_simulated_second_and_at_the_end(viewed):
    traj = _on(viewed, "/robot/trajectory")
    assert [m["log_time"] for m in traj] == [0, 10**9, 2 * 10**9, round(N * DT * 1e9)]
    for m in traj:
        k = round(m["log_time"] / (DT * 1e9))
        assert len(m["value"]["poses"]) == k + 1, "every pose up to its step"


def _plant_order(messages: list) -> list:
    """The plant's order on the wire: each observation before the step record of its k."""
    out = []
    for m in messages:
        if isinstance(m, Observation) and out and isinstance(out[-1], StepRecord) and out[-1].k == m.k \
                and m.episode == out[-1].episode:
            out.insert(len(out) - 1, m)
        else:
            out.append(m)
    return out


def test_observations_sent_before_their_step_records_are_drawn_live(run_log):
    """Live, the plant's order (obs k, then step k) gives the file's view: every scene with its rays."""
    from_file = translate.build(episode_order(load_log(run_log).messages))
    messages = _plant_order(load_log(run_log).messages)
    first = [type(m).__name__ for m in messages if getattr(m, "k", None) == 0 and m.episode == 0]
    assert first.index("Observation") < first.index("StepRecord")
    arrival = translate.ViewBuilder()
    live = [o for m in messages for o in arrival.feed(m)] + arrival.finish()
    assert sum(1 for o in live if o.topic == "/scene") == N + 1

    def scenes(outs):
        return [o.message.encode() for o in outs if o.topic == "/scene"]

    assert scenes(live) == scenes(from_file)
    assert sorted((o.topic, o.t_ns) for o in live) == sorted((o.topic, o.t_ns) for o in from_file)


def test_the_live_order_gives_the_same_view_as_the_file(run_log):
    """The live view is fed in arrival order (here step k, obs k, cmd k, ..., as earlier plants sent
    them); the file in episode order."""
    from_file = translate.build(episode_order(load_log(run_log).messages))
    arrival = translate.ViewBuilder()
    live = [o for m in load_log(run_log).messages for o in arrival.feed(m)] + arrival.finish()
    assert [(o.topic, o.t_ns, json.dumps(o.message) if isinstance(o.message, dict) else o.message.encode())
            for o in live] == [(o.topic, o.t_ns, json.dumps(o.message) if isinstance(o.message, dict)
                                else o.message.encode()) for o in from_file]


def test_a_log_without_an_episode_has_no_view(tmp_path):
    rec = Recorder(tmp_path / "run.mcap")
    rec.close()
    with pytest.raises(LogError, match="no episode to view"):
        write_view(tmp_path / "run.mcap", tmp_path / "view.mcap")
    assert not (tmp_path / "view.mcap").exists()


def test_the_shipped_layout_is_current_and_names_only_view_topics():
    assert LAYOUT_FILE.read_text() == layout_json(), "run python -m orchestrator.view.panels"
    text = LAYOUT_FILE.read_text()
    used = {t for t in EXPECTED if f'"{t}' in text}
    assert {"/scene", "/tracking", "/command", "/robot/trajectory"} <= used
    layout = json.loads(text)
    panels = set(layout["configById"])
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot", "StateTransitions"}
    series = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    fields = {f"{t}.{f}" for t, s in translate.JSON_SCHEMAS.items() for f in s["properties"]}
    assert set(series) <= fields and {"/tracking.cross_track_m", "/tracking.heading_err_rad", "/command.v_mps",
                                      "/command.w_radps", "/command.behaviour"} <= set(series)


def test_cosim_view_bad_input_is_one_line_and_exit_2(tmp_path):
    done = cosim("view", str(tmp_path / "missing"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "does not exist" in done.stderr
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "run.mcap").write_bytes(b"")
    done = cosim("view", str(tmp_path / "empty"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr


@pytest.mark.parametrize("flags, expected", [
    (["--live", "--live-port", "99999"], "--live-port must be a TCP port in 0 .. 65535"),
    (["--live", "--live-port", "http"], "--live-port must be a whole number"),
    (["--live-port", "9000"], "--live-port and --live-host go with --live"),
    (["--live", "--live-host", "no.such.host.invalid", "--live-port", "0"], "--live cannot listen on"),
])
def test_live_bad_input_is_one_line_and_exit_2(tmp_path, flags, expected):
    done = cosim("run", "--quiet", "--out", str(tmp_path / "out"), *flags)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and expected in done.stderr and "Traceback" not in done.stderr


def test_live_port_in_use_is_one_line_and_exit_2(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = cosim("run", "--quiet", "--out", str(tmp_path / "out"), "--live", "--live-port", str(port))
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"cosim run: --live cannot listen on 127.0.0.1:{port}: Failed to bind port: ")
    assert "in use" in done.stderr and done.stderr.count("\n") == 1
    assert not (tmp_path / "out" / "run.mcap").exists(), "nothing was started"


def test_the_foxglove_sdk_is_imported_only_when_a_view_is_asked_for():
    import subprocess
    import sys

    code = ("import sys, orchestrator.cli, orchestrator.episode.run, orchestrator.batch.runner, "
            "orchestrator.episode.follow; "
            "print('foxglove' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "False", done.stderr
