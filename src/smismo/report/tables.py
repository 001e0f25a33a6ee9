"""Tables as Markdown and CSV (units in every header)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.control.controller import Controller
from smismo.control.margins import LoopMargins, loop_margins
from smismo.control.mpc import PredictiveController
from smismo.report.output import write_csv
from smismo.simulation import SimulationResult
from smismo.study.comparison import RunSummary
from smismo.units import BAR, KILOJOULE

__all__ = [
    "COMPARISON_METRICS",
    "Metric",
    "comparison_table",
    "margins_label",
    "margins_table",
    "markdown_table",
    "step_time_table",
    "write_table",
]


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table (first column left, the others right-aligned)."""
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(
    folder: str | os.PathLike[str], stem: str, header: Sequence[str], rows: Sequence[Sequence[str]]
) -> list[Path]:
    """Write a table as ``stem.md`` and ``stem.csv`` atomically."""
    target = Path(folder)
    columns: list[Sequence[str]] = list(zip(*rows, strict=True)) if rows else [[] for _ in header]
    return [
        write_text_atomic(target / f"{stem}.md", markdown_table(header, rows)),
        write_csv(target / f"{stem}.csv", header, columns),
    ]


@dataclass(frozen=True, slots=True)
class Metric:
    """A row of the comparison table.

    Attributes
    ----------
    key : str
        Its name in the thesis' tables (``smismo/thesis/thesis.json``), or ``""``.
    label : str
        The row's label, unit in brackets.
    value : callable
        Its value of a run's summary, in the label's unit.
    pattern : str
        How the value is written.
    """

    key: str
    label: str
    value: Callable[[RunSummary], float]
    pattern: str


def _energy(name: str) -> Callable[[RunSummary], float]:
    return lambda s: s.energy.as_dict()[name] / KILOJOULE


def _balance(value: Callable[[RunSummary], float]) -> Callable[[RunSummary], float]:
    """A row of the energy balance: not for the linear model, which conserves no energy."""
    return lambda s: math.nan if s.plant == "linear" else value(s)


COMPARISON_METRICS = (
    Metric("e_ss", "e_ss [%]", lambda s: s.step.steady_state_error, "{:.3g}"),
    Metric("", "overshoot [%]", lambda s: s.step.overshoot, "{:.3g}"),
    Metric("", "undershoot [%]", lambda s: s.step.undershoot, "{:.3g}"),
    Metric(
        "overshoot",
        "overshoot, stepinfo's convention [%]",
        lambda s: s.step.overshoot_stepinfo,
        "{:.3g}",
    ),
    Metric(
        "undershoot",
        "undershoot, stepinfo's convention [%]",
        lambda s: s.step.undershoot_stepinfo,
        "{:.3g}",
    ),
    Metric("t_s", "t_s (2 %) [s]", lambda s: s.step.settling_time, "{:.3g}"),
    Metric("t_r", "t_r (10-90 %) [s]", lambda s: s.step.rise_time, "{:.3g}"),
    Metric("tau", "tau (63 %) [s]", lambda s: s.step.time_constant, "{:.3g}"),
    Metric("rmse", "RMSE v [m/s]", lambda s: s.velocity_rmse, "{:.4f}"),
    Metric("", "RMSE p_r [bar]", lambda s: s.rod_pressure_rmse / BAR, "{:.3g}"),
    Metric("", "RMSE v, outer 10 % of stroke [m/s]", lambda s: s.end_rmse, "{:.4f}"),
    Metric("", "valve saturation [s]", lambda s: s.saturation_time, "{:.3g}"),
    Metric("", "lowest pressure [bar]", lambda s: s.lowest_pressure / BAR, "{:.4g}"),
    Metric("", "highest pressure [bar]", lambda s: s.highest_pressure / BAR, "{:.4g}"),
    Metric("", "pump energy [kJ]", _energy("pump"), "{:.4g}"),
    Metric("", "piston valve loss [kJ]", _energy("piston_valve_loss"), "{:.4g}"),
    Metric("", "rod valve loss [kJ]", _energy("rod_valve_loss"), "{:.4g}"),
    Metric("", "tank return [kJ]", _energy("tank_return"), "{:.4g}"),
    Metric("", "compression of the oil [kJ]", lambda s: s.energy.compression / KILOJOULE, "{:.4g}"),
    Metric("", "work on load [kJ]", _energy("mechanical_work"), "{:.4g}"),
    Metric("", "friction [kJ]", _energy("friction_loss"), "{:.4g}"),
    Metric("", "height gained [kJ]", _energy("gravity_work"), "{:.4g}"),
    Metric("", "kinetic energy gained [kJ]", _energy("kinetic_energy"), "{:.4g}"),
    Metric(
        "",
        "supply return, tank supply, end stops [kJ]",
        lambda s: (
            (s.energy.supply_return - s.energy.tank_supply + s.energy.end_stop_work) / KILOJOULE
        ),
        "{:.3g}",
    ),
    Metric("", "balance residual [kJ]", _balance(_energy("residual")), "{:.3g}"),
    Metric(
        "",
        "balance residual [% of pump]",
        _balance(lambda s: 100.0 * s.energy.residual_share),
        "{:.2g}",
    ),
)
"""The comparison table's rows, the thesis' metrics first (the thesis' over- and
undershoots beside stepinfo's convention, which they follow)."""


def comparison_table(
    summaries: Sequence[RunSummary],
    thesis: Mapping[str, Mapping[str, float | str]] | None = None,
) -> tuple[list[str], list[list[str]]]:
    """The thesis' metrics (units in the names), one column per controller.

    Parameters
    ----------
    summaries : sequence of RunSummary
    thesis : mapping, optional
        The thesis' values by controller name and metric key; each is added in brackets
        after the run's own (runs without anti-windup, as the thesis ran them).
    """
    header = ["metric", *(summary.label for summary in summaries)]
    body = [
        [metric.label, *(_format(metric, summary) for summary in summaries)]
        for metric in COMPARISON_METRICS
    ]
    keep = [any(cell != "n/a" for cell in row[1:]) for row in body]  # drop empty rows
    if thesis is not None:
        for metric, row in zip(COMPARISON_METRICS, body, strict=True):
            for i, summary in enumerate(summaries, start=1):
                printed = thesis.get(summary.controller, {}).get(metric.key) if metric.key else None
                if printed is not None and not summary.anti_windup:
                    shown = printed if isinstance(printed, str) else f"{printed:g}"
                    row[i] = f"{row[i]} ({shown})"
    body = [row for row, kept in zip(body, keep, strict=True) if kept]
    body.append(["status", *(summary.status for summary in summaries)])
    return header, body


def margins_label(controller: Controller) -> str:
    """A controller's name in the margins table."""
    inactive = " (limits inactive)" if isinstance(controller, PredictiveController) else ""
    return controller.label + inactive


def _format(metric: Metric, summary: RunSummary) -> str:
    value = metric.value(summary)
    if np.isfinite(value):
        return metric.pattern.format(value)
    if metric.key == "t_s" and not summary.diverged and np.isfinite(summary.step.step_time):
        return "not settled"  # outside the 2 % band at the end of the step's window
    return "n/a"


def margins_table(
    controllers: Sequence[Controller], margins: Sequence[LoopMargins] | None = None
) -> tuple[list[str], list[list[str]]]:
    """Sensitivity peaks and guaranteed margins of each controller (one column each).

    A predictive controller's are those of its unconstrained law (the LQI or LQG-I).
    ``margins``, if given, are the controllers' :func:`loop_margins`, already computed.
    """
    names = [margins_label(controller) for controller in controllers]
    if margins is None:
        margins = [loop_margins(controller) for controller in controllers]
    rows = [
        ["input sensitivity peak ||S_i|| [-]", *(f"{m.input_peak:.3g}" for m in margins)],
        ["at [rad/s]", *(f"{m.peak_frequency:.3g}" for m in margins)],
        ["output sensitivity peak, scaled [-]", *(f"{m.output_peak:.3g}" for m in margins)],
        [
            "guaranteed gain factors [-]",
            *(f"{m.gain_margin[0]:.2f}-{m.gain_margin[1]:.3g}" for m in margins),
        ],
        ["guaranteed phase margin [deg]", *(f"{m.phase_margin:.3g}" for m in margins)],
        ["delay margin, every sensor [ms]", *(_milliseconds(m.delay_margin) for m in margins)],
        ["unstable at valve gain factor [-]", *(f"{m.gain_limit:.3g}" for m in margins)],
        [
            "dead band the gain margin allows [%]",
            *(f"{100 * m.dead_band_margin:.3g}" for m in margins),
        ],
    ]
    return ["margin", *names], rows


def _milliseconds(value: float) -> str:
    return "> 200" if math.isinf(value) else f"{1e3 * value:.3g}"


def step_time_table(results: Sequence[SimulationResult]) -> tuple[list[str], list[list[str]]]:
    """Wall time per controller step of the runs that recorded it (predictive control).

    Columns: mean, 99.9th percentile and worst step [us], the share of steps longer than
    the sample time [%], and of a predictive controller the samples whose programme was
    solved and those that fell back to the clipped unconstrained law; one row per run.
    Empty rows if no run recorded step times.
    """
    header = [
        "controller",
        "mean step [us]",
        "99.9 % of steps within [us]",
        "worst step [us]",
        "steps over the sample time [%]",
        "programmes solved",
        "fallbacks",
    ]
    rows = []
    for result in results:
        if result.step_time is None:
            continue
        times = result.step_time[np.isfinite(result.step_time)]
        if times.size == 0:
            continue
        over = 100.0 * np.count_nonzero(times > result.scenario.sample_time) / times.size
        rows.append(
            [
                result.label,
                f"{1e6 * times.mean():.0f}",
                f"{1e6 * np.percentile(times, 99.9):.0f}",
                f"{1e6 * times.max():.0f}",
                f"{over:.3g}",
                f"{result.solves}",
                f"{result.fallbacks}",
            ]
        )
    return header, rows
