"""Figures of a machine's duty cycle on its supplies: velocities, pressures, modes, power."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from smismo.analysis.mode_ranges import MODES, lines_mode
from smismo.report.output import moving_mean, new_figure, window
from smismo.study.supplies import SupplyRun
from smismo.units import BAR, KILOWATT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["supply_cycle_figure", "supply_detail_figure"]

_MEAN_TIME = 0.1
"""The shaft power is shown as its mean over this time [s] (the noise the valves pass
makes it swing sample by sample)."""
_SHARE_TIME = 0.25
"""The modes are shown as their shares of this moving window [s]."""


def supply_cycle_figure(runs: Sequence[SupplyRun], machine: str) -> Figure:
    """Each axis' velocity, then the supply pressure and the shaft power of every run."""
    names = list(runs[0].result.axes)
    figure, axes = new_figure(len(names) + 2, 1, width=8.5, height=2.4 * (len(names) + 2))
    t = runs[0].result.time
    width = window(_MEAN_TIME, runs[0].result.axes[names[0]].scenario.sample_time, t.size)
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


def supply_detail_figure(runs: Sequence[SupplyRun], machine: str) -> Figure:
    """Runs in detail: each axis' chamber pressures, the first run's modes, the power.

    Per axis a panel of its chamber pressures with the supply's (the first run solid, the
    second dashed), and one of the share of time the first run's valves spend in each
    metering mode their lines make (:func:`~smismo.analysis.mode_ranges.lines_mode`),
    over a moving window: a controller whose commands cross zero from sample to sample
    switches lines as often. Then the shaft power and the hydraulic power into the line.
    """
    names = list(runs[0].result.axes)
    panels = 2 * len(names) + 1
    figure, axes = new_figure(panels, 1, width=8.5, height=2.1 * panels)
    t = runs[0].result.time
    sample_time = runs[0].result.axes[names[0]].scenario.sample_time
    width = window(_MEAN_TIME, sample_time, t.size)
    share_width = window(_SHARE_TIME, sample_time, t.size)
    styles = ("-", "--", ":")
    labels = ["held (a valve closed)", *MODES]
    for k, name in enumerate(names):
        pressure, mode = axes[2 * k, 0], axes[2 * k + 1, 0]
        for run, style in zip(runs, styles, strict=False):
            axis_run = run.result.axes[name]
            signals = (
                (axis_run.piston_pressure, "C0", "p_p"),
                (axis_run.rod_pressure, "C1", "p_r"),
                (run.result.supply_pressure, "0.45", "p_s"),
            )
            for signal, colour, symbol in signals:
                pressure.plot(t, signal / BAR, style, color=colour, lw=0.8,
                              label=f"{symbol}, {run.label}")  # fmt: skip
        pressure.set(ylabel=f"{name}: pressure [bar]")
        pressure.legend(fontsize=5.5, loc="upper right", ncols=len(runs))
        first = runs[0].result.axes[name]
        code = lines_mode(first.openings, first.velocity)
        shares = [100.0 * moving_mean((code == m).astype(float), share_width)
                  for m in range(-1, len(MODES))]  # fmt: skip
        mode.stackplot(t, shares, labels=labels, alpha=0.85)
        mode.set(ylabel=f"{name}: mode [% of time]", ylim=(0.0, 100.0))
        mode.legend(fontsize=5.5, loc="upper right", ncols=3,
                    title=f"{runs[0].label}, {1e3 * _SHARE_TIME:g} ms window",
                    title_fontsize=6)  # fmt: skip
    power = axes[-1, 0]
    for run, style in zip(runs, styles, strict=False):
        for flow, colour in (("shaft", "C3"), ("hydraulic", "C2")):
            mean = moving_mean(run.result.mean_power(flow), width)
            power.plot(t, mean / KILOWATT, style, color=colour, lw=0.8,
                       label=f"{flow}, {run.label}")  # fmt: skip
    power.set(ylabel=f"power [kW], {1e3 * _MEAN_TIME:g} ms mean", xlabel="time t [s]")
    power.legend(fontsize=6, loc="best", ncols=len(runs))
    for axis in axes[:, 0]:
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"The {machine}: pressures, modes and power")
    return figure
