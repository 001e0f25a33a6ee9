"""Shared fixtures: the thesis system and its operating points."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from shared_run import QUICK_REPORT, made_once
from smismo.cli import main
from smismo.params import SystemParameters
from smismo.plant import PlantConstants, plant_constants
from smismo.trim import OperatingPoint, find_operating_point

settings.register_profile("smismo", deadline=None)
settings.load_profile("smismo")
"""Property tests check values, never time: no deadline (a first call compiles, and a busy
machine is slow)."""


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
def shared_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of this test run that all its pytest-xdist workers share.

    What is made there once for all of them is made under a :class:`filelock.FileLock`.
    """
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def quick_report(shared_folder: Path) -> Path:
    """The one end-to-end ``smismo reproduce --quick`` of the test run (about 20 s).

    Tests copy it to change it.
    """

    def reproduce(folder: Path) -> None:
        assert main(["reproduce", "--quick", "--quiet", "--out", str(folder)]) == 0

    return made_once(shared_folder, QUICK_REPORT, reproduce)


_LONGEST = ("test_command_examples_succeed", "test_the_site_builds_strictly_with_its_examples_run")
"""The README's commands, and the documentation's build with its examples."""


def _order(item: pytest.Item) -> int:
    if item.get_closest_marker("slow") is None:
        return 3
    if item.name in _LONGEST:
        return 0
    return 1 if "quick_report" in getattr(item, "fixturenames", ()) else 2


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The long end-to-end tests first, the longest of all before them, so that the workers
    (handed a test at a time: ``--maxschedchunk 1``) end together on short ones; the quick
    report's tests one after the other, so that one worker makes it while another works."""
    items.sort(key=_order)
