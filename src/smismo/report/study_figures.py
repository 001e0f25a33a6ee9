"""Figures of robustness studies: metric distributions and sensitivity curves."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from smismo.report.output import new_figure
from smismo.simulation.setup import COMPLETED
from smismo.study.summary import SUMMARISED, StudyTable

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["distribution_figure", "sensitivity_figure"]


def distribution_figure(table: StudyTable) -> Figure:
    """Box plots of each summarised metric per controller (the runs that ran to their end)."""
    shown = [metric for metric in SUMMARISED if metric in table.numbers]
    columns = -(-len(shown) // 2)
    figure, axes = new_figure(2, columns, width=4.0 * columns, height=7.0)
    controllers = table.controllers
    for axis in axes.ravel()[len(shown) :]:
        axis.set_visible(False)
    for axis, metric in zip(axes.ravel(), shown, strict=False):
        data = []
        for controller in controllers:
            mine = table.text["controller"] == controller
            chosen = mine & np.isin(table.text["status"], COMPLETED)
            values = table.numbers[metric][chosen]
            data.append(values[np.isfinite(values)])
        axis.boxplot(data, tick_labels=controllers, showfliers=True)
        axis.set(title=metric.replace("_", " "), ylabel=f"{metric} [{table.unit(metric)}]")
        axis.grid(True, alpha=0.3)
    unfinished = ~np.isin(table.text["status"], COMPLETED)
    counts = ", ".join(
        f"{c}: {int(np.sum((table.text['controller'] == c) & unfinished))} not finished"
        for c in controllers
    )
    figure.suptitle(f"Distributions over {len(table.text['status'])} runs ({counts})")
    return figure


def sensitivity_figure(table: StudyTable, metric: str = "velocity_rmse") -> Figure:
    """``metric`` against each varied parameter: a panel per parameter, a line per controller."""
    parameters = [p for p in dict.fromkeys(table.text["varied"].tolist()) if p]
    columns = 3
    rows = max(1, -(-len(parameters) // columns))
    figure, axes = new_figure(rows, columns, width=12.0, height=3.2 * rows + 0.8)
    for axis, parameter in zip(axes.ravel(), parameters, strict=False):
        for controller in table.controllers:
            chosen = (table.text["varied"] == parameter) & (table.text["controller"] == controller)
            x = table.numbers[parameter][chosen]
            y = np.where(
                np.isin(table.text["status"][chosen], COMPLETED),
                table.numbers[metric][chosen],
                np.nan,
            )
            order = np.argsort(x)
            axis.plot(x[order], y[order], "o-", ms=3, label=controller)
        axis.set(
            xlabel=f"{parameter} [{table.unit(parameter)}]",
            ylabel=f"{metric} [{table.unit(metric)}]",
        )
        axis.grid(True, alpha=0.3)
    for axis in axes.ravel()[len(parameters) :]:
        axis.set_visible(False)
    axes.ravel()[0].legend(fontsize=8)
    figure.suptitle(f"Sensitivity of {metric.replace('_', ' ')}: one parameter at a time")
    return figure
