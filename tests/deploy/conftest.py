"""Fixtures of the deployment tests: certificates, the loopback reference run, two hosts."""

from __future__ import annotations

import pytest

from bench.lab.netns import PLANT_ADDR, NetnsUnavailable, TwoHosts, unavailable_reason
from tests.deploy.common import EPISODE_ARGS, RUN_ID, make_certs
from tests.helpers import cosim


@pytest.fixture
def certs(tmp_path):
    """The recipe's certificates, made here; the plant's also names its address on the two hosts."""
    return make_certs(tmp_path / "certs", f"IP:{PLANT_ADDR}")


@pytest.fixture(scope="session")
def loopback_ref(tmp_path_factory):
    """The reference: the same episode on the loopback default (cosim run starting everything)."""
    out = tmp_path_factory.mktemp("loopback") / "ref"
    done = cosim("run", *EPISODE_ARGS, "--run-id", RUN_ID, "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture
def two_hosts(tmp_path):
    """Two network namespaces joined by a veth pair (plant's host 10.231.0.1, controller's 10.231.0.2).
    Skipped, with the reason, where namespaces cannot be made; the processes started through it and
    both namespaces are always removed, also when the test fails."""
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"two hosts need network namespaces: {reason}")
    hosts = TwoHosts(tmp_path)
    try:
        try:
            hosts.create()
        except NetnsUnavailable as err:
            pytest.skip(f"two hosts need network namespaces: {err}")
        yield hosts
    finally:
        hosts.close()
