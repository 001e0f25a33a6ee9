"""The supply's tables: where the energy of runs on a supply went, and the supplies compared."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from smismo.simulation import SimulationResult
from smismo.study.supplies import BASELINE, SUPPLY_CASES, SupplyRun
from smismo.units import BAR, KILOJOULE

__all__ = ["supply_comparison_table", "supply_table"]


def supply_table(results: Sequence[SimulationResult]) -> tuple[list[str], list[list[str]]]:
    """One column per run on a supply of its own (none: empty rows).

    Rows: the supply's kind; the energy at the pump's shaft, the pump's losses, the relief
    valve's, what the line stored and what the axes drew [kJ]; the line's lowest and
    highest pressure [bar]; and what the balance from the shaft to the work leaves over, as
    a share of the shaft energy [%].
    """
    fed = [r for r in results if r.supply_energy is not None and r.supply_pressure is not None]
    if not fed:
        return ["quantity"], []
    header = ["quantity", *(r.label for r in fed)]
    energies = [r.supply_energy for r in fed if r.supply_energy is not None]
    pressures = [r.supply_pressure[: r.completed] for r in fed if r.supply_pressure is not None]
    rows = [
        ["supply", *(r.system.supply.kind for r in fed)],
        ["energy at the shaft [kJ]", *(f"{e.shaft / KILOJOULE:.1f}" for e in energies)],
        ["pump losses [kJ]", *(f"{e.pump_loss / KILOJOULE:.1f}" for e in energies)],
        ["relief valve [kJ]", *(f"{e.relief_loss / KILOJOULE:.1f}" for e in energies)],
        ["stored in the line [kJ]", *(f"{e.stored / KILOJOULE:.2f}" for e in energies)],
        [
            "drawn by the axes [kJ]",
            *(f"{sum(e.axes.values()) / KILOJOULE:.1f}" for e in energies),
        ],
        [
            "lowest supply pressure [bar]",
            *(_bar(p.min() if p.size else math.nan) for p in pressures),
        ],
        [
            "highest supply pressure [bar]",
            *(_bar(p.max() if p.size else math.nan) for p in pressures),
        ],
        [
            "balance residual [% of the shaft energy]",
            *(f"{100 * e.residual_share:.1e}" for e in energies),
        ],
    ]
    return header, rows


def _bar(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value / BAR:.1f}"


def supply_comparison_table(runs: Sequence[SupplyRun]) -> tuple[list[str], list[list[str]]]:
    """One column per run of :func:`smismo.study.supplies.supply_comparison`.

    Rows: the energy at the shaft, into the line and through the relief valve [kJ]; each
    axis' velocity RMSE [mm/s]; the lowest supply and chamber pressures [bar]; the
    balance residual [% of the shaft energy]; the energy into the line saved against the
    constant source (which has no shaft) and the shaft energy saved against coupled
    metering on load sensing [%], where those ran.
    """
    header = ["quantity", *(run.label for run in runs)]
    energies = [run.result.energy for run in runs]
    constant = next((run for run in runs if run.case == SUPPLY_CASES[0]), None)
    baseline = next((run for run in runs if run.case == BASELINE), None)
    rows = [
        ["energy at the shaft [kJ]", *(f"{e.shaft / KILOJOULE:.1f}" for e in energies)],
        ["energy into the line [kJ]", *(f"{e.hydraulic / KILOJOULE:.1f}" for e in energies)],
        ["relief valve [kJ]", *(f"{e.relief_loss / KILOJOULE:.1f}" for e in energies)],
    ]
    names = list(runs[0].result.axes) if runs else []
    for name in names:
        rows.append(
            [f"velocity RMSE, {name} [mm/s]", *(_mm(run.velocity_rmse[name]) for run in runs)]
        )
    rows += [
        ["line", *(run.result.line_status for run in runs)],
        [
            "lowest supply pressure [bar]",
            *(_bar(float(np.nanmin(run.result.supply_pressure))) for run in runs),
        ],
        [
            "lowest chamber pressure [bar]",
            *(_bar(min(a.lowest_pressure for a in run.result.axes.values())) for run in runs),
        ],
        [
            "balance residual [% of the shaft energy]",
            *(f"{100 * e.residual_share:.1e}" for e in energies),
        ],
    ]
    if constant is not None:  # the ideal source has no shaft: what enters the line
        theirs = constant.result.energy.hydraulic
        rows.append(
            [
                "energy into the line saved against the constant source [%]",
                *(_saving(run, run.result.energy.hydraulic, constant, theirs) for run in runs),
            ]
        )
    if baseline is not None:
        theirs = baseline.result.energy.shaft
        rows.append(
            [
                "shaft energy saved against coupled metering on load sensing [%]",
                *(_saving(run, run.result.energy.shaft, baseline, theirs) for run in runs),
            ]
        )
    return header, rows


def _mm(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{1e3 * value:.2f}"


def _saved(ours: float, theirs: float) -> str:
    return f"{100 * (1.0 - ours / theirs):.1f}" if theirs > 0 else "n/a"


def _saving(run: SupplyRun, ours: float, other: SupplyRun, theirs: float) -> str:
    """A saving, or n/a where either run stopped early (its energy is a part's)."""
    return _saved(ours, theirs) if run.completed and other.completed else "n/a"
