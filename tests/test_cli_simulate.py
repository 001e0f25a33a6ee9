"""``smismo simulate``, ``compare`` and ``scenario``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from smismo.cli import main


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_simulate_json(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(capsys, "simulate", "--controller", "lqi", "--duration", "10", "--json")
    assert status == 0, err
    (metrics,) = json.loads(out)
    assert metrics["controller"] == "lqi"
    assert 0 < metrics["velocity_rmse"] < 0.03
    assert metrics["step_time"] == 8.0
    assert metrics["energy_pump"] > 0


def test_simulate_writes_figure_series_and_table(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    status, out, err = _run(
        capsys,
        "simulate",
        "--controller",
        "lqg-i",
        "--vertical",
        "--duration",
        "3",
        "--seed",
        "5",
        "--out",
        str(tmp_path),
    )
    assert status == 0, err
    assert "thesis-vertical" in out and "seed 5" in out
    for name in (
        "run_lqg-i.png",
        "run_lqg-i.svg",
        "timeseries_lqg-i.csv",
        "metrics.md",
        "metrics.csv",
    ):
        assert (tmp_path / name).stat().st_size > 100, name
    with (tmp_path / "timeseries_lqg-i.csv").open() as stream:
        rows = list(csv.reader(stream))
    assert rows[0][:3] == ["time [s]", "position [m]", "velocity [m/s]"]
    assert len(rows) == 3001
    assert all(math.isfinite(float(cell)) for cell in rows[-1])
    assert "| metric |" in (tmp_path / "metrics.md").read_text()


def test_simulate_on_a_load_sensing_supply(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The supply's table and the line's pressure reach the terminal and the files."""
    out_dir = tmp_path / "ls"
    argv = ["simulate", "--controller", "lqi", "--duration", "10", "--quiet", "--out"]
    status, out, err = _run(capsys, *argv, str(out_dir), "--supply", "load-sensing")
    assert status == 0, err
    assert "The supply, from the pump's shaft to the axes" in out
    with (out_dir / "supply.csv").open(newline="") as handle:
        rows = {row[0]: row[1] for row in csv.reader(handle)}
    assert rows["supply"] == "load-sensing"
    assert float(rows["balance residual [% of the shaft energy]"]) <= 0.5
    assert float(rows["energy at the shaft [kJ]"]) > 0.0
    with (out_dir / "timeseries_lqi.csv").open(newline="") as handle:
        series = list(csv.DictReader(handle))
    pressures = [float(row["supply_pressure [Pa]"]) for row in series]
    assert len(pressures) == 10_000
    assert 0.0 < min(pressures) < max(pressures) <= 230e5


@pytest.mark.slow
def test_compare_linear_and_nonlinear(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys, "compare", "--plant", "linear", "--out", str(tmp_path / "linear")
    )
    assert status == 0, err
    assert "thesis-linear" in out
    for name in ("fsf", "fsf-i", "lqr", "lqi", "lqg-i"):
        assert name in out
    for figure in ("compare_velocity", "compare_pressures", "compare_openings"):
        assert (tmp_path / "linear" / f"{figure}.png").exists()
    status, out, _ = _run(
        capsys,
        "compare",
        "--controllers",
        "lqi,lqg-i",
        "--anti-windup",
        "both",
        "--duration",
        "9",
        "--json",
    )
    assert status == 0
    assert [m["controller"] for m in json.loads(out)] == ["lqi", "lqi+aw", "lqg-i", "lqg-i+aw"]


@pytest.mark.slow
def test_compare_with_metering_modes(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys, "compare", "--controllers", "lqi", "--anti-windup", "on", "--scenario",
        "press-cycle", "--duration", "6", "--metering", "normal,auto", "--out", str(tmp_path),
    )  # fmt: skip
    assert status == 0, err
    assert "lqi-modes+aw" in out and "Metering modes" in out
    with (tmp_path / "metering.csv").open(newline="") as handle:
        rows = {row[0]: row[1:] for row in csv.reader(handle)}
    assert float(rows["time in high-side regen. [s]"][0]) > 0.5
    assert float(rows["saving against the same controller without modes [%]"][0]) > 0.0
    assert float(rows["lowest absolute chamber pressure [bar]"][0]) > 1.0


def test_tracking_time_reaches_the_anti_windup(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--tracking-time and the scenario file's tracking_time set the same anti-windup."""
    base = ["simulate", "--controller", "lqi", "--vertical", "--duration", "6",
            "--anti-windup", "on", "--json"]  # fmt: skip
    results = {}
    for label, extra in (("default", []), ("flag", ["--tracking-time", "20ms"])):
        status, out, err = _run(capsys, *base, *extra)
        assert status == 0, err
        (results[label],) = json.loads(out)
    path = tmp_path / "fast.toml"
    _run(capsys, "scenario", "--preset", "thesis-vertical", "--write", str(path))
    path.write_text(path.read_text().replace("tracking_time = 0.1", "tracking_time = 0.02"))
    status, out, err = _run(capsys, *base, "--scenario", str(path))
    assert status == 0, err
    (results["file"],) = json.loads(out)
    assert results["flag"] == results["file"]
    assert results["flag"]["velocity_rmse"] != results["default"]["velocity_rmse"]
    status, _, err = _run(capsys, *base, "--tracking-time", "0")
    assert status == 2 and "tracking_time = 0 s is out of range" in err


def test_scenario_file_round_trip(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    status, _, _ = _run(capsys, "scenario", "--preset", "thesis-vertical", "--write", str(path))
    assert status == 0
    text = (
        path.read_text()
        .replace("duration = 20.0", "duration = 3.0")
        .replace("metrics_step = 8.0", "")
    )
    path.write_text(text)
    status, out, err = _run(
        capsys, "simulate", "--controller", "fsf-i", "--scenario", str(path), "--json"
    )
    assert status == 0, err
    (metrics,) = json.loads(out)
    assert metrics["step_time"] == 2.0  # the first step, as no step was named
    status, out, _ = _run(capsys, "scenario")
    assert "[[velocity_reference]]" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--controller", "pid"], "unknown controller 'pid': allowed fsf,"),
        (["compare", "--controllers", " , "], "no controller given"),
        (["simulate"], "one of the arguments --controller --controller-file is required"),
        (["simulate", "--controller", "lqr", "--anti-windup", "on"], "no integrator"),
        (["simulate", "--controller", "lqi", "--seed", "-1"], "--seed -1"),
        (
            ["simulate", "--controller", "lqi", "--scenario", "/no/such.toml"],
            "no such scenario file",
        ),
        (["simulate", "--controller", "lqi", "--duration", "-2"], "duration"),
        (["simulate", "--controller", "lqi", "--out", "/no/such/dir"], "does not exist"),
        (["compare", "--controllers", "lqi,xyz"], "unknown controller 'xyz'"),
        (["compare", "--velocity", "0.05", "--load", "270kN"], "x_vp would be"),
        (["scenario", "--preset", "nope"], "invalid choice"),
    ],
)
def test_bad_input_exits_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    status, out, err = _run(capsys, *argv)
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert out == ""
