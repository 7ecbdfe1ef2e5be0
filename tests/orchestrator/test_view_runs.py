"""The view of real runs (real processes, zenoh, pybullet): the view.mcap a run writes, the same
one again from run.mcap alone, and the live view served to a real Foxglove WebSocket client."""

from __future__ import annotations

import base64
import json
import struct

import pytest
from websockets.sync.client import connect

from bus_schemas import StepRecord, decode
from orchestrator.record.recorder import read_messages
from tests.foxglove_wire import Schema, read_view, seconds
from tests.helpers import cosim, free_port, wait_for

pytestmark = pytest.mark.slow

TOPICS = {"/scene", "/tf", "/robot/pose", "/robot/trajectory", "/tracking", "/command"}


def _steps(out) -> list[StepRecord]:
    return [decode(p) for t, p, _ in read_messages(out / "run.mcap") if t.endswith("/step")]


def _content(path):
    """What a view holds, whoever wrote it: each message's topic, schema, times and bytes."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        messages = [(c.topic, c.message_encoding, s.name, s.encoding, s.data, m.log_time, m.publish_time, m.data)
                    for s, c, m in reader.iter_messages(log_time_order=True)]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return messages, metadata


def test_a_run_writes_its_view_and_cosim_view_makes_the_same_from_run_mcap(tmp_path):
    out = tmp_path / "run"
    done = cosim("run", "--scenario", "fig6_crossing", "--seed", "2", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    steps = _steps(out)
    viewed = read_view(out / "view.mcap")
    assert {m["topic"] for m in viewed} == TOPICS
    assert next(m["schema"] for m in viewed if m["topic"] == "/scene") == "foxglove.SceneUpdate"
    dt = 0.1
    scenes = [m for m in viewed if m["topic"] == "/scene"]
    assert [m["log_time"] for m in scenes] == [round(s.k * dt * 1e9) for s in steps], "one scene per step, at k dt"
    assert all(seconds(e["timestamp"]) == m["log_time"] for m in scenes for e in m["value"]["entities"])
    tracking = [m["value"] for m in viewed if m["topic"] == "/tracking"]
    assert [(v["k"], v["cross_track_m"], v["heading_err_rad"], v["min_clearance_m"]) for v in tracking] == [
        (s.k, s.cross_track_m, s.heading_err_rad, s.min_clearance_m) for s in steps]
    commands = [m["value"] for m in viewed if m["topic"] == "/command"]
    assert [(c["k"] + 1, c["v_mps"], c["w_radps"], c["behaviour"]) for c in commands] == [
        (s.k, s.cmd_v_mps, s.cmd_w_radps, s.cmd_behaviour) for s in steps[1:]]
    assert {"track", "avoid"} <= {c["behaviour"] for c in commands}, "fig6: the avoidance shows"
    trajectory = [m for m in viewed if m["topic"] == "/robot/trajectory"]
    assert len(trajectory) == len(steps) // 10 + 1 + (len(steps) % 10 != 1)

    again = tmp_path / "again.mcap"
    remade = cosim("view", str(out), "--out", str(again))
    assert remade.returncode == 0, remade.stderr
    assert _content(again) == _content(out / "view.mcap")


def test_batch_writes_views_only_when_asked(tmp_path):
    for flag, expected in (([], False), (["--view"], True)):
        out = tmp_path / f"batch{len(flag)}"
        done = cosim("batch", "--scenario", "straight", "--seeds", "0", "--jobs", "1", "--out", str(out), "--quiet",
                     *flag)
        assert done.returncode == 0, done.stderr
        (episode,) = [p for p in out.iterdir() if p.is_dir() and p.name != "hosts"]
        assert (episode / "run.mcap").exists() and (episode / "view.mcap").exists() == expected


def _recv_json(ws, op: str) -> dict:
    while True:
        message = ws.recv(timeout=30)
        if isinstance(message, str) and json.loads(message)["op"] == op:
            return json.loads(message)


def test_live_view_serves_the_scene_to_a_foxglove_websocket_client_during_the_run(tmp_path, procs):
    port, out = free_port(), tmp_path / "run"
    run = procs.start("-m", "orchestrator", "run", "--scenario", "straight", "--seed", "1", "--out", str(out),
                      "--quiet", "--live", "--live-port", str(port), "--controller", "controller.faults:Delayed",
                      "--controller-options", '{"delay_s": 0.02}', log="run.log")
    wait_for(lambda: "live view on" in (tmp_path / "run.log").read_text() or run.poll() is not None, 30,
             "the live view's address")
    assert f"live view on ws://127.0.0.1:{port}" in (tmp_path / "run.log").read_text()
    received = []
    # the Foxglove app offers both; the SDK's server speaks foxglove.sdk.v1 (the successor of foxglove.websocket.v1)
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                 open_timeout=10) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        info = _recv_json(ws, "serverInfo")
        assert info["name"].startswith("cosim ") and "time" in info["capabilities"]
        advertised = {}
        while "/scene" not in advertised:
            advertised.update({c["topic"]: c for c in _recv_json(ws, "advertise")["channels"]})
        scene = advertised["/scene"]
        assert scene["schemaName"] == "foxglove.SceneUpdate" and scene["encoding"] == "protobuf"
        schema = Schema(base64.b64decode(scene["schema"]))
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": scene["id"]}]}))
        while len(received) < 10:
            message = ws.recv(timeout=30)
            if isinstance(message, bytes) and message[0] == 1:  # message data
                sub, log_time = struct.unpack_from("<IQ", message, 1)
                assert sub == 5
                received.append((log_time, message[13:], run.poll() is None))
    assert all(running for _t, _d, running in received), "the scene came while the run went"
    times = [t for t, _d, _r in received]
    assert times == sorted(times) and len(set(times)) == len(times) and all(t % 100_000_000 == 0 for t in times)
    for t, data, _r in received:
        update = schema.decode("foxglove.SceneUpdate", data)
        assert {e["id"] for e in update["entities"]} >= {"robot", "rays", "arena", "path"}
        assert all(seconds(e.get("timestamp", {})) == t for e in update["entities"])
    assert run.wait(timeout=120) == 0
    # what was served live is what the view log holds for the same steps
    in_file = {m["log_time"]: m["data"] for m in read_view(out / "view.mcap") if m["topic"] == "/scene"}
    assert all(in_file[t] == data for t, data, _r in received)
