"""Test-bench records of a real axis: what was commanded, what was measured, in SI units.

A record is a CSV file with a header row, or a MATLAB ``.mat`` file with one variable per
column (SI units). Its columns:

==========  ========================================  ===========  =====================
column      what                                      dimension    e.g. header
==========  ========================================  ===========  =====================
``time``    sample time stamps, strictly increasing   time         ``time [ms]``
``x_vp``    piston-side valve command sent            opening      ``x_vp [%]``
``x_vr``    rod-side valve command sent               opening      ``x_vr [-]``
``x_p``     piston position from the cap end          length       ``x_p [mm]``
``p_p``     piston-side chamber pressure, gauge       pressure     ``p_p [bar]``
``p_r``     rod-side chamber pressure, gauge          pressure     ``p_r [bar]``
``v``       piston velocity (optional)                velocity     ``v [mm/s]``
``F_ext``   external force (optional)                 force        ``F_ext [kN]``
==========  ========================================  ===========  =====================

A unit in brackets after a name is honoured (any of :data:`smismo.units.DIMENSIONS` for
the column's dimension, ``-`` or ``1`` for a command as a fraction, ``%``); a column
without one is SI. Sampling need not be uniform: a step longer than :data:`GAP_FACTOR`
times the typical one is a gap, where the record falls into segments (each simulated
from its own measured start). Refused, each with a one-line :class:`RecordError` naming
the file and what is wrong: a missing or unknown column, a unit that is not one of the
column's, a cell that is no finite number (an empty cell, NaN), a time that does not
increase, fewer than :data:`MIN_SAMPLES` samples.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.config import read_text
from smismo.errors import ConfigError
from smismo.units import DIMENSIONS

__all__ = [
    "COLUMNS",
    "GAP_FACTOR",
    "MIN_SAMPLES",
    "REQUIRED",
    "Record",
    "RecordError",
    "column_unit",
    "read_record",
    "record_from_columns",
]

COLUMNS = {
    "time": "time",
    "x_vp": "opening",
    "x_vr": "opening",
    "x_p": "length",
    "p_p": "pressure",
    "p_r": "pressure",
    "v": "velocity",
    "F_ext": "force",
}
"""Each column a record may have, and its dimension."""
REQUIRED = ("time", "x_vp", "x_vr", "x_p", "p_p", "p_r")
"""The columns every record has; ``v`` and ``F_ext`` are optional."""
SI = {"time": "s", "opening": "1", "length": "m", "pressure": "Pa", "velocity": "m/s",
      "force": "N"}  # fmt: skip
"""The SI unit of each dimension, as a header may name it."""
GAP_FACTOR = 5.0
"""A time step longer than this many times the median step is a gap."""
MIN_SAMPLES = 10
"""The fewest samples a record may have."""

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


class RecordError(ConfigError):
    """A record that cannot be read (a file, column, unit or value that is not one)."""


def column_unit(header: str, source: str) -> tuple[str, float]:
    """The column a header names and the factor from its unit to SI.

    >>> column_unit("p_p [bar]", "log.csv")
    ('p_p', 100000.0)
    >>> column_unit("x_vp [%]", "log.csv")
    ('x_vp', 0.01)
    """
    match = _HEADER.match(header)
    if match is None:
        raise RecordError(f"{source}: column {header!r} is not 'name' or 'name [unit]'")
    name, unit = match.group(1), match.group(2)
    if name not in COLUMNS:
        raise RecordError(f"{source}: unknown column {name!r} (allowed: {', '.join(COLUMNS)})")
    dimension = COLUMNS[name]
    units = {SI[dimension]: 1.0, **DIMENSIONS[dimension]}
    if dimension == "opening":
        units.update({"-": 1.0, "1": 1.0})
    if unit is None:
        return name, 1.0
    if unit not in units:
        raise RecordError(
            f"{source}: column {header!r}: {unit!r} is not a unit of a {dimension} "
            f"(allowed: {', '.join(units)})"
        )
    return name, units[unit]


@dataclass(frozen=True, slots=True)
class Record:
    """A record in SI units, one row per sample.

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s], strictly increasing.
    commands : ndarray, shape (N, 2)
        ``[x_vp, x_vr]`` as sent [-].
    position, piston_pressure, rod_pressure : ndarray, shape (N,)
        ``x_p`` [m], ``p_p`` and ``p_r`` [Pa, gauge].
    velocity : ndarray, shape (N,), optional
        ``v`` [m/s], if measured.
    force : ndarray, shape (N,), optional
        ``F_ext`` [N], if logged.
    source : str
        Where it was read.
    """

    time: NDArray[np.float64]
    commands: NDArray[np.float64]
    position: NDArray[np.float64]
    piston_pressure: NDArray[np.float64]
    rod_pressure: NDArray[np.float64]
    velocity: NDArray[np.float64] | None = None
    force: NDArray[np.float64] | None = None
    source: str = "<record>"

    @property
    def samples(self) -> int:
        """Number of samples N."""
        return int(self.time.size)

    @property
    def duration(self) -> float:
        """From the first sample to the last [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def typical_step(self) -> float:
        """The median time step [s]."""
        return float(np.median(np.diff(self.time)))

    def segments(self) -> list[slice]:
        """The runs of samples between gaps (:data:`GAP_FACTOR`), in order."""
        steps = np.diff(self.time)
        breaks = np.flatnonzero(steps > GAP_FACTOR * self.typical_step) + 1
        edges = [0, *breaks.tolist(), self.samples]
        return [slice(a, b) for a, b in itertools.pairwise(edges)]

    def measured(self) -> NDArray[np.float64]:
        """``[x_p, v, p_p, p_r]`` per sample, shape (N, 4); ``v`` NaN where not measured."""
        velocity = self.velocity if self.velocity is not None else np.full(self.samples, np.nan)
        return np.column_stack([self.position, velocity, self.piston_pressure, self.rod_pressure])


def record_from_columns(
    columns: dict[str, NDArray[np.float64]],
    source: str = "<record>",
    lines: Sequence[int] | None = None,
) -> Record:
    """A record from SI columns by name (see the module notes), checked.

    Raises
    ------
    RecordError
        If a required column is missing, a value is no finite number, the time does not
        increase, or there are too few samples.
    """
    missing = [name for name in REQUIRED if name not in columns]
    if missing:
        raise RecordError(
            f"{source}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"(a record has {', '.join(REQUIRED)}, and optionally v, F_ext)"
        )
    unknown = [name for name in columns if name not in COLUMNS]
    if unknown:
        allowed = ", ".join(COLUMNS)
        raise RecordError(f"{source}: unknown column {unknown[0]!r} (allowed: {allowed})")
    arrays = {name: np.asarray(values, dtype=float).ravel() for name, values in columns.items()}
    lengths = {values.size for values in arrays.values()}
    if len(lengths) != 1:
        raise RecordError(f"{source}: the columns have different lengths {sorted(lengths)}")
    count = lengths.pop()
    if count < MIN_SAMPLES:
        raise RecordError(f"{source}: {count} samples: a record needs at least {MIN_SAMPLES}")

    def where(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"sample {k + 1}"

    for name, values in arrays.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise RecordError(
                f"{source}: {where(int(bad[0]))}: {name} is {float(values[bad[0]]):g}, not a "
                f"finite number ({bad.size} such sample{'s' if bad.size > 1 else ''})"
            )
    steps = np.diff(arrays["time"])
    backwards = np.flatnonzero(steps <= 0.0)
    if backwards.size:
        k = int(backwards[0]) + 1
        raise RecordError(
            f"{source}: {where(k)}: time {arrays['time'][k]:g} s does not increase (the "
            f"sample before is at {arrays['time'][k - 1]:g} s)"
        )
    return Record(
        time=arrays["time"],
        commands=np.column_stack([arrays["x_vp"], arrays["x_vr"]]),
        position=arrays["x_p"],
        piston_pressure=arrays["p_p"],
        rod_pressure=arrays["p_r"],
        velocity=arrays.get("v"),
        force=arrays.get("F_ext"),
        source=source,
    )


def read_record(path: str | os.PathLike[str]) -> Record:
    """Read a record: a CSV with a header row, or a ``.mat`` file (SI), checked.

    Raises
    ------
    RecordError
        See :func:`record_from_columns` and :func:`column_unit`; also a file that is
        missing, not text, not CSV or not a MATLAB file.
    """
    source = str(path)
    if Path(path).suffix.lower() == ".mat":
        return record_from_columns(_mat_columns(Path(path)), source)
    try:
        text = read_text(path, "record")
    except RecordError:
        raise
    except ConfigError as error:
        raise RecordError(str(error)) from None
    columns, lines = _csv_columns(text.removeprefix("\ufeff"), source)  # Excel's BOM
    return record_from_columns(columns, source, lines)


def _csv_columns(text: str, source: str) -> tuple[dict[str, NDArray[np.float64]], list[int]]:
    """The columns of a CSV record in SI, and the file line of each sample."""
    reader = csv.reader(io.StringIO(text))
    rows: list[tuple[int, list[str]]] = []
    for row in reader:
        if any(cell.strip() for cell in row):
            rows.append((reader.line_num, row))
    if not rows:
        raise RecordError(f"{source}: empty (a record has a header row, then one row per sample)")
    header, body = rows[0][1], rows[1:]
    parsed = [column_unit(name, source) for name in header]
    names = [name for name, _ in parsed]
    for name in names:
        if names.count(name) > 1:
            raise RecordError(f"{source}: column {name!r} appears twice")
    values = np.empty((len(body), len(header)))
    for index, (line, row) in enumerate(body):
        if len(row) != len(header):
            count = len(header)
            raise RecordError(f"{source}: line {line} has {len(row)} cells, the header {count}")
        for k, cell in enumerate(row):
            try:
                values[index, k] = float(cell)
            except ValueError:
                raise RecordError(
                    f"{source}: line {line}: {names[k]} is {cell.strip()!r}, not a number"
                ) from None
    columns = {name: values[:, k] * factor for k, (name, factor) in enumerate(parsed)}
    return columns, [line for line, _ in body]


def _mat_columns(path: Path) -> dict[str, NDArray[np.float64]]:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    source = str(path)
    if not path.is_file():
        raise RecordError(f"{source}: no such record")
    try:
        content = loadmat(str(path), squeeze_me=True)
    except NotImplementedError:
        raise RecordError(
            f"{source}: a MATLAB v7.3 (HDF5) file, which smismo does not read: save it with "
            "save(..., '-v7')"
        ) from None
    except (MatReadError, ValueError, OSError, TypeError) as error:
        raise RecordError(f"{source}: not a MATLAB .mat file ({error})") from None
    columns: dict[str, NDArray[np.float64]] = {}
    for name, value in content.items():
        if name.startswith("__"):
            continue
        column, factor = column_unit(name, source)
        array = np.asarray(value)
        if array.dtype.kind not in "fiu" or array.ndim > 1:  # no text, bool or complex
            raise RecordError(f"{source}: variable {name!r} is not a numeric vector")
        columns[column] = array.astype(float) * factor
    return columns
