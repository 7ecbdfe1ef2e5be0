from __future__ import annotations

import socket

import pytest

from bus_schemas.scenario import load
from orchestrator.config import RunConfig
from orchestrator.episode import host as host_module
from orchestrator.episode.host import Host
from orchestrator.episode.procs import free_loopback_port
from orchestrator.episode.run import run_episode

pytestmark = pytest.mark.slow  # real processes, whole episodes


def test_a_port_taken_between_choosing_and_listening_is_retried(tmp_path, monkeypatch):
    taken = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    taken.bind(("127.0.0.1", 0))
    ports = iter([taken.getsockname()[1], free_loopback_port()])
    monkeypatch.setattr(host_module, "free_loopback_port", lambda: next(ports))
    host = Host(RunConfig(scenario=load("straight"), quiet=True), tmp_path / "logs")
    try:
        host.start()
        summary = run_episode(host, load("straight"), 0, tmp_path / "ep0")
        again = run_episode(host, load("straight"), 1, tmp_path / "ep1")
    finally:
        failed = host.close()
        taken.close()
    assert summary.outcome == again.outcome == "reached"
    assert (summary.episode, again.episode) == (0, 1)
    assert "cannot listen" in (tmp_path / "logs" / "plant.log").read_text()
    assert failed == {}
