"""``smismo export`` and ``--controller-file``: an export runs again, to the last bit."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from smismo.cli import main
from smismo.control import catalogue
from smismo.export.files import load_controller_file, read_controller_file
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study.comparison import build_controller

SYSTEM = SystemParameters()
EXPORTABLE = catalogue.names()


def _export(folder: Path, *arguments: str) -> None:
    assert main(["export", *arguments, "--out", str(folder)]) == 0


@pytest.mark.parametrize("name", EXPORTABLE)
def test_a_description_runs_bit_identical_to_the_built_in_controller(
    name: str, tmp_path: Path
) -> None:
    winds_up = catalogue.entry(name).winds_up
    _export(tmp_path, "--controller", name, *(["--anti-windup"] if winds_up else []))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["controller.json"]
    scenario = preset("thesis-horizontal")
    built = build_controller(name, SYSTEM, OperatingCondition(), scenario, anti_windup=winds_up)
    loaded = load_controller_file(tmp_path)
    assert loaded.name == f"file:{tmp_path.name}"
    ours, theirs = simulate(SYSTEM, built, scenario), simulate(SYSTEM, loaded, scenario)
    for signal, values in ours.signals().items():
        assert np.array_equal(values, theirs.signals()[signal], equal_nan=True), signal


def _metrics(capsys: pytest.CaptureFixture[str], *argv: str) -> list[dict[str, object]]:
    capsys.readouterr()
    assert main([*argv, "--json", "--quiet"]) == 0
    return list(json.loads(capsys.readouterr().out))


def test_simulate_and_compare_take_the_description_and_the_c(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    exported = tmp_path / "lqg-i-export"
    _export(exported, "--controller", "lqg-i", "--anti-windup", "--format", "c", "--vertical")
    assert sorted(p.name for p in exported.iterdir()) == [
        "controller.json", "smismo_controller.c", "smismo_controller.h",
    ]  # fmt: skip
    common = ("--vertical", "--duration", "4")
    (built,) = _metrics(capsys, "simulate", "--controller", "lqg-i", "--anti-windup", "on",
                        *common)  # fmt: skip
    (described,) = _metrics(capsys, "simulate", "--controller-file", str(exported), *common)
    c_file = str(exported / "smismo_controller.c")
    (compiled,) = _metrics(capsys, "simulate", "--controller-file", c_file, *common)
    assert described["controller"] == "file:lqg-i-export+aw"
    assert compiled["controller"] == "file:lqg-i-export-c+aw"
    for key in ("velocity_rmse", "rod_pressure_rmse", "saturation_time"):
        assert described[key] == built[key]
        assert compiled[key] == pytest.approx(built[key], rel=1e-9)
    files = ("--controller-file", str(exported), "--controller-file", c_file)
    rows = _metrics(
        capsys, "compare", "--controllers", "lqg-i", "--anti-windup", "on", *files, *common
    )
    assert [row["controller"] for row in rows] == [
        "lqg-i+aw", "file:lqg-i-export+aw", "file:lqg-i-export-c+aw",
    ]  # fmt: skip
    assert rows[0]["velocity_rmse"] == rows[1]["velocity_rmse"]


def test_the_structured_text_and_the_fmu_are_written_beside_the_description(
    tmp_path: Path,
) -> None:
    _export(tmp_path / "st", "--controller", "lqi-gs", "--format", "st")
    assert sorted(p.name for p in (tmp_path / "st").iterdir()) == [
        "controller.json", "smismo_controller.st",
    ]  # fmt: skip
    _export(tmp_path / "fmu", "--controller", "lqi", "--format", "fmu", "--precision", "single")
    fmu = tmp_path / "fmu" / "smismo_lqi.fmu"
    assert sorted(p.name for p in (tmp_path / "fmu").iterdir()) == ["controller.json", fmu.name]
    assert validate_fmu(str(fmu)) == []


def _rows(folder: Path) -> dict[str, list[dict[str, str]]]:
    with (folder / "runs.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    by: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        by.setdefault(row["controller"], []).append(row)
    return by


@pytest.mark.slow
def test_a_study_runs_a_file_as_the_built_in_and_knows_when_it_changed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    exported = tmp_path / "mine"
    _export(exported, "--controller", "lqi", "--format", "c")
    study = ["study", "montecarlo", "--samples", "2", "--controllers", "lqi", "--quiet",
             "--controller-file", str(exported),
             "--controller-file", str(exported / "smismo_controller.c")]  # fmt: skip
    assert main([*study, "--out", str(tmp_path / "study")]) == 0
    rows = _rows(tmp_path / "study")
    assert set(rows) == {"lqi", "file:mine", "file:mine-c"}
    column = "velocity_rmse [m/s]"
    for built, described, compiled in zip(
        rows["lqi"], rows["file:mine"], rows["file:mine-c"], strict=True
    ):
        assert described[column] == built[column]
        assert float(compiled[column]) == pytest.approx(float(built[column]), rel=1e-9)
    alone = ["study", "montecarlo", "--samples", "2", "--quiet", "--controller-file",
             str(exported), "--out", str(tmp_path / "alone")]  # fmt: skip
    assert main(alone) == 0
    document = json.loads((exported / "controller.json").read_text())
    document["law"]["d"][0][0] *= 1.01
    (exported / "controller.json").write_text(json.dumps(document))
    capsys.readouterr()
    assert main(alone) == 2  # the file changed: not the same study
    assert "different study" in capsys.readouterr().err
    assert main([*study, "--out", str(tmp_path / "again")]) == 2  # the C is of the old one
    assert "was not exported with the controller.json beside it" in capsys.readouterr().err


def test_the_label_of_a_file_is_its_folder_or_its_stem(tmp_path: Path) -> None:
    _export(tmp_path / "axis-3", "--controller", "lqi")
    copy = tmp_path / "tuned.json"
    copy.write_text((tmp_path / "axis-3" / "controller.json").read_text())
    assert read_controller_file(tmp_path / "axis-3").label == "file:axis-3"
    assert read_controller_file(tmp_path / "axis-3" / "controller.json").label == "file:axis-3"
    assert read_controller_file(copy).label == "file:tuned"


def test_a_predictive_file_keeps_its_solver_and_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--qp-solver`` applies to the named controllers; a file runs the solver it was made
    with (the active set), and the command says so."""
    _export(tmp_path / "mpc", "--controller", "mpc")
    capsys.readouterr()
    argv = ["compare", "--controllers", "mpc", "--controller-file", str(tmp_path / "mpc"),
            "--qp-solver", "osqp", "--duration", "1", "--json", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert [row["controller"] for row in json.loads(out)] == ["mpc", "file:mpc"]
    assert "files' file:mpc run the solver they were exported with (active-set)" in err
    argv = ["simulate", "--controller-file", str(tmp_path / "mpc"), "--qp-solver", "osqp"]
    assert main([*argv, "--quiet"]) == 2
    assert "a controller file keeps its own solver" in capsys.readouterr().err
