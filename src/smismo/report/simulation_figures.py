"""Figures of closed-loop runs (thesis figures 7.4-7.54): one run, or several compared."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from smismo.report.output import new_figure
from smismo.simulate import SimulationResult
from smismo.units import BAR, KILONEWTON

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["comparison_figures", "run_figure"]


def _grid(axes: Iterable[Axes]) -> None:
    for axis in axes:
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7, loc="best")


def run_figure(result: SimulationResult) -> Figure:
    """Velocity, pressures, valve openings and load of one run against time."""
    figure, axes = new_figure(5, 1, width=8.0, height=10.0)
    velocity, piston, rod, openings, load = axes[:, 0]
    t = result.time
    velocity.plot(t, result.velocity_reference, "k--", lw=1, label="reference")
    velocity.plot(t, result.velocity, label="velocity v")
    velocity.set(ylabel="velocity [m/s]")
    piston.plot(t, result.piston_pressure / BAR, label="p_p")
    if result.controller.startswith("lqg"):
        piston.plot(t, result.estimate[:, 1] / BAR, ":", label="p_p estimate")
    piston.set(ylabel="piston pressure [bar]")
    rod.plot(t, result.rod_pressure_reference / BAR, "k--", lw=1, label="reference")
    rod.plot(t, result.rod_pressure / BAR, label="p_r")
    rod.set(ylabel="rod pressure [bar]")
    openings.plot(t, result.openings[:, 0], label="x_vp")
    openings.plot(t, result.openings[:, 1], label="x_vr")
    openings.set(ylabel="valve opening [-]", ylim=(-1.1, 1.1))
    load.plot(t, result.external_force / KILONEWTON, color="C3", label="F_ext")
    load.set(ylabel="external force [kN]", xlabel="time t [s]")
    _grid(axes[:, 0])
    figure.suptitle(
        f"{result.controller.upper()} on the {result.plant} plant: {result.scenario.name}"
    )
    return figure


def comparison_figures(results: Sequence[SimulationResult]) -> dict[str, Figure]:
    """Velocity, pressures and openings of several runs of the same scenario.

    Returns
    -------
    dict of str to Figure
        ``"velocity"`` (with the load and a zoom on the measured step), ``"pressures"``,
        ``"openings"`` (one panel per run).
    """
    first = results[0]
    t = first.time
    figures: dict[str, Figure] = {}

    figure, axes = new_figure(3, 1, width=8.5, height=9.0)
    overview, zoom, load = axes[:, 0]
    for axis in (overview, zoom):
        axis.plot(t, first.velocity_reference, "k--", lw=1, label="reference")
        for result in results:
            axis.plot(t, result.velocity, lw=1, label=result.controller)
        axis.set(ylabel="velocity v [m/s]")
    overview.set(title="Velocity")
    step = first.scenario.measured_step
    if step is not None:
        zoom.set(
            xlim=(step - 0.2, step + 1.0),
            title=f"Velocity around the step at {step:g} s",
            xlabel="time t [s]",
        )
    load.plot(t, first.external_force / KILONEWTON, color="C3", label="F_ext")
    load.set(ylabel="external force [kN]", xlabel="time t [s]")
    _grid(axes[:, 0])
    figure.suptitle(f"Velocity tracking: {first.scenario.name} ({first.plant} plant)")
    figures["velocity"] = figure

    figure, axes = new_figure(2, 1, width=8.5, height=7.0)
    rod, piston = axes[:, 0]
    rod.plot(t, first.rod_pressure_reference / BAR, "k--", lw=1, label="reference")
    for result in results:
        rod.plot(t, result.rod_pressure / BAR, lw=1, label=result.controller)
        piston.plot(t, result.piston_pressure / BAR, lw=1, label=result.controller)
    rod.set(ylabel="rod pressure p_r [bar]", title="Rod-side pressure")
    piston.set(
        ylabel="piston pressure p_p [bar]", xlabel="time t [s]", title="Piston-side pressure"
    )
    _grid(axes[:, 0])
    figure.suptitle(f"Pressures: {first.scenario.name} ({first.plant} plant)")
    figures["pressures"] = figure

    figure, axes = new_figure(len(results), 1, width=8.5, height=2.0 * len(results) + 1.0)
    for axis, result in zip(axes[:, 0], results, strict=True):
        axis.plot(t, result.openings[:, 0], lw=1, label="x_vp")
        axis.plot(t, result.openings[:, 1], lw=1, label="x_vr")
        axis.set(ylabel="opening [-]", ylim=(-1.1, 1.1), title=result.controller)
    axes[-1, 0].set(xlabel="time t [s]")
    _grid(axes[:, 0])
    figure.suptitle(f"Valve openings: {first.scenario.name} ({first.plant} plant)")
    figures["openings"] = figure
    return figures
