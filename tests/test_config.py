from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from smismo.config import Configuration, dumps_config, load_config, loads_config, save_config
from smismo.errors import ConfigError, OutputError, ParameterError


def test_round_trip_of_the_default(tmp_path: Path) -> None:
    path = save_config(Configuration(), tmp_path / "system.toml")
    assert load_config(path) == Configuration()


def test_written_file_has_units_in_comments() -> None:
    text = dumps_config(Configuration())
    assert "piston_diameter = 0.14  # [m]" in text
    assert "supply_pressure = 21000000.0  # [Pa] pump pressure p_s (gauge) (= 210 bar)" in text
    assert "nominal_flow" in text and "(= 40 l/min)" in text
    assert "# position = ...  # [m]" in text
    tomllib.loads(text)  # valid TOML


def test_partial_file_overrides_the_preset() -> None:
    config = loads_config(
        "[load]\nmass = 1000\n[operating_point]\npiston_pressure = 8e6\nvelocity = -0.03\n"
    )
    assert config.system.load.mass == 1000.0
    assert config.system.cylinder == Configuration().system.cylinder
    assert config.operating_point.piston_pressure == 8e6
    assert config.operating_point.rod_pressure is None


@pytest.mark.parametrize(
    ("text", "error", "message"),
    [
        ("[cylnder]\nstroke = 1\n", ConfigError, r"unknown section \[cylnder\]"),
        ("[cylinder]\nstrok = 1\n", ConfigError, r"unknown key 'strok' in \[cylinder\]"),
        ("[cylinder\n", ConfigError, "not valid TOML"),
        ("load = 3\n", ConfigError, r"load must be a section"),
        ("[load]\nmass = -5\n", ParameterError, r"<string>: load.mass = -5 kg is out of range"),
        ("[load]\nmass = 'x'\n", ParameterError, r"load.mass = 'x' is not a number"),
        (
            "[fluid]\nair_content = 1.0\n",
            ParameterError,
            r"fluid.air_content = 1 is out of range: allowed \[0, 1\)",
        ),
        ("[supply]\ntank_pressure = 3e7\n", ParameterError, "must be below supply.supply_pressure"),
        (
            "[operating_point]\npiston_pressure = 8e6\nrod_pressure = 2e6\n",
            ParameterError,
            "exactly one",
        ),
    ],
)
def test_bad_files_are_clear_errors(text: str, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        loads_config(text)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config(tmp_path / "absent.toml")


def test_unwritable_destination(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match=r"its folder .* does not exist"):
        save_config(Configuration(), tmp_path / "no" / "such" / "folder.toml")
    assert list(tmp_path.iterdir()) == []
