"""Across two hosts: the plant (with the orchestrator beside it) in one network namespace, the
controller in another, joined by a veth pair. The same episode gives the same bytes as on loopback,
also over mutual TLS, with added delay and with packet loss; a cut link aborts the episode in time
and a hand-started plant serves the next run once the link is back (real processes, real zenoh)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from bench.lab.across import attach, run_across, serve_controller, serve_plant
from bench.lab.netns import NetnsUnavailable
from bus_schemas import decode
from orchestrator.record.recorder import read_messages
from tests.deploy.common import CHANNELS, RUN_ID, assert_same_episode, channel, recipe_config
from tests.helpers import read_summary, wait_for, wait_for_step

pytestmark = pytest.mark.slow


def test_an_episode_across_two_hosts_gives_the_loopback_bytes_and_metrics(two_hosts, loopback_ref, tmp_path):
    per_step = run_across(two_hosts, tmp_path / "across")
    assert_same_episode(tmp_path / "across", loopback_ref, channels=(*CHANNELS, "ready"))
    print(f"two hosts, no added delay: {per_step * 1000:.2f} ms per step")


def test_an_episode_across_two_hosts_over_mutual_tls_gives_the_loopback_bytes_and_metrics(
        two_hosts, loopback_ref, certs, tmp_path):
    conf = {role: recipe_config(role, certs, tmp_path) for role in ("plant", "controller", "orchestrator")}
    run_across(two_hosts, tmp_path / "secure", scheme="tls", conf=conf)
    assert_same_episode(tmp_path / "secure", loopback_ref, channels=(*CHANNELS, "ready"))


@pytest.mark.parametrize("each_way_ms", [5, 20])
def test_added_delay_changes_wall_time_only(two_hosts, loopback_ref, tmp_path, each_way_ms, record_property):
    how, endpoint = two_hosts.add_delay(each_way_ms)
    per_step = run_across(two_hosts, tmp_path / "delayed", controller_endpoint=endpoint)
    assert_same_episode(tmp_path / "delayed", loopback_ref, channels=(*CHANNELS, "ready"))
    record_property("delay_by", how)
    record_property("step_wall_time_ms", round(per_step * 1000, 2))
    print(f"{each_way_ms} ms each way added by {how}: {per_step * 1000:.1f} ms per step")


@pytest.mark.parametrize("percent", [1, 5])
def test_packet_loss_changes_wall_time_only(two_hosts, loopback_ref, tmp_path, percent, record_property):
    try:
        how = two_hosts.add_loss(percent)
    except NetnsUnavailable as err:
        pytest.skip(f"no way to drop packets here: {err}")
    # a step timeout with room for TCP's retransmissions (200 ms at first, doubling)
    per_step = run_across(two_hosts, tmp_path / "lossy", step_timeout_s=10.0)
    assert_same_episode(tmp_path / "lossy", loopback_ref, channels=(*CHANNELS, "ready"))
    dropped = two_hosts.dropped_packets()
    if percent >= 5 and dropped is not None:
        assert dropped > 0, "the loss rules dropped nothing"
    record_property("loss_by", how)
    record_property("dropped_packets", dropped)
    print(f"{percent}% loss each way by {how}: {dropped} packets dropped, {per_step * 1000:.1f} ms per step")


def _kinds_k(out: Path, kind: str) -> list[int]:
    return [decode(p).k for topic, p, _t in read_messages(out / "run.mcap") if topic.endswith("/" + kind)]


def test_a_cut_link_aborts_the_episode_in_time_and_the_plant_serves_the_next_run(two_hosts, loopback_ref, tmp_path):
    hosts, step_timeout_s = two_hosts, 1.0
    local, remote = serve_plant(hosts)
    plant = hosts.procs[-1]
    # slowed to about 20 ms per step, so there is an episode to cut in the middle of
    serve_controller(hosts, remote, "--controller", "controller.faults:Delayed",
                     "--options", json.dumps({"delay_s": 0.02}))
    probe = hosts.start("controller", str(Path(__file__).with_name("probe.py")), "--run-id", RUN_ID, "--connect",
                        remote, "--kind", "end", log="probe.log", module=False)
    first = tmp_path / "cut"
    run = attach(hosts, local, first, step_timeout_s)
    wait_for_step(first, 30)
    cut_ns, cut = time.time_ns(), time.monotonic()
    hosts.link(False)
    try:
        assert run.wait(timeout=30) == 1, "an episode whose controller is cut off is aborted"
        held_s = time.monotonic() - cut
    finally:
        hosts.link(True)
    assert held_s > step_timeout_s
    summary = read_summary(first)
    steps, reason = summary["steps"], summary["reason"]
    assert summary["outcome"] == "aborted" and "controller" in reason and f"step {steps}" in reason, reason
    end_ns = [t for topic, _p, t in read_messages(first / "run.mcap") if topic.endswith("/end")]
    assert end_ns and (end_ns[0] - cut_ns) / 1e9 <= step_timeout_s + 1.0, "aborted within the step timeout + 1 s"
    assert steps > 30 and _kinds_k(first, "obs") == list(range(steps + 1)), "every step before the cut is logged"
    assert _kinds_k(first, "step") == list(range(steps + 1))
    assert plant.poll() is None, "the hand-started plant keeps serving"
    # the link is back once what the plant sent during the outage (its end) has reached the controller's host
    wait_for(lambda: f"end 0 {steps}" in (tmp_path / "probe.log").read_text(), 30, "the end to cross the mended link")
    second = _next_run_that_works(hosts, local, tmp_path)
    # the cut episode's last command may cross the mended link after the new reset: the plant counts it,
    # and the log (same run id, episode 0) keeps it, a duplicate of the new episode's command for that step
    assert_same_episode(second, loopback_ref, channels=("obs", "step", "task", "world"),  # end: its rejected count
                        ignore=("rejected_messages",))
    cmds, ref_cmds = channel(second, "cmd"), channel(loopback_ref, "cmd")
    assert sorted(set(cmds), key=lambda c: decode(c).k) == ref_cmds and len(cmds) - len(ref_cmds) <= 1
    assert probe.poll() is None and plant.poll() is None


def _next_run_that_works(hosts, local: str, tmp_path: Path) -> Path:
    """The first run after the cut works: the controller ends the cut episode on the new run's reset
    (or on the plant leaving the bus), even when the cut episode's end was lost or overtaken."""
    out = tmp_path / "after"
    assert attach(hosts, local, out).wait(timeout=60) == 0, (tmp_path / f"{out.name}.log").read_text()
    assert "rejected a task for episode" not in (tmp_path / "controller.log").read_text()
    return out
