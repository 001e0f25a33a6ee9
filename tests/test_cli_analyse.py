"""``smismo analyse``: files written, numbers on stdout, clear errors."""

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


def _assert_tables_finite(folder: Path) -> None:
    for table in folder.glob("*.csv"):
        with table.open() as stream:
            rows = list(csv.reader(stream))
        assert len(rows) > 1, table
        assert all("[" in name or name in {"kind", "channel", "measured"} for name in rows[0]), (
            rows[0]
        )
        for row in rows[1:]:
            for cell in row:
                try:
                    value = float(cell)
                except ValueError:
                    continue
                assert math.isfinite(value), (table, row)


def _assert_figures(folder: Path, stems: list[str]) -> None:
    for stem in stems:
        for extension in ("png", "svg"):
            path = folder / f"{stem}.{extension}"
            assert path.stat().st_size > 10_000, path
    assert not list(folder.glob(".*.tmp"))


def test_modes(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys,
        "analyse",
        "modes",
        "--air-content",
        "0",
        "--count",
        "40",
        "--velocities",
        "0.01,0.03,0.05",
        "--out",
        str(tmp_path),
    )
    assert status == 0, err
    assert "complex pair ω_n [rad/s]" in out and "104.3" in out
    _assert_figures(tmp_path, ["modes", "pole_zero"])
    _assert_tables_finite(tmp_path)


def test_modes_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, _ = _run(
        capsys,
        "analyse",
        "modes",
        "--count",
        "5",
        "--positions",
        "50%",
        "--json",
        "--out",
        str(tmp_path),
    )
    assert status == 0
    numbers = json.loads(out)
    assert len(numbers["positions"]) == 5
    assert len(numbers["natural_frequency"][0]) == 5


@pytest.mark.slow
def test_rga(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys,
        "analyse",
        "rga",
        "--air-content",
        "0",
        "--count",
        "10",
        "--frequencies",
        "0.1:1000:100",
        "--out",
        str(tmp_path),
    )
    assert status == 0, err
    assert "primary [v, p_r]" in out and "secondary [v, p_p]" in out
    _assert_figures(tmp_path, ["rga", "rga_map_primary", "rga_map_secondary"])
    _assert_tables_finite(tmp_path)


def test_svd(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys,
        "analyse",
        "svd",
        "--pairing",
        "primary",
        "--frequencies",
        "1:100:50",
        "--json",
        "--out",
        str(tmp_path),
    )
    assert status == 0, err
    numbers = json.loads(out)
    assert set(numbers) == {"primary", "structure"}
    assert all(entry["controllability_rank"] == 3 for entry in numbers["structure"])
    _assert_figures(tmp_path, ["svd"])
    _assert_tables_finite(tmp_path)


def test_steps_thesis_validation(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = _run(
        capsys,
        "analyse",
        "steps",
        "--open",
        "0.5",
        "0.25",
        "--positions",
        "0.928",
        "--step",
        "0.05",
        "--stages",
        "3",
        "--stage-duration",
        "1",
        "--out",
        str(tmp_path),
    )
    assert status == 0, err
    assert out.count("0.928") >= 3
    _assert_figures(tmp_path, ["steps_1"])
    _assert_tables_finite(tmp_path)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["analyse", "modes", "--positions", "2.5"], "outside the stroke"),
        (["analyse", "modes", "--positions", "120%"], "outside the stroke"),
        (["analyse", "rga", "--frequencies", "100:10"], "empty frequency range"),
        (["analyse", "rga", "--frequencies", "1:10:0"], "empty frequency range"),
        (["analyse", "rga", "--frequencies", "fast"], "expected LOW:HIGH"),
        (["analyse", "modes", "--count", "1"], "allowed 2 to 100,000 positions"),
        (["analyse", "steps", "--step", "0.9"], "out of range"),
        (["analyse", "modes", "--velocities", "0.05", "--load", "270kN"], "x_vp would be"),
        (["analyse", "nothing"], "invalid choice"),
    ],
)
def test_bad_input_exits_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], message: str
) -> None:
    status, out, err = _run(capsys, *argv, "--out", str(tmp_path / "out"))
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert out == ""


def test_missing_parent_folder(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, _, err = _run(capsys, "analyse", "modes", "--out", str(tmp_path / "no" / "such"))
    assert status == 2 and "does not exist" in err
    assert not (tmp_path / "no").exists()


def test_bad_input_writes_nothing(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, _, _ = _run(
        capsys, "analyse", "rga", "--positions", "3", "--out", str(tmp_path / "out")
    )
    assert status == 2
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_margins_gives_every_controller_s_delay_and_dead_band_margin(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "margins"
    status, printed, _ = _run(
        capsys, "analyse", "margins", "--controllers", "lqr,lqi", "--out", str(out), "--json"
    )
    assert status == 0
    numbers = json.loads(printed)
    by_name = {entry["controller"]: entry for entry in numbers["controllers"]}
    assert set(by_name) == {"lqr", "lqi"}
    assert 0.5e-3 < by_name["lqr"]["delay_margin_s"] < by_name["lqi"]["delay_margin_s"] < 0.05
    assert 0.0 < by_name["lqr"]["dead_band_margin"] < 1.0
    rows = list(csv.DictReader((out / "margins.csv").open()))
    assert [row["controller"] for row in rows] == ["lqr", "lqi"]
    assert math.isclose(float(rows[1]["delay_margin [s]"]), by_name["lqi"]["delay_margin_s"])
    status, printed, _ = _run(capsys, "analyse", "margins", "--out", str(out) + "2")
    assert status == 0 and "delay margin, every sensor [ms]" in printed
    assert (
        _run(capsys, "analyse", "margins", "--controllers", "pid", "--out", str(tmp_path / "x"))[0]
        == 2
    )
    assert not (tmp_path / "x").exists()
