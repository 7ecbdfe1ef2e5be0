"""Hostile input on the bus, from a stock zenoh client, during a real episode: rejected, counted,
never moving the simulation; and a reset whose world cannot be built ends only that episode."""

from __future__ import annotations

import json
import math
import time

import msgpack
import pytest

from bus_runtime.transport import BusOptions, open_session
from bus_schemas import Command, End, Keys, Observation, Ready, Reset, StepRecord, Task, encode
from bus_schemas.scenario import RandomStatic, Scenario, load
from orchestrator.record.inspect import decode_all
from orchestrator.record.recorder import read_log
from tests.helpers import cosim, free_port, read_summary, wait_for, wait_for_step

pytestmark = pytest.mark.slow

RESULT_KEYS = ("outcome", "steps", "sim_time_s", "cross_track_rms_m", "min_clearance_m", "behaviour_steps",
               "control_effort", "detours", "collisions", "path_length_m")
FLOOD = 5000


def _raw(msg) -> dict:
    return msgpack.unpackb(encode(msg))


def _pack(raw) -> bytes:
    return msgpack.packb(raw, use_bin_type=True)


def _attacks(run_id: str) -> list[tuple[str, bytes]]:
    """(kind, payload): one of every kind of malformed or foreign message."""
    sc = load("fig4_static")
    good = {
        "cmd": Command(run_id, 0, 5, 0.4, 0.1, "track"),
        "obs": Observation(run_id, 0, 5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, (1.0,), (0.0,)),
        "step": StepRecord(run_id, 0, 5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 1.0, False, (), 0.1, 0.0, "track"),
        "ready": Ready(run_id, 0, 0, "intruder", {}),
        "task": Task(run_id, 0, 0, 0.1, ((0.0, 0.0), (1.0, 0.0)), 0.25, 0.25, 10.0, 0.2, 0.5, 1.5, 1.0, 4.0, (0.0,),
                     3.0),
        "end": End(run_id, 0, 3, 0.3, "reached", "forged", 0, 0),
    }
    out: list[tuple[str, bytes]] = []
    for kind, msg in good.items():
        raw = _raw(msg)
        out += [
            (kind, b"\x00\x01garbage"), (kind, b""), (kind, encode(msg)[:7]),  # garbage, truncated
            (kind, _pack({**raw, "v": 1})), (kind, _pack({**raw, "v": 99})),  # wrong versions
            (kind, _pack({**raw, "k": "five"})), (kind, _pack({**raw, "k": -1})),  # wrong type, out of range
            (kind, _pack({**raw, "run_id": "other"})),  # another run
            # another episode; a well-formed task for a later episode is the plant's next task as far as
            # anyone can tell without authentication (README: what the loopback default does not guarantee)
            *([] if kind == "task" else [(kind, _pack({**raw, "episode": 7}))]),
            (kind, _pack({**raw, "k": 10**9})),  # far-future step
        ]
        first_float = next((f for f, v in raw.items() if isinstance(v, float)), None)
        if first_float:
            out.append((kind, _pack({**raw, first_float: math.nan})))
    # well-formed commands for steps the episode never reaches, and stale ones
    out += [("cmd", encode(Command(run_id, 0, 100_000 + i, 0.5, 1.0, "avoid"))) for i in range(3)]
    out += [("cmd", encode(Command(run_id, 1, 0, 0.5, 1.0, "avoid")))]
    # an end that contradicts the plant's step stream (its k is no step record's), and resets for other runs
    out += [("end", encode(End(run_id, 0, 100_000, 1.0, "reached", "forged", 0, 0)))]
    out += [("reset", encode(Reset("other", 0, 0, 1, Scenario(), 2.0)))]
    out += [("reset", _pack({**_raw(Reset(run_id, 0, 0, 1, sc, 2.0)), "seed": -5}))]
    return out


def _runs(tmp_path, procs, run_id: str, attacks: list[tuple[str, object]]) -> tuple[dict, float, list]:
    """The same episode through the same hand-started plant and controller: a warm-up, clean, then once
    for each ``(name, attack)``, attacked once it is 20 steps in; (clean summary, clean wall time,
    [(attacked summary, attacked wall time, what the controller logged meanwhile)])."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", run_id, "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", run_id, "--connect", endpoint, "--controller",
                "controller.faults:Delayed", "--options", json.dumps({"delay_s": 0.005}), log="controller.log")
    controller_log = tmp_path / "controller.log"
    results = []
    with open_session("intruder", BusOptions(connect=(endpoint,), no_listen=True), wait_s=20) as session:
        for name, attack in [("warm-up", None), ("clean", None), *attacks]:  # fresh processes are slower at first
            out = tmp_path / name
            logged = len(controller_log.read_text()) if controller_log.exists() else 0
            t0 = time.monotonic()
            run = procs.start("-m", "orchestrator", "run", "--attach", "--run-id", run_id, "--connect", endpoint,
                              "--scenario", "fig4_static", "--out", str(out), "--quiet", log=f"{name}.log")
            if attack is not None:
                wait_for_step(out, 20)
                assert attack(session, Keys(run_id)) > 0
            assert run.wait(timeout=120) == 0, (tmp_path / f"{name}.log").read_text()
            results.append((read_summary(out), time.monotonic() - t0, controller_log.read_text()[logged:]))
    (clean, clean_s, _), attacked = results[1], results[2:]
    return clean, clean_s, attacked


PLANT_RECEIVES = ("cmd", "ready", "reset")  # the plant counts what it rejects of these in rejected_messages
CONTROLLER_RECEIVES = ("task", "obs", "end", "reset")  # the controller rejects these in its log


# what the controller's log says when it rejects a message of each kind (controller/node.py)
CONTROLLER_SAYS = {"task": ("rejected a task",), "obs": ("rejected a obs ", "rejected an observation"),
                   "end": ("rejected a end ", "rejected an end "), "reset": ("rejected a reset",)}


def _assert_same_results(clean: dict, attacked: dict, controller_said: str, kinds: set[str]) -> None:
    assert {k: attacked[k] for k in RESULT_KEYS} == {k: clean[k] for k in RESULT_KEYS}
    assert attacked["reason"] == clean["reason"]
    if kinds & set(PLANT_RECEIVES):
        assert attacked["rejected_messages"] > clean["rejected_messages"]
    for kind in kinds & set(CONTROLLER_RECEIVES):  # the controller says so in its log (step and world: only logged)
        assert any(said in controller_said for said in CONTROLLER_SAYS[kind]), kind


def test_malformed_and_foreign_messages_of_every_kind_are_rejected_and_change_nothing(tmp_path, procs):
    def attack(session, keys: Keys) -> int:
        payloads = _attacks(keys.run_id)
        for kind, payload in payloads:
            session.put(keys.msg(kind), payload)
        for kind, payload in payloads:  # duplicates
            session.put(keys.msg(kind), payload)
        return 2 * len(payloads)

    clean, _, [(attacked, _, said)] = _runs(tmp_path, procs, "hostile", [("attacked", attack)])
    _assert_same_results(clean, attacked, said, {k for k, _p in _attacks("hostile")})
    assert attacked["rejected_ends"] >= 1  # the forged ends are in the log, left out of the outcome
    log = read_log(tmp_path / "attacked" / "run.mcap")
    assert log.complete and len(log.messages) > len(read_log(tmp_path / "clean" / "run.mcap").messages)


FLOODED = ("cmd", "obs", "step", "end", "ready")


def test_a_flood_of_5000_messages_of_each_kind_neither_hangs_the_run_nor_changes_it(tmp_path, procs):
    def flood(kind: str):
        def attack(session, keys: Keys) -> int:
            payloads = [p for k, p in _attacks(keys.run_id) if k == kind]
            for i in range(FLOOD):
                session.put(keys.msg(kind), payloads[i % len(payloads)])
            return FLOOD
        return attack

    clean, clean_s, attacked = _runs(tmp_path, procs, "flood", [(f"flood-{kind}", flood(kind)) for kind in FLOODED])
    for kind, (summary, attacked_s, said) in zip(FLOODED, attacked, strict=True):
        _assert_same_results(clean, summary, said, {kind})
        print(f"flood of {FLOOD} {kind}: wall time {attacked_s:.2f} s attacked vs {clean_s:.2f} s clean "
              f"({attacked_s / clean_s:.2f}x)")
        assert attacked_s < 3.0 * clean_s + 10.0, f"no hang ({kind})"  # the ratio itself is reported, not asserted


def test_a_reset_whose_world_cannot_be_built_ends_that_episode_and_the_plant_keeps_serving(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    plant = procs.start("-m", "plant", "--run-id", "unplaceable", "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", "unplaceable", "--connect", endpoint, log="controller.log")
    crowded = Scenario(random_static=RandomStatic(count=400, min_size_m=0.4, max_size_m=0.5))
    with open_session("intruder", BusOptions(connect=(endpoint,), no_listen=True), wait_s=20) as session:
        ends = []
        sub = session.declare_subscriber(Keys("unplaceable").msg("end"), lambda s: ends.append(s.payload.to_bytes()))
        wait_for(lambda: "serving" in (tmp_path / "plant.log").read_text(), 20, "the plant")
        # a forged reset to a fresh plant, in its first episode
        session.put(Keys("unplaceable").msg("reset"), encode(Reset("unplaceable", 3, 0, 1, crowded, 2.0)))
        wait_for(lambda: ends, 30, "the plant's end of the episode it could not build")
        sub.undeclare()
    end = decode_all(ends)[0]
    assert end.outcome == "aborted" and "cannot place" in end.reason and end.episode == 3
    assert plant.poll() is None
    # the same from a scenario file given to cosim run: one line with the reason, exit 1, the plant serves on
    path = tmp_path / "crowded.toml"
    path.write_text("[random_static]\ncount = 400\nmin_size_m = 0.4\nmax_size_m = 0.5\n")
    done = cosim("run", "--attach", "--run-id", "unplaceable", "--connect", endpoint, "--scenario", str(path),
                 "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 1 and "cannot place" in done.stdout and "Traceback" not in done.stderr
    spawned = cosim("run", "--scenario", str(path), "--out", str(tmp_path / "spawned"), "--quiet")
    assert spawned.returncode == 1 and "cannot place" in spawned.stdout
    assert "Traceback" not in (tmp_path / "spawned" / "plant.log").read_text()
    assert cosim("run", "--attach", "--run-id", "unplaceable", "--connect", endpoint, "--scenario", "straight",
                 "--out", str(tmp_path / "after"), "--quiet").returncode == 0
