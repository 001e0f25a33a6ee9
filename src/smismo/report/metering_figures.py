"""The map of the independent-metering modes: where each holds a steady motion."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from smismo.analysis.metering import ModeMap
from smismo.report.output import new_figure
from smismo.units import BAR, KILONEWTON

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["metering_map_figure"]


def metering_map_figure(chart: ModeMap, float_curve: tuple[np.ndarray, np.ndarray]) -> Figure:
    """One panel per mode: the (velocity, load force) points it holds, shaded.

    ``float_curve`` is ``(forces [N], velocities [m/s])`` of the float mode
    (:func:`smismo.analysis.metering.float_velocity`), drawn on every panel.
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
