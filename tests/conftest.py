"""Shared fixtures."""

from __future__ import annotations

import pytest

from tests.helpers import Procs


@pytest.fixture
def procs(tmp_path):
    """Start processes through this; every one still running is killed at teardown."""
    p = Procs(tmp_path)
    yield p
    p.cleanup()
