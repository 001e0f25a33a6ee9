"""Figures of the system analysis (thesis chapter 6), each readable without the code.

Every function takes results of :mod:`smismo.analysis` and returns a matplotlib ``Figure``
with titles, legends and units; :func:`smismo.report.output.save_figure` writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from smismo.analysis.coupling import CouplingMap
from smismo.analysis.steps import StepComparison
from smismo.analysis.stroke import PoleZeroMap, StrokeModes
from smismo.linear import Modes
from smismo.report.output import new_figure
from smismo.units import BAR

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

from matplotlib.colors import LogNorm
from matplotlib.ticker import FuncFormatter, NullLocator

_PLAIN = FuncFormatter(lambda value, _position: f"{value:g}")
"""Log-axis labels as plain numbers (0.1, 1, 10): readable, and faster to draw than
mathtext powers of ten."""


def _plain_log(axis: Axes, *, x: bool = True, y: bool = False) -> None:
    """Plain decade labels and no minor ticks (on wide log axes they cost seconds to lay out)."""
    for on, target in ((x, axis.xaxis), (y, axis.yaxis)):
        if on:
            target.set_major_formatter(_PLAIN)
            target.set_minor_locator(NullLocator())


__all__ = [
    "modes_figure",
    "pole_zero_figure",
    "rga_figure",
    "rga_map_figure",
    "step_figure",
    "supply_poles_figure",
    "svd_figure",
]

_OUTPUT_LABELS = {"v": "v", "p_p": "p_p", "p_r": "p_r"}


def _percent(positions: NDArray[np.float64], stroke: float) -> NDArray[np.float64]:
    return 100.0 * positions / stroke


def modes_figure(results: Sequence[StrokeModes], labels: Sequence[str]) -> Figure:
    """Natural frequencies and damping of the real pole and the complex pair along the stroke.

    The thesis' figures 6.2-6.5 and A.6-A.9: one curve per result (e.g. per velocity).
    """
    figure, axes = new_figure(1, 3, width=11.0, height=4.0)
    real_axis, frequency_axis, damping_axis = axes[0]
    for result, label in zip(results, labels, strict=True):
        x = 100.0 * result.stroke_fraction
        frequency, damping = result.complex_pair()
        real_axis.plot(x, result.real_pole(), label=label)
        frequency_axis.plot(x, frequency, label=label)
        damping_axis.plot(x, damping, label=label)
    real_axis.set(title="Real pole", ylabel="natural frequency ω_n [rad/s]")
    frequency_axis.set(title="Complex poles", ylabel="natural frequency ω_n [rad/s]")
    damping_axis.set(title="Complex poles", ylabel="damping ratio ζ [-]")
    for axis in axes[0]:
        axis.set(xlabel="piston position x_p [% of stroke]", xlim=(0, 100))
        axis.grid(True, alpha=0.3)
    damping_axis.legend(fontsize=8)
    figure.suptitle("Poles of the linear model along the stroke")
    return figure


def _complex_plane(axis: Axes, title: str) -> None:
    """The s-plane's axes: both zero lines, the labels with units, a grid."""
    axis.axvline(0.0, color="k", lw=0.8)
    axis.axhline(0.0, color="k", lw=0.8)
    axis.set(xlabel="real part [rad/s]", ylabel="imaginary part [rad/s]", title=title)
    axis.grid(True, alpha=0.3)


def pole_zero_figure(maps: Sequence[PoleZeroMap]) -> Figure:
    """Poles (x) and zeros (o) of each valve-to-output channel at chosen positions."""
    figure, axes = new_figure(1, 1, width=7.5, height=5.5)
    axis = axes[0, 0]
    colours = _colours(len(maps))
    markers = {"x_vp": "o", "x_vr": "s"}
    for pole_zero, colour in zip(maps, colours, strict=True):
        position = pole_zero.operating_point.position
        axis.plot(
            pole_zero.poles.real,
            pole_zero.poles.imag,
            "x",
            color=colour,
            ms=9,
            mew=2,
            label=f"poles, x_p = {position:.3g} m",
        )
        for (output, valve), zeros in pole_zero.channel_zeros.items():
            if zeros.size:
                axis.plot(
                    zeros.real,
                    zeros.imag,
                    markers[valve],
                    mfc="none",
                    color=colour,
                    label=f"zeros {valve} → {output}, x_p = {position:.3g} m",
                )
    _complex_plane(axis, "Pole-zero map of the valve-to-output channels")
    axis.legend(fontsize=7, loc="best")
    return figure


def supply_poles_figure(poles: dict[str, Modes]) -> Figure:
    """The poles of the axis and its supply line, per supply kind, in the complex plane.

    The real axis is symmetric-log scaled: the line's modes are up to ten times faster
    than the axis' own, and an accumulator's integrator sits near the origin.
    """
    figure, axes = new_figure(1, 1, width=7.5, height=5.5)
    axis = axes[0, 0]
    markers = "ovs^Dx"
    for (kind, found), colour, marker in zip(poles.items(), _colours(len(poles)), markers,
                                             strict=False):  # fmt: skip
        axis.plot(found.poles.real, found.poles.imag, marker, color=colour, mfc="none", ms=8,
                  label=kind)  # fmt: skip
    axis.set_xscale("symlog", linthresh=1.0)
    _complex_plane(axis, "Poles of the axis with its supply line's states")
    axis.legend(fontsize=8, loc="best", title="supply")
    return figure


def rga_figure(couplings: Sequence[CouplingMap]) -> Figure:
    """|RGA| elements and RGA number over frequency at each position (figures 6.9-6.28).

    ``couplings`` are maps of the same positions for different pairings (solid: the first).
    """
    positions = couplings[0].positions
    stroke = couplings[0].system.cylinder.stroke
    figure, axes = new_figure(2, len(positions), width=3.6 * len(positions) + 1.0, height=6.0)
    styles = ["-", "--", ":"]
    for column, position in enumerate(positions):
        gain_axis, number_axis = axes[0, column], axes[1, column]
        for coupling, style in zip(couplings, styles, strict=False):
            pair = ", ".join(coupling.outputs)
            gain_axis.semilogx(
                coupling.omega,
                coupling.diagonal_gain[column],
                style,
                color="C0",
                label=f"diagonal |λ11| [{pair}]",
            )
            gain_axis.semilogx(
                coupling.omega,
                coupling.off_diagonal_gain[column],
                style,
                color="C1",
                label=f"off-diagonal |λ12| [{pair}]",
            )
            number_axis.loglog(
                coupling.omega,
                coupling.rga_number[column],
                style,
                color="C2",
                label=f"RGA number [{pair}]",
            )
        gain_axis.set(
            title=f"x_p = {position:.3g} m ({100 * position / stroke:.0f} % of stroke)",
            ylabel="relative gain |λ| [-]",
        )
        number_axis.set(xlabel="frequency ω [rad/s]", ylabel="RGA number ||RGA − I||_sum [-]")
        for axis in (gain_axis, number_axis):
            axis.grid(True, alpha=0.3)
        _plain_log(gain_axis)
        _plain_log(number_axis, y=True)
    axes[0, -1].legend(fontsize=7)
    axes[1, -1].legend(fontsize=7)
    figure.suptitle("Relative gain array of the valve-to-output plant (inputs x_vp, x_vr)")
    return figure


def rga_map_figure(coupling: CouplingMap) -> Figure:
    """The RGA number over piston position and frequency, as a colour map."""
    figure, axes = new_figure(1, 1, width=7.5, height=5.0)
    axis = axes[0, 0]
    x = _percent(coupling.positions, coupling.system.cylinder.stroke)
    values = np.clip(coupling.rga_number.T, 1e-3, None)
    mesh = axis.pcolormesh(
        x,
        coupling.omega,
        values,
        shading="nearest",
        norm=LogNorm(vmin=max(values.min(), 1e-2), vmax=values.max()),
        rasterized=True,  # a 100 000-cell mesh as vectors would make a 20 MB SVG
    )
    axis.set(
        yscale="log",
        xlabel="piston position x_p [% of stroke]",
        ylabel="frequency ω [rad/s]",
        title=f"RGA number of the [{', '.join(coupling.outputs)}] plant",
    )
    _plain_log(axis, x=False, y=True)
    figure.colorbar(mesh, ax=axis, label="RGA number [-]")
    return figure


def svd_figure(couplings: Sequence[CouplingMap]) -> Figure:
    """Largest and smallest singular values and the condition number over frequency (6.29)."""
    positions = couplings[0].positions
    figure, axes = new_figure(2, len(positions), width=3.6 * len(positions) + 1.0, height=6.0)
    for column, position in enumerate(positions):
        sigma_axis, condition_axis = axes[0, column], axes[1, column]
        for index, coupling in enumerate(couplings):
            pair = ", ".join(coupling.outputs)
            sigma = coupling.singular_values[column]
            colour = f"C{index}"
            sigma_axis.loglog(
                coupling.omega, sigma[:, 0], "-", color=colour, label=f"σ_max [{pair}]"
            )
            sigma_axis.loglog(
                coupling.omega, sigma[:, -1], "--", color=colour, label=f"σ_min [{pair}]"
            )
            condition_axis.loglog(
                coupling.omega, coupling.condition_number[column], color=colour, label=f"γ [{pair}]"
            )
        sigma_axis.set(
            title=f"x_p = {position:.3g} m", ylabel=f"singular value σ [{_gain_unit(couplings[0])}]"
        )
        condition_axis.set(xlabel="frequency ω [rad/s]", ylabel="condition number γ [-]")
        for axis in (sigma_axis, condition_axis):
            axis.grid(True, alpha=0.3)
            _plain_log(axis, y=True)
    axes[0, -1].legend(fontsize=7)
    axes[1, -1].legend(fontsize=7)
    figure.suptitle("Singular values of the valve-to-output plant")
    return figure


def _gain_unit(coupling: CouplingMap) -> str:
    return "SI / unit opening" if np.all(coupling.output_scale == 1.0) else "-"


def step_figure(comparison: StepComparison) -> Figure:
    """Command, velocity and both pressures of the linear and the nonlinear model."""
    figure, axes = new_figure(4, 1, width=7.5, height=8.0)
    time = comparison.time
    run, linear = comparison.nonlinear, comparison.linear_state
    command_axis, velocity_axis, piston_axis, rod_axis = axes[:, 0]
    command_axis.plot(time, run.command[:, 0], label="x_vp")
    command_axis.plot(time, run.command[:, 1], label="x_vr")
    command_axis.set(ylabel="valve command [-]")
    velocity_axis.plot(time, run.velocity, label="nonlinear")
    velocity_axis.plot(time, linear[:, 1], "--", label="linear")
    velocity_axis.set(ylabel="velocity v [m/s]")
    piston_axis.plot(time, run.piston_pressure / BAR, label="nonlinear")
    piston_axis.plot(time, linear[:, 2] / BAR, "--", label="linear")
    piston_axis.set(ylabel="piston pressure p_p [bar]")
    rod_axis.plot(time, run.rod_pressure / BAR, label="nonlinear")
    rod_axis.plot(time, linear[:, 3] / BAR, "--", label="linear")
    rod_axis.set(ylabel="rod pressure p_r [bar]", xlabel="time t [s]")
    for axis in axes[:, 0]:
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8, loc="best")
    figure.suptitle(
        f"Step of {comparison.valve}: linear against nonlinear model, "
        f"x_p = {comparison.operating_point.position:.3g} m"
    )
    return figure


def _colours(count: int) -> list[str]:
    return [f"C{i % 10}" for i in range(count)]
