"""The map of the independent-metering modes: where each holds a steady motion."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from smismo.analysis.mode_ranges import ModeMap
from smismo.control.metering_modes import MODE_NAMES
from smismo.metrics import power_flows
from smismo.report.output import moving_mean, new_figure, window
from smismo.simulation import SimulationResult
from smismo.units import BAR, KILONEWTON, KILOWATT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["metering_map_figure", "mode_timeline_figure"]


def metering_map_figure(chart: ModeMap, float_curve: tuple[np.ndarray, np.ndarray]) -> Figure:
    """One panel per mode: the (velocity, load force) points it holds, shaded.

    ``float_curve`` is ``(forces [N], velocities [m/s])`` of the float mode
    (:func:`smismo.analysis.mode_ranges.float_velocity`), drawn on every panel.
    """
    names = list(chart.holds)
    figure, axes = new_figure(1, len(names), width=3.2 * len(names), height=3.6)
    v = 1e3 * chart.velocities
    f = chart.forces / KILONEWTON
    for axis, name in zip(axes[0], names, strict=True):
        axis.contourf(v, f, chart.holds[name].astype(float), levels=[0.5, 1.5], colors=["C0"],
                      alpha=0.35)  # fmt: skip
        axis.contour(v, f, chart.holds[name].astype(float), levels=[0.5], colors=["C0"])
        axis.plot(1e3 * float_curve[1], float_curve[0] / KILONEWTON, color="C3", lw=1.0,
                  label="float (both to tank)")  # fmt: skip
        axis.axhline(0.0, color="0.6", lw=0.6)
        axis.axvline(0.0, color="0.6", lw=0.6)
        axis.set(title=name, xlabel="velocity v [mm/s]")
        axis.grid(True, alpha=0.3)
    axes[0][0].set(ylabel="external load F_ext [kN] (opposing extension)")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    figure.suptitle(
        "Steady motions each metering mode holds (valves within full opening, pressures "
        f"{chart.margin / BAR:g} bar above cavitation, at most the supply + 10 %)",
        fontsize=9,
    )
    return figure


_MEAN_TIME = 0.1
"""The pump power is shown as its mean over this time [s] (with 10 % sensor noise the
valves pass the noise: sample by sample the power swings over its whole range)."""


def mode_timeline_figure(result: SimulationResult, baseline: SimulationResult | None) -> Figure:
    """A run with metering modes against time: velocity, mode, pressures, pump power.

    ``baseline``: the same scenario without modes (the thesis' fixed 20 bar), drawn
    beside it in the velocity and power panels.
    """
    if result.mode is None:
        raise ValueError(f"{result.label} ran without metering modes")
    figure, axes = new_figure(4, 1, width=8.5, height=10.5)
    velocity, mode, pressure, power = axes[:, 0]
    t = result.time
    width = window(_MEAN_TIME, result.scenario.sample_time, t.size)
    velocity.plot(t, 1e3 * result.velocity_reference, "k--", lw=1, label="reference")
    if baseline is not None:
        velocity.plot(t, 1e3 * baseline.velocity, lw=0.8, color="0.55", label=baseline.label)
    velocity.plot(t, 1e3 * result.velocity, lw=1, label=result.label)
    velocity.set(ylabel="velocity v [mm/s]")
    mode.step(t, result.mode, where="post", color="C2")
    mode.set(ylabel="metering mode", yticks=range(len(MODE_NAMES)), yticklabels=MODE_NAMES,
             ylim=(-0.5, len(MODE_NAMES) - 0.5))  # fmt: skip
    pressure.plot(t, result.piston_pressure / BAR, lw=1, label="p_p")
    pressure.plot(t, result.rod_pressure / BAR, lw=1, label="p_r")
    pressure.plot(t, result.rod_pressure_reference / BAR, "k--", lw=1, label="p_r planned")
    pressure.axhline(result.system.supply.supply_pressure / BAR, color="0.6", lw=0.6)
    pressure.set(ylabel="pressure [bar]")
    for run, style in ((baseline, {"color": "0.55", "lw": 0.8}), (result, {"lw": 1.0})):
        if run is None:
            continue
        flows = power_flows(run.system, run.state, run.openings, run.external_force, None,
                            run.supply_pressure)  # fmt: skip
        power.plot(t, moving_mean(flows["pump"], width) / KILOWATT, label=run.label, **style)
    power.set(ylabel=f"pump power p_s Q_s [kW], {1e3 * _MEAN_TIME:g} ms mean", xlabel="time t [s]")
    for axis in axes[:, 0]:
        axis.grid(True, alpha=0.3)
    for axis in (velocity, pressure, power):
        axis.legend(fontsize=7, loc="best")
    figure.suptitle(f"Metering modes: {result.label} on {result.scenario.name}")
    return figure
