"""Test-bench records: CSV with units in the headers or .mat, read into SI and checked."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from smismo.identify import RecordError, read_record, record_from_columns

RNG = np.random.default_rng(14)
N = 400
TIME = np.cumsum(np.full(N, 1e-3)) - 1e-3
SI = {
    "time": TIME,
    "x_vp": 0.3 + 0.1 * np.sin(7 * TIME),
    "x_vr": 0.5 - 0.1 * np.sin(5 * TIME),
    "x_p": 0.9 + 0.03 * TIME,
    "p_p": 77.7e5 + 1e5 * RNG.normal(size=N),
    "p_r": 20e5 + 1e5 * RNG.normal(size=N),
    "v": 0.03 + 1e-3 * RNG.normal(size=N),
    "F_ext": np.full(N, 100e3),
}
UNITS = {"time": ("ms", 1e3), "x_vp": ("%", 100.0), "x_vr": ("-", 1.0), "x_p": ("mm", 1e3),
         "p_p": ("bar", 1e-5), "p_r": ("bar", 1e-5), "v": ("mm/s", 1e3),
         "F_ext": ("kN", 1e-3)}  # fmt: skip


def _csv(path: Path, columns: dict[str, np.ndarray], units: bool = False) -> Path:
    names = list(columns)
    header = [f"{n} [{UNITS[n][0]}]" if units else n for n in names]
    scale = [UNITS[n][1] if units else 1.0 for n in names]
    rows = [",".join(header)]
    for k in range(len(columns["time"])):
        rows.append(
            ",".join(repr(float(columns[n][k] * f)) for n, f in zip(names, scale, strict=True))
        )
    path.write_text("\n".join(rows) + "\n")
    return path


def _same(one: np.ndarray | None, other: np.ndarray | None) -> None:
    assert one is not None and other is not None
    np.testing.assert_allclose(one, other, rtol=1e-12, atol=0)


def test_units_in_the_headers_and_a_mat_file_give_the_si_record(tmp_path: Path) -> None:
    si = read_record(_csv(tmp_path / "si.csv", SI))
    units = read_record(_csv(tmp_path / "units.csv", SI, units=True))
    savemat(tmp_path / "record.mat", SI)
    mat = read_record(tmp_path / "record.mat")
    for other in (units, mat):
        for field in ("time", "commands", "position", "piston_pressure", "rod_pressure",
                      "velocity", "force"):  # fmt: skip
            _same(getattr(si, field), getattr(other, field))
    assert si.samples == N and si.duration == pytest.approx(0.399)
    assert si.typical_step == pytest.approx(1e-3)
    np.testing.assert_array_equal(si.measured()[:, 2], si.piston_pressure)


def test_velocity_and_force_are_optional(tmp_path: Path) -> None:
    columns = {k: v for k, v in SI.items() if k not in ("v", "F_ext")}
    record = read_record(_csv(tmp_path / "r.csv", columns))
    assert record.velocity is None and record.force is None
    assert np.isnan(record.measured()[:, 1]).all()


def test_uneven_sampling_is_kept_and_gaps_split_the_record() -> None:
    time = np.concatenate([np.arange(100) * 1e-3, 0.2 + np.arange(100) * 1.1e-3])
    jitter = time + RNG.uniform(0, 2e-4, size=time.size)
    columns = {**{k: v[:200] for k, v in SI.items()}, "time": jitter}
    record = record_from_columns(columns)
    assert [(s.start, s.stop) for s in record.segments()] == [(0, 100), (100, 200)]
    np.testing.assert_array_equal(record.time, jitter)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "r.csv"
    path.write_text(text)
    return path


def _lines(columns: dict[str, np.ndarray], header: list[str] | None = None) -> list[str]:
    names = list(columns)
    rows = [",".join(header or names)]
    rows += [",".join(repr(float(columns[n][k])) for n in names) for k in range(20)]
    return rows


BASE = {k: v[:20] for k, v in SI.items() if k != "F_ext"}


def _cell(rows: list[str], row: int, column: int, value: str) -> list[str]:
    cells = rows[row].split(",")
    cells[column] = value
    return [*rows[:row], ",".join(cells), *rows[row + 1 :]]


def _drop_column(rows: list[str], column: int) -> list[str]:
    return [",".join(c for k, c in enumerate(row.split(",")) if k != column) for row in rows]


def _add_column(rows: list[str], name: str, value: str) -> list[str]:
    return [f"{rows[0]},{name}", *(f"{row},{value}" for row in rows[1:])]


def _rename(rows: list[str], old: str, new: str) -> list[str]:
    return [rows[0].replace(old, new, 1), *rows[1:]]


BAD: dict[str, tuple[Callable[[list[str]], list[str]], str]] = {
    "missing": (lambda r: _drop_column(r, 2), "missing column x_vr"),
    "unknown": (lambda r: _add_column(r, "temperature", "40"), "unknown column 'temperature'"),
    "psi": (lambda r: _rename(r, "p_p", "p_p [psi]"), "'psi' is not a unit of a pressure"),
    "fortnight": (lambda r: _rename(r, "time", "time [fortnight]"), "not a unit of a time"),
    "bracket": (lambda r: _rename(r, "p_r", "p_r [bar"), "is not 'name' or 'name [unit]'"),
    "backwards": (lambda r: [*r[:5], r[4], *r[6:]], "does not increase"),
    "nan": (lambda r: _cell(r, 3, 4, "nan"), "not a finite number"),
    "empty-cell": (lambda r: _cell(r, 3, 4, ""), "not a number"),
    "ragged": (lambda r: [*r[:3], r[3] + ",1", *r[4:]], "has 8 cells"),
    "short": (lambda r: r[:5], "4 samples"),
    "twice": (lambda r: _add_column(r, "v", "0"), "appears twice"),
    "empty": (lambda r: [], "empty"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_records_are_refused_in_one_line(name: str, tmp_path: Path) -> None:
    change, message = BAD[name]
    path = _write(tmp_path, "\n".join(change(_lines(BASE))) + "\n")
    with pytest.raises(RecordError, match=re.escape(message)) as caught:
        read_record(path)
    assert "\n" not in str(caught.value) and str(path) in str(caught.value)


def test_files_that_are_no_record(tmp_path: Path) -> None:
    with pytest.raises(RecordError, match="no such"):
        read_record(tmp_path / "none.csv")
    (tmp_path / "b.csv").write_bytes(bytes(range(256)))
    with pytest.raises(RecordError, match=r"not a record|not UTF-8|NUL"):
        read_record(tmp_path / "b.csv")
    (tmp_path / "b.mat").write_bytes(b"MATLAB? no")
    with pytest.raises(RecordError, match="not a MATLAB"):
        read_record(tmp_path / "b.mat")
    savemat(tmp_path / "text.mat", {**BASE, "x_p": "far"})
    with pytest.raises(RecordError, match="not a numeric vector"):
        read_record(tmp_path / "text.mat")


def test_a_matlab_v73_file_and_an_excel_csv(tmp_path: Path) -> None:
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .".ljust(116)
    (tmp_path / "h5.mat").write_bytes(header + b"\x00" * 8 + b"\x00\x02IM" + b"\x00" * 384)
    with pytest.raises(RecordError, match=r"v7\.3"):
        read_record(tmp_path / "h5.mat")
    bom = "\ufeff" + "\n".join(_lines(BASE)) + "\n"  # Excel writes a byte-order mark
    (tmp_path / "excel.csv").write_text(bom, encoding="utf-8")
    assert read_record(tmp_path / "excel.csv").samples == 20


def test_errors_name_the_file_line(tmp_path: Path) -> None:
    rows = _lines(BASE)
    path = _write(tmp_path, "\n".join([rows[0], "", *_cell(rows, 3, 4, "nan")[1:]]) + "\n")
    with pytest.raises(RecordError, match="line 5: p_p is nan, not a finite number"):
        read_record(path)  # the header, a blank line, then the third sample
