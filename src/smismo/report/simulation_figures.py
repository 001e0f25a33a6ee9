"""Figures of closed-loop runs (thesis figures 7.4-7.54): one run, or several compared."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from smismo.report.output import new_figure
from smismo.simulation import SimulationResult
from smismo.units import BAR, KILONEWTON

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "COMPARISON_FIGURES",
    "openings_comparison",
    "pressure_comparison",
    "run_figure",
    "velocity_comparison",
]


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
    if result.estimates:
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
    figure.suptitle(f"{result.label.upper()} on the {result.plant} plant: {result.scenario.name}")
    return figure


_PLOTTED_POINTS = 4000
"""Overview plots show at most this many points per line (the zoom shows every sample)."""


def _stride(result: SimulationResult) -> slice:
    return slice(None, None, max(1, result.time.size // _PLOTTED_POINTS))


def velocity_comparison(results: Sequence[SimulationResult]) -> Figure:
    """Velocity of several runs against the reference, a zoom on the measured step, the load."""
    first = results[0]
    every = _stride(first)
    figure, axes = new_figure(3, 1, width=8.5, height=9.0)
    overview, zoom, load = axes[:, 0]
    overview.plot(
        first.time[every], first.velocity_reference[every], "k--", lw=1, label="reference"
    )
    for result in results:
        overview.plot(result.time[every], result.velocity[every], lw=1, label=result.label)
    overview.set(ylabel="velocity v [m/s]", title="Velocity")
    step = first.scenario.measured_step
    window = (
        slice(None) if step is None else (first.time >= step - 0.2) & (first.time <= step + 1.0)
    )
    zoom.plot(first.time[window], first.velocity_reference[window], "k--", lw=1, label="reference")
    for result in results:
        zoom.plot(result.time[window], result.velocity[window], lw=1, label=result.label)
    zoom.set(
        ylabel="velocity v [m/s]",
        xlabel="time t [s]",
        title="Velocity" if step is None else f"Velocity around the step at {step:g} s",
    )
    load.plot(
        first.time[every], first.external_force[every] / KILONEWTON, color="C3", label="F_ext"
    )
    load.set(ylabel="external force [kN]", xlabel="time t [s]")
    _grid(axes[:, 0])
    figure.suptitle(f"Velocity tracking: {first.scenario.name} ({first.plant} plant)")
    return figure


def pressure_comparison(results: Sequence[SimulationResult]) -> Figure:
    """Rod- and piston-side pressures of several runs."""
    first = results[0]
    every = _stride(first)
    figure, axes = new_figure(2, 1, width=8.5, height=7.0)
    rod, piston = axes[:, 0]
    rod.plot(
        first.time[every], first.rod_pressure_reference[every] / BAR, "k--", lw=1, label="reference"
    )
    for result in results:
        rod.plot(result.time[every], result.rod_pressure[every] / BAR, lw=1, label=result.label)
        piston.plot(
            result.time[every], result.piston_pressure[every] / BAR, lw=1, label=result.label
        )
    rod.set(ylabel="rod pressure p_r [bar]", title="Rod-side pressure")
    piston.set(
        ylabel="piston pressure p_p [bar]", xlabel="time t [s]", title="Piston-side pressure"
    )
    _grid(axes[:, 0])
    figure.suptitle(f"Pressures: {first.scenario.name} ({first.plant} plant)")
    return figure


def openings_comparison(results: Sequence[SimulationResult]) -> Figure:
    """Valve openings of several runs, one panel each."""
    first = results[0]
    every = _stride(first)
    figure, axes = new_figure(len(results), 1, width=8.5, height=2.0 * len(results) + 1.0)
    for axis, result in zip(axes[:, 0], results, strict=True):
        axis.plot(result.time[every], result.openings[every, 0], lw=1, label="x_vp")
        axis.plot(result.time[every], result.openings[every, 1], lw=1, label="x_vr")
        axis.set(ylabel="opening [-]", ylim=(-1.1, 1.1), title=result.label)
    axes[-1, 0].set(xlabel="time t [s]")
    _grid(axes[:, 0])
    figure.suptitle(f"Valve openings: {first.scenario.name} ({first.plant} plant)")
    return figure


COMPARISON_FIGURES = {
    "velocity": velocity_comparison,
    "pressures": pressure_comparison,
    "openings": openings_comparison,
}
"""The comparison figures by name."""
