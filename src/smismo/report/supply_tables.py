"""The supply's table: where the energy of runs on a supply of their own went."""

from __future__ import annotations

import math
from collections.abc import Sequence

from smismo.simulation import SimulationResult
from smismo.units import BAR, KILOJOULE

__all__ = ["supply_table"]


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
