"""Shared fixtures: the thesis system and its operating points."""

from __future__ import annotations

from pathlib import Path

import pytest

from smismo.cli import main
from smismo.params import SystemParameters
from smismo.plant import PlantConstants, plant_constants
from smismo.trim import OperatingPoint, find_operating_point


@pytest.fixture(scope="session")
def thesis() -> SystemParameters:
    return SystemParameters()


@pytest.fixture(scope="session")
def constants(thesis: SystemParameters) -> PlantConstants:
    return plant_constants(thesis)


@pytest.fixture(scope="session")
def linearisation_point(thesis: SystemParameters) -> OperatingPoint:
    """Thesis Table 6.11: 0.03 m/s, 100 kN, p_r = 20 bar, mid-stroke, horizontal."""
    return find_operating_point(thesis, velocity=0.03, external_force=100e3, rod_pressure=20e5)


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The one end-to-end ``smismo reproduce --quick`` of the suite (about 20 s)."""
    folder = tmp_path_factory.mktemp("reproduce") / "report"
    assert main(["reproduce", "--quick", "--quiet", "--out", str(folder)]) == 0
    return folder
