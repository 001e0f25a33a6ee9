"""``smismo identify``: from a record to a fitted configuration every command accepts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from shared_run import made_once
from smismo.cli import main
from smismo.config import load_config
from smismo.identify import Record, read_record
from smismo.identify.experiment import design_experiment
from smismo.identify.fit import DEFAULT_KEYS, with_values
from test_fit import PARAMETERS, SYSTEM, TRUTH, _record

TRUE_SYSTEM = with_values(SYSTEM, PARAMETERS, TRUTH)


def _write(path: Path, record: Record, *, units: bool, velocity: bool = True) -> Path:
    """The record as a CSV, in SI or in ms, %, mm, bar, mm/s and kN."""
    columns = [
        ("time", "ms", 1e3, record.time),
        ("x_vp", "%", 1e2, record.commands[:, 0]),
        ("x_vr", "-", 1.0, record.commands[:, 1]),
        ("x_p", "mm", 1e3, record.position),
        ("p_p", "bar", 1e-5, record.piston_pressure),
        ("p_r", "bar", 1e-5, record.rod_pressure),
        ("F_ext", "kN", 1e-3, record.force),
    ]
    if velocity:
        columns.append(("v", "mm/s", 1e3, record.velocity))
    header = [f"{n} [{u}]" if units else n for n, u, _, _ in columns]
    values = np.column_stack(
        [np.asarray(v, dtype=float) * (f if units else 1.0) for _, _, f, v in columns]
    )
    np.savetxt(path, values, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


@pytest.fixture(scope="session")
def records(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("records")
    fit, validation = _record(TRUE_SYSTEM, 11, 8.0), _record(TRUE_SYSTEM, 12, 5.0)
    si = {"time": fit.time, "x_vp": fit.commands[:, 0], "x_vr": fit.commands[:, 1],
          "x_p": fit.position, "p_p": fit.piston_pressure, "p_r": fit.rod_pressure,
          "v": fit.velocity, "F_ext": fit.force}  # fmt: skip
    savemat(folder / "fit.mat", si)
    return {
        "si": _write(folder / "si.csv", fit, units=False),
        "units": _write(folder / "units.csv", fit, units=True),
        "no-v": _write(folder / "no_v.csv", fit, units=True, velocity=False),
        "mat": folder / "fit.mat",
        "validation": _write(folder / "validation.csv", validation, units=True),
    }


@pytest.fixture(scope="session")
def fitted_units(records: dict[str, Path], shared_folder: Path) -> Path:
    """The one identification of the record in units of the test run: its output folder.

    The records are the same on every worker (their noise is seeded), so the first worker
    to ask fits it and the others read its folder.
    """
    return made_once(
        shared_folder, "identified-units", lambda out: _identify(records, "units", out)
    )


def _identify(records: dict[str, Path], name: str, out: Path, *extra: str) -> dict[str, object]:
    assert main(["identify", "--data", str(records[name]), "--out", str(out), "--quiet",
                 *extra]) == 0  # fmt: skip
    document: dict[str, object] = json.loads((out / "fit.json").read_text())
    return document


def _estimates(document: dict[str, object]) -> tuple[np.ndarray, np.ndarray]:
    parameters = document["parameters"]
    assert isinstance(parameters, dict)
    values = np.array([parameters[key]["value"] for key in DEFAULT_KEYS])
    std = np.array([parameters[key]["std"] for key in DEFAULT_KEYS])
    return values, std


@pytest.mark.slow
def test_every_form_of_a_record_gives_the_same_estimates(
    records: dict[str, Path],
    fitted_units: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    si = _identify(records, "si", tmp_path / "si", "--validate", str(records["validation"]))
    values, std = _estimates(si)
    assert np.all(np.abs(values - TRUTH) < 3.0 * std), (values - TRUTH) / std
    in_units = json.loads((fitted_units / "fit.json").read_text())
    for other_fit in (in_units, _identify(records, "mat", tmp_path / "mat")):
        other, _ = _estimates(other_fit)
        # the same data in other units: the same estimates, to the solver's tolerance
        assert np.all(np.abs(other - values) < 0.05 * std), (other - values) / std
    no_velocity = _identify(records, "no-v", tmp_path / "no-v")
    without, without_std = _estimates(no_velocity)
    combined = np.sqrt(std**2 + without_std**2)
    assert np.all(np.abs(without - values) < 3.0 * combined)  # less data, the same answer
    fit_percent, validation = si["fit_percent"], si["validation_fit_percent"]
    assert isinstance(fit_percent, dict) and isinstance(validation, dict)
    assert min(validation[k] for k in ("v", "p_p", "p_r")) > 95.0, validation
    assert "v" not in no_velocity["fit_percent"]  # type: ignore[operator]
    printed = capsys.readouterr().out
    assert "load.viscous_friction" in printed and "validation:" in printed


@pytest.mark.slow
def test_the_fitted_configuration_serves_every_command(fitted_units: Path) -> None:
    out = fitted_units
    document = json.loads((out / "fit.json").read_text())
    fitted = load_config(out / "fitted.toml")
    parameters = document["parameters"]
    assert isinstance(parameters, dict)
    assert fitted.system.load.viscous_friction == parameters["load.viscous_friction"]["value"]
    assert fitted.system.fluid.bulk_modulus == parameters["fluid.bulk_modulus"]["value"]
    assert fitted.identified is not None  # the report of reproduce --config names them
    assert [p.key for p in fitted.identified.parameters] == list(DEFAULT_KEYS)
    assert fitted.identified.parameters[0].std == parameters["load.viscous_friction"]["std"]
    assert main(["trim", "--config", str(out / "fitted.toml")]) == 0
    assert main(["simulate", "--controller", "lqi", "--config", str(out / "fitted.toml"),
                 "--duration", "1", "--quiet"]) == 0  # fmt: skip
    assert sorted(p.name for p in out.iterdir()) == [
        "data", "figures", "fit.json", "fitted.toml", "summary.html", "summary.md",
    ]  # fmt: skip
    assert {p.name for p in (out / "figures").iterdir()} >= {"fit.png", "residuals.svg",
                                                             "correlation.png"}  # fmt: skip
    assert "Not determined" not in (out / "summary.md").read_text()
    correlation = np.array(document["correlation"])
    assert correlation.shape == (5, 5) and np.allclose(np.diag(correlation), 1.0)


def test_an_experiment_keeps_to_the_stroke_and_the_pressures(tmp_path: Path) -> None:
    out = tmp_path / "exp.csv"
    assert main(["experiment", "--duration", "12", "--load", "50kN", "--seed", "3",
                 "--out", str(out), "--record", str(tmp_path / "record.csv")]) == 0  # fmt: skip
    dry_run = read_record(tmp_path / "record.csv")  # the predicted response, as a record
    assert dry_run.samples == 12_000 and dry_run.velocity is not None
    table = np.genfromtxt(out, delimiter=",", names=True)
    assert table.dtype.names == ("time_s", "x_vp_", "x_vr_", "F_ext_N")
    assert table.size == 12_000 and np.all(np.abs(table["x_vp_"]) <= 1.0)
    assert (tmp_path / "exp.png").exists() and (tmp_path / "exp.svg").exists()
    designed = design_experiment(SYSTEM, 12.0, force=50e3, seed=3)
    np.testing.assert_array_equal(designed.commands[:, 0], table["x_vp_"])
    stroke = SYSTEM.cylinder.stroke
    assert 0.1 * stroke <= designed.predicted[:, 0].min()
    assert designed.predicted[:, 0].max() <= 0.9 * stroke
    pressures = designed.predicted[:, 2:4]
    assert SYSTEM.supply.tank_pressure <= pressures.min()
    assert pressures.max() <= SYSTEM.supply.supply_pressure
    levels = np.unique(np.round(designed.commands[:, 0], 6))
    assert levels.size >= 20 and (levels < 0).any() and (levels > 0).any()  # both ways, many
