"""Robustness studies: uncertain parameters, the batch kernel, engines, resume, errors."""

from __future__ import annotations

import dataclasses
import filecmp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smismo.cli import main
from smismo.errors import ConfigError, ParameterError
from smismo.params import SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study import cluster
from smismo.study.comparison import summarise
from smismo.study.engines import run_study
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.store import DamagedRowsWarning
from smismo.study.summary import load_table, summarise_table
from smismo.study.uncertainty import (
    Distribution,
    UncertainParameters,
    apply,
    default_uncertainty,
    uncertainty_from_document,
)
from smismo.supply import Supply
from smismo.units import BAR, LITRE_PER_MINUTE

SHORT = dataclasses.replace(preset("thesis-horizontal"), duration=3.0, metrics_step=2.0)


def _definition(samples: int = 6, kind: str = "montecarlo") -> StudyDefinition:
    return StudyDefinition(
        kind=kind,  # type: ignore[arg-type]
        controllers=("lqi", "lqg-i"),
        samples=samples,
        seed=11,
        uncertainty=default_uncertainty(),
        scenario=SHORT,
    )


def test_runs_are_pure_functions_of_the_definition() -> None:
    definition = _definition()
    assert definition.size == 12
    first, again = definition.run(5), definition.run(5)
    assert first == again
    assert (
        definition.run(4).values == definition.run(5).values
    )  # paired: same draw, both controllers
    assert definition.run(4).controller == "lqi" and definition.run(5).controller == "lqg-i"
    assert definition.run(6).values != definition.run(4).values
    for name, value in first.values.items():
        low, high = getattr(default_uncertainty(), name).support
        assert low <= value <= high


def test_sensitivity_varies_one_parameter_at_a_time() -> None:
    definition = _definition(samples=3, kind="sensitivity")
    nominal = default_uncertainty().nominal()
    assert definition.size == 3 * 9 * 2
    for index in range(definition.size):
        spec = definition.run(index)
        changed = [n for n in nominal if spec.values[n] != nominal[n]]
        assert changed in ([], [spec.varied])
    levels = sorted({definition.run(i).values["mass"] for i in range(0, 6)})
    assert levels == [9e3, 12e3, 15e3]


def test_batch_kernel_matches_the_single_run_path() -> None:
    definition = _definition(samples=2)
    rows = evaluate_runs(definition, [0, 1, 2])
    columns = definition.columns()
    for row in rows:
        spec = definition.run(row[0])
        system, scenario = apply(spec.values, definition.system, definition.scenario)
        controller = _controller(definition, spec.controller)
        result = simulate(system, controller, scenario, seed=list(spec.noise_seed))
        summary = summarise(result)
        value = dict(zip(columns, row, strict=True))
        assert row[columns.index("status")] == "ok"
        assert value["velocity_rmse [m/s]"] == pytest.approx(summary.velocity_rmse, rel=1e-9)
        assert value["saturation_time [s]"] == pytest.approx(summary.saturation_time, abs=1e-12)
        assert value["time_constant [s]"] == pytest.approx(summary.step.time_constant, abs=1e-12)
        assert value["energy_pump [J]"] == pytest.approx(summary.energy.pump, rel=1e-9)


def test_predictive_and_hinf_controllers_run_in_a_study() -> None:
    """MPC runs step by step, H-infinity in the batch kernel; both as the single-run path."""
    definition = dataclasses.replace(_definition(samples=1), controllers=("hinf", "mpc"))
    columns = definition.columns()
    for row in evaluate_runs(definition, [0, 1]):
        spec = definition.run(row[0])
        system, scenario = apply(spec.values, definition.system, definition.scenario)
        result = simulate(system, _controller(definition, spec.controller), scenario,
                          seed=list(spec.noise_seed))  # fmt: skip
        value = dict(zip(columns, row, strict=True))
        assert value["status"] == "ok"
        assert value["velocity_rmse [m/s]"] == pytest.approx(
            summarise(result).velocity_rmse, rel=1e-9
        )


@pytest.mark.slow
def test_identical_tables_on_serial_local_and_dask(tmp_path: Path) -> None:
    definition = _definition(samples=5)
    for engine in ("serial", "local", "dask"):
        run_study(definition, tmp_path / engine, engine=engine, batch=3, workers=2)
    serial = tmp_path / "serial" / "results.csv"
    assert filecmp.cmp(serial, tmp_path / "local" / "results.csv", shallow=False)
    assert filecmp.cmp(serial, tmp_path / "dask" / "results.csv", shallow=False)
    table = load_table(serial)
    assert len(table.text["status"]) == definition.size
    assert set(table.text["status"]) == {"ok"}


def test_resume_computes_only_what_is_missing(tmp_path: Path) -> None:
    definition = _definition(samples=4)
    folder = tmp_path / "study"
    full = run_study(definition, folder, engine="serial", batch=2)
    assert full.computed == 8
    reference = (folder / "results.csv").read_bytes()
    lines = (folder / "runs.csv").read_text().splitlines()
    (folder / "runs.csv").write_text(
        "\n".join(lines[:4]) + "\n" + lines[4][:17]
    )  # a torn last line
    with pytest.warns(DamagedRowsWarning, match="1 damaged row dropped"):
        again = run_study(definition, folder, engine="serial", batch=2)
    assert again.computed == 8 - 3
    assert (folder / "results.csv").read_bytes() == reference
    assert run_study(definition, folder, engine="serial").computed == 0


@pytest.mark.slow
def test_killed_study_restarted_gives_the_same_table(tmp_path: Path) -> None:
    arguments = [
        "study",
        "montecarlo",
        "--controllers",
        "lqi",
        "--samples",
        "160",  # five batches: the kill lands with four of them to go
        "--seed",
        "5",
        "--engine",
        "serial",
        "--quiet",
        "--scenario",
        str(tmp_path / "short.toml"),
    ]
    from smismo.scenario import save_scenario

    save_scenario(SHORT, tmp_path / "short.toml")
    assert main([*arguments, "--out", str(tmp_path / "whole")]) == 0
    folder = tmp_path / "killed"
    process = subprocess.Popen(
        [sys.executable, "-m", "smismo", *arguments, "--out", str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        runs = folder / "runs.csv"
        if runs.exists() and runs.read_text().count("\n") > 10:
            break
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (folder / "results.csv").exists()
    assert main([*arguments, "--out", str(folder)]) == 0
    assert filecmp.cmp(tmp_path / "whole" / "results.csv", folder / "results.csv", shallow=False)


def test_summary_counts_runs_that_did_not_finish(tmp_path: Path) -> None:
    definition = _definition(samples=2)
    header = definition.columns()
    path = tmp_path / "results.csv"
    good = evaluate_runs(definition, [0, 1])
    diverged = [2, "lqi", 1, "", *good[0][4:13], "diverged", *([float("nan")] * (len(header) - 14))]
    rows = [",".join(str(v) for v in row) for row in [*good, diverged]]
    path.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")
    _, summary = summarise_table(load_table(path))
    lqi = [row for row in summary if row[0] == "lqi"]
    assert lqi[0][1:5] == ["2", "1", "1", "0"]  # runs, ok, diverged, unreachable


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: UncertainParameters(mass=Distribution.uniform(-100.0, 5e3)),
            r"uncertainty.mass: values from -100 to 5000 kg are out of range",
        ),
        (
            lambda: UncertainParameters(air_content=Distribution.uniform(0.0, 1.0)),
            r"air_content: .* allowed \[0, 1\)",
        ),
        (
            lambda: UncertainParameters(mass=Distribution.normal(1e4, 5e3)),
            r"mass: values from -5000",
        ),
        (lambda: Distribution.uniform(2.0, 1.0), "need low <= high"),
        (lambda: Distribution("triangular", 0.0, 1.0), "allowed uniform, normal"),
        (lambda: _definition(samples=0), r"samples N = 0 is out of range"),
    ],
)
def test_invalid_distributions_are_clear_errors(build: object, message: str) -> None:
    assert callable(build)
    with pytest.raises(ParameterError, match=message):
        build()


def test_uncertainty_files() -> None:
    space = uncertainty_from_document(
        {"mass": {"uniform": [9e3, 15e3]}, "noise_level": {"normal": [0.1, 0.02]}}, "f.toml"
    )
    assert space.names == ["mass", "noise_level"]
    with pytest.raises(ConfigError, match="unknown uncertain parameter 'masse'"):
        uncertainty_from_document({"masse": {"uniform": [1, 2]}}, "f.toml")
    with pytest.raises(ConfigError, match="must be"):
        uncertainty_from_document({"mass": [1, 2]}, "f.toml")
    with pytest.raises(ParameterError, match=r"f\.toml: uncertainty\.air_content"):
        uncertainty_from_document({"air_content": {"uniform": [0.5, 1.5]}}, "f.toml")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["study", "montecarlo", "--samples", "0"], "N must be at least 1"),
        (
            ["study", "montecarlo", "--engine", "dask", "--scheduler", "tcp://127.0.0.1:9"],
            "cannot reach the Dask scheduler at tcp://127.0.0.1:9",
        ),
        (
            ["study", "montecarlo", "--scheduler", "tcp://127.0.0.1:9"],
            "--scheduler needs --engine dask",
        ),
        (["study", "montecarlo", "--controllers", "pid"], "unknown controller 'pid'"),
        (["study", "montecarlo", "--uncertainty", "/no/such.toml"], "no such uncertainty file"),
    ],
)
def test_study_cli_errors(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    message: str,
) -> None:
    monkeypatch.setattr(cluster, "_CONNECT_TIMEOUT", "1s")  # a closed port: no need to wait
    status = main([*argv, "--quiet", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err


@pytest.mark.slow
def test_study_cli_writes_table_summary_and_figures(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    uncertainty = tmp_path / "u.toml"
    assert main(["study", "uncertainty", "--write", str(uncertainty)]) == 0
    scenario = tmp_path / "s.toml"
    from smismo.scenario import save_scenario

    save_scenario(SHORT, scenario)
    folder = tmp_path / "mc"
    status = main(
        [
            "study",
            "montecarlo",
            "--samples",
            "3",
            "--engine",
            "serial",
            "--quiet",
            "--uncertainty",
            str(uncertainty),
            "--scenario",
            str(scenario),
            "--out",
            str(folder),
        ]
    )
    out = capsys.readouterr().out
    assert status == 0 and "velocity_rmse [m/s]" in out
    for name in (
        "results.csv",
        "summary.md",
        "summary.csv",
        "distributions.png",
        "distributions.svg",
        "study.json",
    ):
        assert (folder / name).exists(), name
    folder = tmp_path / "sens"
    assert (
        main(
            [
                "study",
                "sensitivity",
                "--samples",
                "2",
                "--controllers",
                "lqi",
                "--engine",
                "serial",
                "--quiet",
                "--scenario",
                str(scenario),
                "--out",
                str(folder),
            ]
        )
        == 0
    )
    assert (folder / "sensitivity_velocity_rmse.png").exists()
    other = main(
        [
            "study",
            "montecarlo",
            "--samples",
            "4",
            "--engine",
            "serial",
            "--quiet",
            "--scenario",
            str(scenario),
            "--out",
            str(tmp_path / "mc"),
        ]
    )
    assert other == 2  # the folder holds a different study


def test_tracking_time_of_the_scenario_reaches_the_study_controllers() -> None:
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=10.0, tracking_time=0.02)
    definition = StudyDefinition(
        kind="montecarlo", controllers=("lqi", "hinf"), samples=1, seed=0,
        uncertainty=default_uncertainty(), scenario=scenario, anti_windup=True,
    )  # fmt: skip
    for name in definition.controllers:
        controller = _controller(definition, name)
        assert controller.anti_windup and controller.tracking_time == 0.02
    other = dataclasses.replace(
        definition, scenario=dataclasses.replace(scenario, tracking_time=0.1)
    )
    assert other.fingerprint() != definition.fingerprint()


def test_a_study_on_a_load_sensing_pump_draws_its_parameters_run_by_run() -> None:
    """A supply of its own runs a run at a time on the machine's kernel, as simulate does."""
    uncertainty = UncertainParameters(
        load_level=Distribution.uniform(0.8, 1.2),
        pump_flow=Distribution.uniform(80 * LITRE_PER_MINUTE, 120 * LITRE_PER_MINUTE),
        supply_margin=Distribution.uniform(10 * BAR, 20 * BAR),
    )
    definition = dataclasses.replace(
        _definition(samples=2),
        controllers=("lqi",),
        uncertainty=uncertainty,
        system=dataclasses.replace(SystemParameters(), supply=Supply(kind="load-sensing")),
    )
    columns = definition.columns()
    for row in evaluate_runs(definition, [0, 1]):
        spec = definition.run(row[0])
        system, scenario = apply(spec.values, definition.system, definition.scenario)
        assert system.supply.pump_flow == spec.values["pump_flow"]
        assert system.supply.margin == spec.values["supply_margin"]
        result = simulate(system, _controller(definition, spec.controller), scenario,
                          seed=list(spec.noise_seed))  # fmt: skip
        value = dict(zip(columns, row, strict=True))
        assert value["status"] == "ok"
        assert value["velocity_rmse [m/s]"] == summarise(result).velocity_rmse
        assert value["energy_pump [J]"] == summarise(result).energy.pump
        line = result.supply_energy
        assert line is not None
        assert value["energy_shaft [J]"] == line.shaft > value["energy_supplied [J]"]
        assert abs(value["supply_residual [J]"]) <= 5e-3 * line.shaft
    assert "energy_shaft [J]" not in _definition(samples=2).columns()  # the constant source
