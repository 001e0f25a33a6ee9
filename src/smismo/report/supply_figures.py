"""Figures of a machine's duty cycle on its supplies: velocities, pressures, shaft power."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from smismo.report.output import moving_mean, new_figure
from smismo.study.supplies import SupplyRun
from smismo.units import BAR, KILOWATT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["supply_cycle_figure"]

_MEAN_TIME = 0.1
"""The shaft power is shown as its mean over this time [s] (the noise the valves pass
makes it swing sample by sample)."""


def supply_cycle_figure(runs: Sequence[SupplyRun], machine: str) -> Figure:
    """Each axis' velocity, then the supply pressure and the shaft power of every run."""
    names = list(runs[0].result.axes)
    figure, axes = new_figure(len(names) + 2, 1, width=8.5, height=2.4 * (len(names) + 2))
    t = runs[0].result.time
    width = max(
        1, min(t.size, round(_MEAN_TIME / runs[0].result.axes[names[0]].scenario.sample_time))
    )
    for axis, name in zip(axes[: len(names), 0], names, strict=True):
        first = runs[0].result.axes[name]
        axis.plot(t, 1e3 * first.velocity_reference, "k--", lw=1, label="reference")
        for run in runs:
            axis.plot(t, 1e3 * run.result.axes[name].velocity, lw=0.8, label=run.label)
        axis.set(ylabel=f"{name}: v [mm/s]")
    pressure, power = axes[-2, 0], axes[-1, 0]
    for run in runs:
        pressure.plot(t, run.result.supply_pressure / BAR, lw=0.8, label=run.label)
        shaft = moving_mean(run.result.mean_power("shaft"), width)
        power.plot(t, shaft / KILOWATT, lw=0.8, label=run.label)
    pressure.set(ylabel="supply pressure p_s [bar]")
    power.set(ylabel=f"shaft power [kW], {1e3 * _MEAN_TIME:g} ms mean", xlabel="time t [s]")
    for axis in axes[:, 0]:
        axis.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=6, loc="best", ncols=2)
    figure.suptitle(f"The {machine} on its supplies")
    return figure
