"""Rank controllers on a Monte Carlo study: the question the thesis set out to answer.

Every controller of a Monte Carlo study runs every draw of the uncertain parameters with
the same noise, so controllers are compared draw by draw (paired). The ranking puts the
controllers whose every draw ran to its end first (held its start and did not diverge:
:data:`smismo.simulation.setup.COMPLETED`), then orders by the mean velocity RMSE; for
each it gives the paired difference to the first-ranked with its 95 % confidence interval
(Student's t over the draws both ran to the end), which says whether two places in the ranking
are told apart by the draws at all.

Examples
--------
>>> import numpy as np
>>> from smismo.study.summary import StudyTable
>>> table = StudyTable(
...     header=["run", "controller", "sample", "status", "velocity_rmse [m/s]"],
...     text={"controller": np.array(["a", "b", "a", "b"]), "status": np.array(["ok"] * 4),
...           "varied": np.array([""] * 4)},
...     numbers={"run": np.arange(4.0), "sample": np.array([0.0, 0.0, 1.0, 1.0]),
...              "velocity_rmse": np.array([0.02, 0.01, 0.03, 0.012])})
>>> [entry.controller for entry in rank_controllers(table)]
['b', 'a']
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from scipy import stats

from smismo.errors import ParameterError
from smismo.simulation.setup import COMPLETED, STATUSES
from smismo.study.summary import StudyTable
from smismo.units import BAR, KILOJOULE

__all__ = ["CONFIDENCE", "Ranked", "rank_controllers", "ranking_table"]

CONFIDENCE = 0.95
"""Confidence level of the paired differences' intervals [-]."""


@dataclass(frozen=True, slots=True)
class Ranked:
    """One controller's place in the ranking.

    Attributes
    ----------
    rank : int
        From 1.
    controller : str
    runs, finished : int
        Draws run, and draws that ran to their end (:data:`~smismo.simulation.setup.COMPLETED`).
    others : tuple of (str, int)
        Its draws' statuses other than ``ok`` and how many had each (those that occur): a
        draw outside the pressure range is finished but counted here.
    velocity_rmse : float
        Mean over the finished draws [m/s].
    velocity_rmse_p95 : float
        95 % point over the finished draws [m/s].
    rod_pressure_rmse : float
        Mean [Pa].
    saturation_time : float
        Mean time at a valve limit [s].
    pump_energy : float
        Mean energy drawn from the supply [J].
    difference : float
        Mean paired difference of the velocity RMSE to the first-ranked [m/s].
    interval : tuple of float
        Its 95 % confidence interval [m/s] (NaN with fewer than two paired draws).
    best_share : float
        Share of the draws every controller finished in which this one had the lowest
        velocity RMSE [-].
    """

    rank: int
    controller: str
    runs: int
    finished: int
    others: tuple[tuple[str, int], ...]
    velocity_rmse: float
    velocity_rmse_p95: float
    rod_pressure_rmse: float
    saturation_time: float
    pump_energy: float
    difference: float
    interval: tuple[float, float]
    best_share: float


def _by_draw(table: StudyTable, controller: str, metric: str) -> dict[int, float]:
    mine = (table.text["controller"] == controller) & np.isin(table.text["status"], COMPLETED)
    draws = table.numbers["sample"][mine].astype(int)
    values = table.numbers[metric][mine]
    return {int(d): float(v) for d, v in zip(draws, values, strict=True) if math.isfinite(v)}


def _others(table: StudyTable, controller: str) -> tuple[tuple[str, int], ...]:
    status = table.text["status"][table.text["controller"] == controller]
    counts = ((s, int(np.sum(status == s))) for s in STATUSES if s != "ok")
    return tuple((s, n) for s, n in counts if n)


def _mean(table: StudyTable, controller: str, metric: str) -> float:
    if metric not in table.numbers:
        return math.nan
    values = list(_by_draw(table, controller, metric).values())
    return float(np.mean(values)) if values else math.nan


def rank_controllers(table: StudyTable) -> list[Ranked]:
    """The controllers of a Monte Carlo table, best first (see the module notes).

    Raises
    ------
    ParameterError
        If the table has no velocity RMSE column or no runs.
    """
    if "velocity_rmse" not in table.numbers or not table.controllers:
        raise ParameterError("a ranking needs a Monte Carlo table with velocity_rmse rows")
    controllers = table.controllers
    velocity = {c: _by_draw(table, c, "velocity_rmse") for c in controllers}
    runs = {c: int(np.sum(table.text["controller"] == c)) for c in controllers}
    order = sorted(
        controllers,
        key=lambda c: (
            -len(velocity[c]) / max(runs[c], 1),
            np.mean(list(velocity[c].values())) if velocity[c] else math.inf,
        ),
    )
    common = set.intersection(*(set(v) for v in velocity.values()))
    winners = [
        min(controllers, key=lambda controller: velocity[controller][draw])
        for draw in sorted(common)
    ]
    first = velocity[order[0]]
    ranked = []
    for rank, controller in enumerate(order, start=1):
        mine = velocity[controller]
        paired = [mine[d] - first[d] for d in sorted(set(mine) & set(first))]
        difference, interval = _paired(paired)
        values = np.array(list(mine.values()))
        ranked.append(
            Ranked(
                rank=rank,
                controller=controller,
                runs=runs[controller],
                finished=len(mine),
                others=_others(table, controller),
                velocity_rmse=float(values.mean()) if values.size else math.nan,
                velocity_rmse_p95=float(np.percentile(values, 95)) if values.size else math.nan,
                rod_pressure_rmse=_mean(table, controller, "rod_pressure_rmse"),
                saturation_time=_mean(table, controller, "saturation_time"),
                pump_energy=_mean(table, controller, "energy_pump"),
                difference=difference,
                interval=interval,
                best_share=winners.count(controller) / len(winners) if winners else math.nan,
            )
        )
    return ranked


def _paired(differences: list[float]) -> tuple[float, tuple[float, float]]:
    if not differences:
        return math.nan, (math.nan, math.nan)
    values = np.array(differences)
    mean = float(values.mean())
    if values.size < 2:
        return mean, (math.nan, math.nan)
    half = float(
        stats.t.ppf(0.5 + CONFIDENCE / 2, values.size - 1)
        * values.std(ddof=1)
        / math.sqrt(values.size)
    )
    return mean, (mean - half, mean + half)


def ranking_table(ranked: list[Ranked]) -> tuple[list[str], list[list[str]]]:
    """The ranking as a table, units in the header."""
    header = [
        "rank",
        "controller",
        "draws finished",
        "RMSE v, mean [mm/s]",
        "RMSE v, 95 % point [mm/s]",
        "to first, mean and 95 % CI [mm/s]",
        "lowest RMSE v in [% of draws]",
        "RMSE p_r, mean [bar]",
        "at a valve limit, mean [s]",
        "pump energy, mean [kJ]",
    ]
    rows = []
    for entry in ranked:
        low, high = entry.interval
        to_first = (
            "-"
            if entry.rank == 1
            else f"{1e3 * entry.difference:+.2f} ({1e3 * low:+.2f} to {1e3 * high:+.2f})"
            if math.isfinite(low)
            else f"{1e3 * entry.difference:+.2f}"
        )
        rows.append(
            [
                str(entry.rank),
                entry.controller,
                f"{entry.finished} of {entry.runs}"
                + "".join(f", {n} {status}" for status, n in entry.others),
                f"{1e3 * entry.velocity_rmse:.2f}",
                f"{1e3 * entry.velocity_rmse_p95:.2f}",
                to_first,
                f"{100 * entry.best_share:.0f}",
                f"{entry.rod_pressure_rmse / BAR:.3g}",
                f"{entry.saturation_time:.3g}",
                f"{entry.pump_energy / KILOJOULE:.4g}",
            ]
        )
    return header, rows
