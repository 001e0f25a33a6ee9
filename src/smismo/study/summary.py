"""Summary statistics of a robustness study's table, per controller."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from smismo.simulation.setup import COMPLETED, STATUSES

__all__ = ["StudyTable", "load_table", "summarise_table"]

SUMMARISED = (
    "velocity_rmse",
    "settling_time",
    "saturation_time",
    "energy_pump",
    "rod_pressure_rmse",
    "time_constant",
    "energy_shaft",
)
"""The metrics the summary and the plots show, where the table has them (the shaft's
energy: a study on a supply of its own)."""


@dataclass(frozen=True, slots=True)
class StudyTable:
    """A study's table as columns.

    Attributes
    ----------
    header : list of str
        Column names with units.
    text : dict of str to ndarray
        ``controller``, ``varied`` and ``status`` columns (strings).
    numbers : dict of str to ndarray
        Every other column as floats, keyed by the name without the unit.
    """

    header: list[str]
    text: dict[str, NDArray[np.str_]]
    numbers: dict[str, NDArray[np.float64]]

    @property
    def controllers(self) -> list[str]:
        """Controllers in order of first appearance."""
        return list(dict.fromkeys(self.text["controller"].tolist()))

    def unit(self, name: str) -> str:
        """Unit of column ``name``."""
        for column in self.header:
            if column.split(" [")[0] == name and "[" in column:
                return column.split("[", 1)[1].rstrip("]")
        return "-"


_TEXT = ("controller", "varied", "status")


def load_table(path: str | os.PathLike[str]) -> StudyTable:
    """Read a study's ``results.csv``."""
    with Path(path).open(encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], rows[1:]
    names = [column.split(" [")[0] for column in header]
    columns = list(zip(*body, strict=True)) if body else [() for _ in header]
    text = {n: np.array(c, dtype=str) for n, c in zip(names, columns, strict=True) if n in _TEXT}
    numbers = {
        n: np.array(c, dtype=float) for n, c in zip(names, columns, strict=True) if n not in _TEXT
    }
    return StudyTable(header=header, text=text, numbers=numbers)


def summarise_table(table: StudyTable) -> tuple[list[str], list[list[str]]]:
    """Per controller: runs by status, then mean, standard deviation and 5/50/95 % points.

    Statistics are over the runs that ran to their end
    (:data:`smismo.simulation.setup.COMPLETED`: ``ok`` or outside the pressure range); every
    status (:data:`smismo.simulation.setup.STATUSES`) is counted, none dropped silently.
    """
    header = [
        "controller",
        "runs",
        *STATUSES,
        "metric",
        "mean",
        "std",
        "p5",
        "median",
        "p95",
    ]
    rows = []
    for controller in table.controllers:
        mine = table.text["controller"] == controller
        status = table.text["status"][mine]
        counts = [
            str(int(np.sum(mine))),
            *(str(int(np.sum(status == s))) for s in STATUSES),
        ]
        ran = mine & np.isin(table.text["status"], COMPLETED)
        for metric in (m for m in SUMMARISED if m in table.numbers):
            values = table.numbers[metric][ran]
            values = values[np.isfinite(values)]
            label = f"{metric} [{table.unit(metric)}]"
            if values.size:
                stats = [np.mean(values), np.std(values), *np.percentile(values, [5, 50, 95])]
                rows.append([controller, *counts, label, *(f"{v:.4g}" for v in stats)])
            else:
                rows.append([controller, *counts, label, *(["n/a"] * 5)])
    return header, rows
