from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from smismo.errors import ConfigError, ParameterError
from smismo.scenario import (
    PRESETS,
    LoadProfile,
    ReferenceSegment,
    Scenario,
    dumps_scenario,
    load_scenario,
    preset,
    save_scenario,
)


def test_thesis_reference_stays_within_the_thesis_limits() -> None:
    scenario = preset("thesis-horizontal")
    reference = scenario.references()
    assert reference.shape == (20_000, 2)
    assert np.max(np.abs(reference[:, 0])) <= 0.03 + 1e-12
    assert np.all(reference[:, 1] == 20e5)
    assert {round(v, 6) for v in reference[:12_000, 0]} == {0.03, -0.03}
    sine = reference[12_000:18_000, 0]
    assert sine.min() < -0.029 and sine.max() > 0.029  # a 2 rad/s sine of 0.03 m/s
    assert scenario.step_times().tolist() == [2.0, 4.0, 5.0, 8.0, 11.0]
    assert scenario.measured_step == 8.0


def test_thesis_load_has_an_unloaded_stretch_and_varies_around_100_kn() -> None:
    forces = preset("thesis-horizontal").forces()
    assert np.all(forces[:3000] == 0.0)
    assert forces.max() == 150e3 and 50e3 in set(forces)
    assert np.mean(forces) == pytest.approx(100e3, rel=0.25)
    assert np.all(preset("thesis-linear").forces() == 100e3)


def test_noise_is_seeded_and_scaled() -> None:
    scenario = preset("thesis-horizontal")
    scale = [0.03, 77.7e5, 20e5]
    first, again = scenario.noise(scale), scenario.noise(scale)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, scenario.noise(scale, seed=1))
    np.testing.assert_allclose(first.std(axis=0), 0.1 * np.array(scale), rtol=0.05)
    assert np.all(preset("thesis-linear").noise(scale) == 0.0)


def test_toml_round_trip(tmp_path: Path) -> None:
    for scenario in PRESETS.values():
        path = save_scenario(scenario, tmp_path / f"{scenario.name}.toml")
        assert load_scenario(path) == scenario
    assert "velocity_reference" in dumps_scenario(preset("thesis-vertical"))


def test_partial_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "short.toml"
    path.write_text(
        'name = "short"\nduration = 2.0\n[[velocity_reference]]\nstart = 0.0\nvalue = 0.01\n'
    )
    scenario = load_scenario(path)
    assert scenario.duration == 2.0 and scenario.samples == 2000
    assert scenario.velocity_reference == (ReferenceSegment(start=0.0, value=0.01),)


@pytest.mark.parametrize(
    ("text", "error", "message"),
    [
        ("duration = -1.0\n", ParameterError, r"scenario.duration = -1 s is out of range"),
        ("sample_time = 30.0\n", ParameterError, r"allowed \(0, duration\] = \(0, 20\] s"),
        ("noise_level = -0.1\n", ParameterError, "noise_level"),
        ("seed = -3\n", ParameterError, "seed"),
        ("dureation = 3.0\n", ConfigError, "unknown key 'dureation'"),
        ("[[velocity_reference]]\nstart = 1.0\n", ParameterError, "first segment must start at 0"),
        ("[[velocity_reference]]\nstart = 0.0\nslope = 1.0\n", ConfigError, "unknown key 'slope'"),
        (
            "[load]\ntimes = [0.0, 0.0]\nforces = [1.0, 2.0]\n",
            ParameterError,
            "strictly increasing",
        ),
        ("[load]\ntimes = [0.0]\n", ConfigError, "exactly the keys"),
        ("metrics_step = 3.0\n", ParameterError, "not a step of the velocity reference"),
        ("duration = \n", ConfigError, "not valid TOML"),
    ],
)
def test_bad_scenario_files(
    tmp_path: Path, text: str, error: type[Exception], message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error, match=message):
        load_scenario(path)


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such scenario file"):
        load_scenario(tmp_path / "nothing.toml")


def test_load_profile_interpolates() -> None:
    load = LoadProfile(times=(0.0, 1.0), forces=(0.0, 100.0))
    np.testing.assert_allclose(load.at([0.0, 0.5, 2.0]), [0.0, 50.0, 100.0])


def test_sine_segment() -> None:
    scenario = Scenario(
        velocity_reference=(ReferenceSegment(start=0.0, amplitude=0.02, frequency=2.0),),
        duration=1.0,
    )
    np.testing.assert_allclose(scenario.velocity_reference_at([0.0, np.pi / 4]), [0.0, 0.02])
    assert scenario.measured_step is None
    assert dataclasses.replace(scenario, duration=2.0).samples == 2000
