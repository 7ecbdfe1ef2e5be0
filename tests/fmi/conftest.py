"""Fixtures of the FMI tests: the C heading controller compiled once per session."""

from __future__ import annotations

import pytest

from tests.fmi.fmus import compile_heading, heading_fmu


@pytest.fixture(scope="session")
def heading_so(tmp_path_factory):
    return compile_heading(tmp_path_factory.mktemp("heading"))


@pytest.fixture
def heading(heading_so, tmp_path):
    return heading_fmu(tmp_path / "heading.fmu", heading_so)


@pytest.fixture(scope="session")
def exported_pp(tmp_path_factory):
    """pure_pursuit exported as an FMU (with the C layer)."""
    from fmi.export import export_controller

    return export_controller("pure_pursuit", tmp_path_factory.mktemp("export") / "pp.fmu")
