"""The metering modes' table: energy, saving, switching and pressures of runs with modes."""

from __future__ import annotations

import math
from collections.abc import Sequence

from smismo.control.metering_modes import MODE_NAMES
from smismo.simulation import SimulationResult
from smismo.study.savings import mode_summary, saving
from smismo.units import BAR, KILOJOULE, LITRE_PER_MINUTE

__all__ = ["metering_baseline", "metering_table"]

_SHORT = {
    "extension": "extension",
    "retraction": "retraction",
    "high-side regeneration": "high-side regen.",
    "low-side regeneration, extending": "low-side regen. out",
    "low-side regeneration, retracting": "low-side regen. in",
}
"""Each mode's name in the table's rows."""


def metering_baseline(
    result: SimulationResult, results: Sequence[SimulationResult]
) -> SimulationResult | None:
    """The run of the same controller without modes (``lqi`` for ``lqi-modes``)."""
    base = result.controller.rsplit("-", 1)[0]
    for other in results:
        same = other.controller == base and other.anti_windup == result.anti_windup
        if other.mode is None and same:
            return other
    return None


def metering_table(results: Sequence[SimulationResult]) -> tuple[list[str], list[list[str]]]:
    """One column per run with metering modes (none: empty rows).

    Rows: time and pump energy in each mode, the run's pump energy, its saving against
    the same controller run without modes (where that ran too), the oil regenerated, the
    switching, the lowest absolute chamber pressure and the energy balance's residual.
    """
    metered = [r for r in results if r.mode is not None]
    if not metered:
        return ["quantity"], []
    baselines = [metering_baseline(r, results) for r in metered]
    summaries = [mode_summary(r, b) for r, b in zip(metered, baselines, strict=True)]
    used = [m for m in MODE_NAMES if any(m in s.time_in_mode for s in summaries)]
    rows = []
    for mode in used:
        rows.append(
            [
                f"time in {_SHORT[mode]} [s]",
                *(f"{s.time_in_mode.get(mode, 0.0):.2f}" for s in summaries),
            ]
        )
    for mode in used:
        rows.append(
            [
                f"pump energy in {_SHORT[mode]} [kJ]",
                *(
                    f"{s.energy[mode].pump / KILOJOULE:.1f}" if mode in s.energy else "0.0"
                    for s in summaries
                ),
            ]
        )
    savings = []
    for result, baseline in zip(metered, baselines, strict=True):
        value = math.nan if baseline is None else saving(result, baseline)
        savings.append("n/a" if math.isnan(value) else f"{100 * value:.1f}")
    rows += [
        ["pump energy [kJ]", *(f"{s.total.pump / KILOJOULE:.1f}" for s in summaries)],
        ["saving against the same controller without modes [%]", *savings],
        [
            "oil regenerated into the supply line [l]",
            *(f"{1e3 * s.volumes['supply_regenerated']:.2f}" for s in summaries),
        ],
        [
            "oil drawn from the tank line [l]",
            *(f"{1e3 * s.volumes['tank_drawn']:.2f}" for s in summaries),
        ],
        ["switches [-]", *(str(s.switching.count) for s in summaries)],
        [
            "most switches in one second [-]",
            *(str(s.switching.most_in_a_second) for s in summaries),
        ],
        [
            "largest command jump at a switch [-]",
            *(f"{s.switching.largest_command_jump:.2f}" for s in summaries),
        ],
        [
            "largest valve flow jump at a switch of one direction [l/min]",
            *(_per_minute(s.switching.largest_flow_jump) for s in summaries),
        ],
        [
            f"largest velocity error within {1e3 * summaries[0].switching.window:g} ms of a "
            "switch away from reference steps [mm/s]",
            *(_millimetres(s.switching.largest_deviation) for s in summaries),
        ],
        [
            "the same without modes [mm/s]",
            *(_millimetres(s.switching.baseline_deviation) for s in summaries),
        ],
        [
            "lowest absolute chamber pressure [bar]",
            *(f"{s.lowest_absolute_pressure / BAR:.2f}" for s in summaries),
        ],
        [
            "energy balance residual, largest of run and modes [% of pump]",
            *(f"{100 * s.residual_share:.4f}" for s in summaries),
        ],
    ]
    return ["quantity", *(s.label for s in summaries)], rows


def _per_minute(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value / LITRE_PER_MINUTE:.2f}"


def _millimetres(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{1e3 * value:.1f}"
