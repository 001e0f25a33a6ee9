"""Sections 5 to 7 of the report: the thesis' controllers on the linear and nonlinear plant.

Every number in the text under a table is computed from the runs it describes (and the
thesis' printed table beside them); :func:`linear_text` and :func:`nonlinear_text` take
the runs, so that they can be read on their own.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from smismo.control import catalogue
from smismo.control.controller import label
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.report.simulation_figures import COMPARISON_FIGURES
from smismo.report.tables import comparison_table
from smismo.scenario import Scenario
from smismo.simulation import SIGNALS, SimulationResult
from smismo.study.comparison import ComparisonRun
from smismo.thesis.numbers import THESIS
from smismo.thesis.report.introduction import listed
from smismo.thesis.study import ThesisStudy, comparison_runs, design_operating_point
from smismo.units import BAR

__all__ = ["comparison", "linear_text", "nonlinear_text"]

TABLES = {"linear": "table_7_4", "horizontal": "table_7_6", "vertical": "table_7_8"}
"""The thesis' table of each comparison."""


def comparison(report: Report, study: ThesisStudy, name: str, number: int, title: str) -> None:
    """Append the section of comparison ``name``: table, text, figures and series."""
    report.add(Heading(f"{number} {title}"))
    outcome = study.comparisons[name]
    if not outcome.ok:
        report.add(Paragraph(f"Not run: {outcome.error}"))
        return
    runs: list[ComparisonRun] = comparison_runs(study, name)
    thesis_table = THESIS["controllers"][TABLES[name]]
    header, rows = comparison_table(
        [run.summary for run in runs], thesis_table if study.is_thesis_system else None
    )
    scenario = study.scenarios[name]
    report.add(
        Table(
            name=f"comparison_{name}",
            caption=f"{scenario.name}: velocity step at {scenario.measured_step:g} s and the "
            "whole run"
            + (
                f" (thesis in brackets; {THESIS['controllers']['rmse_unit_note']})"
                if study.is_thesis_system
                else ""
            ),
            header=tuple(header),
            rows=tuple(map(tuple, rows)),
        )
    )
    if study.is_thesis_system:
        if name == "linear":
            report.add(Paragraph(linear_text(runs, thesis_table)))
        else:
            design_point = design_operating_point(study, scenario)
            pressure = design_point.value.piston_pressure if design_point.ok else float("nan")
            report.add(
                Paragraph(
                    nonlinear_text(runs, thesis_table, THESIS["conclusion"][name], name, pressure)
                )
            )
    _figures(report, name, scenario, [run.result for run in runs])
    for run in runs:
        stem = label(run.summary.controller, run.summary.anti_windup, "_")
        report.series[f"series_{name}_{stem}"] = _series(run.result)


def _figures(
    report: Report, name: str, scenario: Scenario, results: Sequence[SimulationResult]
) -> None:
    captions = {
        "velocity": "Velocity against its reference, a zoom on the measured step, and the load",
        "pressures": "Rod- and piston-side pressures",
        "openings": "Valve openings",
    }
    for kind, caption in captions.items():
        draw = COMPARISON_FIGURES[kind]
        report.figure(
            f"{name}_{kind}", f"{caption}: {scenario.name}", functools.partial(draw, results)
        )


def _series(result: SimulationResult) -> tuple[list[str], list[np.ndarray]]:
    signals = result.signals()
    keep = [
        "time",
        "position",
        "velocity",
        "piston_pressure",
        "rod_pressure",
        "piston_opening",
        "rod_opening",
        "velocity_reference",
        "rod_pressure_reference",
        "external_force",
    ]
    if result.estimates:
        keep += ["estimated_velocity", "estimated_piston_pressure", "estimated_rod_pressure"]
    return [f"{k} [{SIGNALS[k]}]" for k in keep], [signals[k] for k in keep]


def _upper(name: str) -> str:
    return name.upper()


def linear_text(runs: Sequence[ComparisonRun], thesis: Mapping[str, Mapping[str, Any]]) -> str:
    """What the linear-model comparison shows against the thesis' Table 7.4."""
    summaries = {run.summary.controller: run.summary for run in runs}
    integral = [name for name in summaries if catalogue.entry(name).integral]
    largest_error = max(summaries[name].step.steady_state_error for name in integral)
    overshoot = max(summaries, key=lambda name: summaries[name].step.overshoot)
    tau = {name: s.step.time_constant for name, s in summaries.items()}
    order = ", ".join(f"{_upper(n)} {tau[n]:.3g}" for n in sorted(tau, key=lambda n: tau[n]))
    errors = ", ".join(
        f"{_upper(name)} {100 * (tau[name] / thesis[name]['tau'] - 1):+.0f} %"
        for name in tau
        if name in thesis
    )
    rise = {name: (s.step.rise_time, thesis[name]["t_r"]) for name, s in summaries.items()}
    odd = max(rise, key=lambda name: abs(np.log(rise[name][0] / rise[name][1])))
    lower = [name for name, s in summaries.items() if s.velocity_rmse < thesis[name]["rmse"]]
    rmse = (
        "for every controller"
        if len(lower) == len(summaries)
        else f"for {', '.join(map(_upper, lower)) or 'no controller'}"
    )
    widest = max(runs, key=lambda run: float(np.max(np.abs(run.result.raw_command))))
    opening = float(np.max(np.abs(widest.result.raw_command)))
    sample_time = runs[0].result.scenario.sample_time
    return (
        f"The integral controllers ({listed([_upper(n) for n in integral])}) settle with a "
        f"steady-state error of at most {largest_error:.2g} %, as in the thesis; the largest "
        f"overshoot is {summaries[overshoot].step.overshoot:.2g} % ({_upper(overshoot)}). By the "
        f"time constant, fastest first: {order} s. The time constants differ from the "
        f"thesis' by {errors}. The rise time differs most for {_upper(odd)}: "
        f"{rise[odd][0]:.2g} s against the thesis' {rise[odd][1]:.2g} s. The RMSE is lower "
        f"than the thesis' {rmse}: smismo's reference profile differs from the thesis' (which "
        "exists only as its figure 7.1). The linear model runs without valve limits, as the "
        f"thesis' numbers show it did ({_upper(widest.summary.controller)} asks for openings up "
        f"to {opening:.2g}); the controllers are the discrete designs for the "
        f"{1e-3 / sample_time:g} kHz controller, whose behaviour matches the thesis' "
        "continuous ones here (the exception, continuous LQR, is in the README)."
    )


def nonlinear_text(
    runs: Sequence[ComparisonRun],
    thesis: Mapping[str, Mapping[str, Any]],
    expected: str,
    mounting: str,
    design_piston_pressure: float,
) -> str:
    """What a nonlinear comparison shows against the thesis' table and conclusion.

    Parameters
    ----------
    runs : sequence of ComparisonRun
        With and without anti-windup.
    thesis : mapping
        The thesis' table of this comparison, by controller.
    expected : str
        The controller the thesis found best here.
    mounting : str
        ``"horizontal"`` or ``"vertical"``.
    design_piston_pressure : float
        p_p at the controllers' linearisation point [Pa], which the noise refers to.
    """
    plain = {run.summary.controller: run for run in runs if not run.summary.anti_windup}
    wound = {run.summary.controller: run for run in runs if run.summary.anti_windup}
    rmse = {name: run.summary.velocity_rmse for name, run in plain.items()}
    best = min(rmse, key=lambda name: rmse[name])
    verdict = "holds here" if best == expected else "does not hold here"
    scenario = runs[0].result.scenario
    noise = scenario.noise_level
    on_pressure = noise * design_piston_pressure / BAR
    saturation = {name: run.summary.saturation_time for name, run in plain.items()}
    feeds_back = [n for n, run in plain.items() if "p_p" in run.controller.design.measured]
    estimates = [n for n, run in plain.items() if run.controller.estimates]
    reason = (
        f"{listed([_upper(n) for n in feeds_back])} feed{'s' if len(feeds_back) == 1 else ''} the "
        f"measured p_p back: the {100 * noise:g} % sensor noise on it is "
        f"{on_pressure:.1f} bar at the {mounting} operating pressure "
        f"({design_piston_pressure / BAR:.1f} bar); the valves are at their limits for "
        + ", ".join(f"{saturation[n]:.1f} s ({_upper(n)})" for n in saturation)
        + f" of the {scenario.duration:g} s"
    )
    if estimates:
        reason += (
            f", where {listed([_upper(n) for n in estimates])} estimate"
            f"{'s' if len(estimates) == 1 else ''} p_p from "
            + " and ".join(plain[estimates[0]].controller.design.measured)
        )
    tracking = sorted({run.controller.tracking_time for run in wound.values()})
    anti_windup = (
        f" Anti-windup (back-calculation, {', '.join(f'{t:g}' for t in tracking)} s) changes "
        "the RMSE of "
        + ", ".join(f"{_upper(n)} to {run.summary.velocity_rmse:.4f}" for n, run in wound.items())
        + " m/s."
        if wound
        else ""
    )
    return (
        f"By the velocity RMSE, {_upper(best)} tracks best ({rmse[best]:.4f} m/s); the "
        f"thesis' conclusion ({_upper(expected)} best {mounting}) {verdict}. {reason}."
        + anti_windup
        + (_saturation_text(plain, scenario.duration) if mounting == "vertical" else "")
        + " "
        + _step_conventions(plain, thesis)
        + " The thesis' noise is defined only as a figure; smismo's has a standard deviation "
        f"of {100 * noise:g} % of each signal's value at the linearisation point."
    )


def _saturation_text(runs: Mapping[str, ComparisonRun], duration: float) -> str:
    """The thesis' word on vertical saturation against the valves' time at their limits."""
    saturated = {n: run.summary.saturation_time for n, run in runs.items()}
    return (
        f' The thesis finds, vertically, that "{THESIS["vertical_saturation"]}"; here the '
        "valves are at their limits for "
        + listed([f"{saturated[n]:.1f} s ({_upper(n)})" for n in saturated])
        + f" of the {duration:g} s."
    )


def _step_conventions(runs: Mapping[str, ComparisonRun], thesis: Mapping[str, Any]) -> str:
    """Which convention of over- and undershoot the thesis' values follow, from the runs."""
    named = [n for n in runs if "undershoot" in thesis.get(n, {})]
    if not named:
        return ""
    printed = [float(thesis[n]["undershoot"]) for n in named]
    ours = [runs[n].summary.step.undershoot for n in named]
    stepinfo = [runs[n].summary.step.undershoot_stepinfo for n in named]
    size = abs(runs[named[0]].summary.step.step_size)
    apart = float(np.mean(np.abs(np.array(ours) - printed)))
    apart_stepinfo = float(np.mean(np.abs(np.array(stepinfo) - printed)))
    closer = "stepinfo's" if apart_stepinfo < apart else "smismo's own"
    overshoots = [float(thesis[n]["overshoot"]) for n in named]
    return (
        f"The thesis' undershoots of {min(printed):g}-{max(printed):g} % (overshoots up to "
        f"{max(overshoots):g} %) are closer to {closer} convention: MATLAB's stepinfo for "
        "response data measures them from an initial value of 0, not from the value "
        "before the step, and in it smismo's runs undershoot by "
        f"{min(stepinfo):.0f}-{max(stepinfo):.0f} % (mean gap to the thesis "
        f"{apart_stepinfo:.0f} points); in smismo's convention, from the value before the "
        f"step, they undershoot by {min(ours):.0f}-{max(ours):.0f} % (gap {apart:.0f} "
        f"points), where the thesis' values would need {min(printed) / 100 * size:.2g}-"
        f"{max(printed) / 100 * size:.2g} m/s in the wrong direction. Neither gives the "
        "thesis' values number for number (it does not say over which window of the run "
        "it applied stepinfo); both conventions are in the table."
    )
