"""Figures of an identification: measured against fitted, residuals, correlations."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from smismo.identify.experiment import Experiment
from smismo.identify.fit import SIGNALS, FitResult
from smismo.identify.records import Record
from smismo.report.output import new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["correlation_figure", "experiment_figure", "fit_figure", "residual_figure"]

_SHOWN = {"x_p": ("mm", 1e3), "v": ("mm/s", 1e3), "p_p": ("bar", 1e-5), "p_r": ("bar", 1e-5)}
"""Each signal's unit on the figures and the factor from SI to it."""
_TITLES = {"x_p": "position x_p", "v": "velocity v", "p_p": "piston-side pressure p_p",
           "p_r": "rod-side pressure p_r"}  # fmt: skip


def fit_figure(record: Record, model: NDArray[np.float64], title: str) -> Figure:
    """Each measured signal with the fitted model's replay over it."""
    measured = record.measured()
    figure, axes = new_figure(4, 1, width=10.0, height=9.0)
    for index, (axis, name) in enumerate(zip(axes[:, 0], SIGNALS, strict=True)):
        unit, factor = _SHOWN[name]
        if np.isfinite(measured[:, index]).any():
            axis.plot(record.time, measured[:, index] * factor, lw=0.8, color="0.55",
                      label="measured")  # fmt: skip
        axis.plot(record.time, model[:, index] * factor, lw=0.9, color="C0", label="model")
        axis.set(ylabel=f"{name} [{unit}]", title=_TITLES[name])
        axis.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set(xlabel="time [s]")
    figure.suptitle(title)
    return figure


def residual_figure(record: Record, model: NDArray[np.float64]) -> Figure:
    """Measured minus model, each signal, with its root mean square."""
    measured = record.measured()
    figure, axes = new_figure(4, 1, width=10.0, height=8.0)
    for index, (axis, name) in enumerate(zip(axes[:, 0], SIGNALS, strict=True)):
        unit, factor = _SHOWN[name]
        error = (measured[:, index] - model[:, index]) * factor
        if np.isfinite(error).any():
            rms = float(np.sqrt(np.nanmean(error**2)))
            axis.plot(record.time, error, lw=0.6, color="C3")
            axis.set(title=f"{_TITLES[name]}: residual, rms {rms:.3g} {unit}")
        else:
            axis.set(title=f"{_TITLES[name]}: not measured")
        axis.set(ylabel=f"{name} [{unit}]")
        axis.grid(True, alpha=0.3)
    axes[-1, 0].set(xlabel="time [s]")
    return figure


def correlation_figure(result: FitResult) -> Figure:
    """The estimates' correlation matrix, each cell labelled."""
    keys = [item.key for item in result.parameters]
    size = max(4.0, 1.1 * len(keys) + 2.5)
    figure, axes = new_figure(width=size + 1.5, height=size)
    axis = axes[0, 0]
    image = axis.imshow(result.correlation, vmin=-1.0, vmax=1.0, cmap="RdBu_r")
    for i in range(len(keys)):
        for j in range(len(keys)):
            value = result.correlation[i, j]
            text = "-" if not np.isfinite(value) else f"{value:+.2f}"
            axis.text(j, i, text, ha="center", va="center", fontsize=8)
    axis.set_xticks(range(len(keys)), keys, rotation=45, ha="right", fontsize=8)
    axis.set_yticks(range(len(keys)), keys, fontsize=8)
    axis.set(title="correlation of the estimates [-]")
    figure.colorbar(image, ax=axis, label="correlation [-]")
    return figure


def experiment_figure(experiment: Experiment, stroke: float, supply: float) -> Figure:
    """The commands of an experiment and the response the configured system predicts."""
    figure, axes = new_figure(3, 1, width=10.0, height=7.5)
    time = experiment.time
    axes[0, 0].plot(time, experiment.commands[:, 0], lw=0.9, label="x_vp")
    axes[0, 0].plot(time, experiment.commands[:, 1], lw=0.9, label="x_vr")
    axes[0, 0].set(ylabel="command [-]", title="valve commands to play")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].plot(time, experiment.predicted[:, 0] * 1e3, lw=0.9, color="C2")
    for limit in (0.0, stroke):
        axes[1, 0].axhline(limit * 1e3, color="0.4", lw=0.8, ls="--")
    axes[1, 0].set(ylabel="x_p [mm]", title="predicted position (dashed: the stroke's ends)")
    axes[2, 0].plot(time, experiment.predicted[:, 2] * 1e-5, lw=0.8, label="p_p")
    axes[2, 0].plot(time, experiment.predicted[:, 3] * 1e-5, lw=0.8, label="p_r")
    axes[2, 0].axhline(supply * 1e-5, color="0.4", lw=0.8, ls="--")
    axes[2, 0].set(ylabel="pressure [bar]", xlabel="time [s]",
                   title="predicted chamber pressures (dashed: supply)")  # fmt: skip
    axes[2, 0].legend(loc="best", fontsize=8)
    for axis in axes[:, 0]:
        axis.grid(True, alpha=0.3)
    return figure
