"""Atomic output: a file or a folder is the previous one or the complete new one."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from smismo import _atomic
from smismo._atomic import atomic_folder, prepare_folder, write_bytes_atomic, write_text_atomic
from smismo._csv import cell, series_text
from smismo.errors import OutputError, SmismoError
from smismo.report.output import write_csv


def test_interrupted_write_leaves_no_partial_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "figure.png"
    target.write_bytes(b"previous")

    def interrupted(*_args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_bytes_atomic(target, b"new figure" * 1000)
    assert target.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]


def test_written_file_has_the_usual_mode(tmp_path: Path) -> None:
    path = write_text_atomic(tmp_path / "a.txt", "é\n")
    assert path.read_bytes() == "é\n".encode()
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_prepare_folder(tmp_path: Path) -> None:
    assert prepare_folder(tmp_path / "new").is_dir()
    assert prepare_folder(tmp_path / "new").is_dir()  # again: fine
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        prepare_folder(tmp_path / "file")
    with pytest.raises(OutputError, match=r"its parent .* does not exist"):
        prepare_folder(tmp_path / "no" / "such")
    assert isinstance(OutputError("x"), OSError) and isinstance(OutputError("x"), SmismoError)


def test_folder_is_replaced_in_one_move(tmp_path: Path) -> None:
    target = tmp_path / "report"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with atomic_folder(target) as partial:
        assert partial.parent == tmp_path and partial.name.startswith(".report.partial-")
        (partial / "new.txt").write_text("new")
        assert (target / "old.txt").exists()  # still the previous one while building
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_failure_leaves_the_previous_folder(tmp_path: Path) -> None:
    target = tmp_path / "report"
    target.mkdir()
    (target / "old.txt").write_text("old")

    def build() -> None:
        with atomic_folder(target) as partial:
            (partial / "half.txt").write_text("half")
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        build()
    assert sorted(p.name for p in target.iterdir()) == ["old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_leftovers_of_a_killed_swap_are_recovered(tmp_path: Path) -> None:
    """Killed after moving the old folder aside, before renaming the new one into place."""
    aside = tmp_path / ".report.old-123"
    aside.mkdir()
    (aside / "old.txt").write_text("old")
    stale = tmp_path / ".report.partial-456"
    stale.mkdir()
    (stale / "half.txt").write_text("half")
    target = tmp_path / "report"
    _atomic._recover(target)
    assert (target / "old.txt").read_text() == "old"  # put back
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="does not exist"), atomic_folder(tmp_path / "a" / "b"):
        pass
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file"), atomic_folder(tmp_path / "file"):
        pass


def test_csv_cells() -> None:
    assert [cell(v) for v in (1, "a", True, 0.1, float("nan"), 1e-300)] == [
        "1",
        "a",
        "True",
        "0.1",
        "nan",
        "1e-300",
    ]
    assert cell(np.float64(2.5)) == "2.5" and cell(np.int64(3)) == "3"
    text = series_text(["t [s]", "v [m/s]"], [np.array([0.0, 0.001]), np.array([1 / 3, 2e-9])])
    assert text == "t [s],v [m/s]\n0,0.333333333\n0.001,2e-09\n"


def test_a_table_holds_each_value_as_its_cell(tmp_path: Path) -> None:
    """write_csv formats float columns at once: the cells are still :func:`cell`'s."""
    floats = np.array([0.1, -0.0, np.nan, -np.inf, 1e16, 1e-5, 123456789012345.6, 1 / 3])
    columns = [
        floats,
        floats.astype(np.float32),
        np.arange(8),
        np.arange(8) % 2 == 0,
        np.array(["a,b", 'say "x"', "", "c"] * 2),
        np.array([1.5, "x", 2, np.float32(0.1)] * 2, dtype=object),
    ]
    header = ["f [m]", "f32 [m]", "i [-]", "b [-]", "s [-]", "o [-]"]
    path = write_csv(tmp_path / "t.csv", header, columns)
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == header
    assert rows[1:] == [[cell(value) for value in row] for row in zip(*columns, strict=True)]
