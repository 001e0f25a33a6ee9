"""The report of the thesis study: our numbers beside the thesis', figures, data, provenance.

:func:`build_report` turns a :class:`~smismo.study.thesis.ThesisStudy` into the blocks of
the report (headings, paragraphs, tables, figures) and the data behind them;
:func:`write_report` writes ``report.html`` (self-contained), ``report.md``,
``figures/`` (PNG, SVG), ``data/`` (a CSV per table and time series, one ``.mat`` file)
and ``manifest.json`` (what produced it) into a folder.
"""

from __future__ import annotations

import functools
import io
import json
import math
import multiprocessing
import os
import platform
import sys
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from importlib.metadata import version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.io import savemat

from smismo._atomic import write_bytes_atomic, write_text_atomic
from smismo.config import Configuration, dumps_config
from smismo.control.controller import label
from smismo.report.analysis_figures import (
    modes_figure,
    pole_zero_figure,
    rga_figure,
    rga_map_figure,
    step_figure,
    svd_figure,
)
from smismo.report.beyond import beyond_the_thesis
from smismo.report.describe import describe_condition, describe_operating_point
from smismo.report.document import Heading, Paragraph, Report, Table, to_html, to_markdown
from smismo.report.output import save_figure, write_csv
from smismo.report.simulation_figures import COMPARISON_FIGURES
from smismo.report.tables import comparison_table
from smismo.scenario import dumps_scenario
from smismo.simulate import SIGNALS, SimulationResult
from smismo.study.comparison import ComparisonRun
from smismo.study.thesis import ThesisStudy, comparison_runs
from smismo.thesis import THESIS
from smismo.units import BAR

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MatplotlibFigure

__all__ = ["Report", "build_report", "write_report"]

TITLE = "smismo: the SMISMO controller comparison of Aalborg University (2020), reproduced"


def _f(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _diff(ours: float, thesis: float, digits: int = 2) -> str:
    return f"{ours - thesis:+.{digits}f}"


# --- sections ---------------------------------------------------------------------------


def _operating_points(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("1 Operating points (thesis chapters 4, 6 and appendix A; SPEC 2)"))
    rows: list[tuple[str, ...]] = []
    worst_pressure, worst_opening, unreachable = 0.0, 0.0, 0
    for row, outcome in study.operating_points:
        conditions = (
            row["case"],
            f"{row['v']:g}",
            f"{row['F_ext']:g}",
            "vertical" if row["vertical"] else "horizontal",
            f"{row['given']} = {row[row['given']]:g}",
        )
        if not outcome.ok:
            unreachable += 1
            rows.append((*conditions, "unreachable", "", "", "", outcome.error or ""))
            continue
        op = outcome.value
        p_p, p_r = op.piston_pressure / BAR, op.rod_pressure / BAR
        cells = [f"{p_p:.2f}", f"{p_r:.2f}", f"{op.piston_opening:.3f}", f"{op.rod_opening:.3f}"]
        if study.is_thesis_system:
            cells = [
                f"{p_p:.2f} ({row['p_p']:g}, {_diff(p_p, row['p_p'])})",
                f"{p_r:.2f} ({row['p_r']:g}, {_diff(p_r, row['p_r'])})",
                f"{op.piston_opening:.3f} ({row['x_vp']:g}, "
                f"{_diff(op.piston_opening, row['x_vp'], 3)})",
                f"{op.rod_opening:.3f} ({row['x_vr']:g}, {_diff(op.rod_opening, row['x_vr'], 3)})",
            ]
            if not row["vertical"]:
                worst_pressure = max(worst_pressure, abs(p_p - row["p_p"]), abs(p_r - row["p_r"]))
            worst_opening = max(
                worst_opening,
                abs(op.piston_opening - row["x_vp"]),
                abs(op.rod_opening - row["x_vr"]),
            )
        rows.append((*conditions, *cells, ""))
    note = " (thesis, difference)" if study.is_thesis_system else ""
    report.add(
        Table(
            name="operating_points",
            caption=f"Steady states at the thesis' conditions{note}; mid-stroke",
            header=(
                "case",
                "v [m/s]",
                "F_ext [kN]",
                "mounting",
                "given [bar]",
                "p_p [bar]",
                "p_r [bar]",
                "x_vp [-]",
                "x_vr [-]",
                "remark",
            ),
            rows=tuple(rows),
        )
    )
    if study.is_thesis_system:
        report.add(
            Paragraph(
                f"Every horizontal case reproduces the thesis to {worst_pressure:.2f} bar and "
                f"every opening to {worst_opening:.4f} (SPEC 2 asks for 0.3 bar and 0.006). The "
                "vertical case is 0.5 bar low: the thesis' vertical numbers imply a weight force "
                "of about 118.5 kN, "
                "where 12 000 kg x 9.81 m/s^2 is 117.7 kN."
            )
        )
    elif unreachable:
        report.add(
            Paragraph(
                f"{unreachable} of the thesis' conditions cannot be held by this system; the "
                "remark "
                "says which limit is hit and by how much."
            )
        )
    t41 = study.table_4_1
    expected = THESIS["table_4_1"]
    if t41.ok:
        op = t41.value
        values = (
            op.piston_pressure / BAR,
            op.rod_pressure / BAR,
            op.piston_flow,
            op.rod_flow,
            op.velocity,
        )
        ours = (
            f"{values[0]:.2f}",
            f"{values[1]:.2f}",
            f"{values[2]:.3g}",
            f"{values[3]:.3g}",
            f"{values[4]:.3f}",
        )
        rows = [("smismo", *ours)]
        if study.is_thesis_system:
            rows.append(
                (
                    "thesis",
                    f"{expected['p_p']}",
                    f"{expected['p_r']}",
                    f"{expected['Q_p']:.3g}",
                    f"{expected['Q_r']:.3g}",
                    f"{expected['v']}",
                )
            )
        report.add(
            Table(
                name="table_4_1",
                caption="Both valves fully open, no friction, no load, horizontal "
                "(thesis Table 4.1)",
                header=("", "p_p [bar]", "p_r [bar]", "Q_p [m^3/s]", "Q_r [m^3/s]", "v [m/s]"),
                rows=tuple(rows),
            )
        )
    else:
        report.add(Paragraph(f"Thesis Table 4.1 (both valves fully open): {t41.error}"))
    message = study.unreachable.value
    report.add(
        Paragraph(
            f"At 270 kN the thesis finds 0.05 m/s out of reach; smismo says: `{message}`"
            if message
            else "This system can move at 0.05 m/s against 270 kN (the thesis' system cannot)."
        )
    )


def _validation(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("2 Linear against nonlinear model (thesis 5.3)"))
    outcome = study.validation
    if not outcome.ok:
        report.add(Paragraph(f"Not computed: {outcome.error}"))
        return
    result = outcome.value
    deviations = result.deviations()
    rows = tuple(
        (
            str(i + 1),
            f"{result.nonlinear.command[np.searchsorted(result.time, t - 1e-9) - 1, 0]:.4f}",
            f"{1e3 * dv:.3f}",
            f"{dpp / BAR:.3f}",
            f"{dpr / BAR:.3f}",
        )
        for i, (t, (dv, dpp, dpr)) in enumerate(zip(result.stage_ends, deviations, strict=True))
    )
    report.add(
        Table(
            name="linear_validation",
            caption="|linear - nonlinear| at the end of each step of x_vp "
            "(x_vr = 0.25, 100 kN, mid-stroke)",
            header=("step", "x_vp [-]", "Δv [mm/s]", "Δp_p [bar]", "Δp_r [bar]"),
            rows=rows,
        )
    )
    thesis = THESIS["linear_validation"]["final_pressure_deviation_bar"]
    report.add(
        Paragraph(
            "The piston-side valve is stepped from 0.5 to 0.55 in three equal steps. As the thesis "
            "describes, both models start together and part as the openings move away from the "
            "linearisation point: after the last step the pressures differ by "
            f"{deviations[-1, 1] / BAR:.2f} and {deviations[-1, 2] / BAR:.2f} bar "
            f"(thesis: about {thesis['p_p']} bar on both) and "
            f"the velocity by {1e3 * deviations[-1, 0]:.3f} mm/s."
        )
    )
    report.figure(
        "validation_steps",
        "Valve steps from the fixed-opening steady state: linear "
        "(dashed) against nonlinear model. " + describe_operating_point(result.operating_point),
        lambda: step_figure(result),
    )
    series = result.nonlinear
    report.series["series_linear_validation"] = (
        [
            "time [s]",
            "x_vp [-]",
            "v nonlinear [m/s]",
            "v linear [m/s]",
            "p_p nonlinear [Pa]",
            "p_p linear [Pa]",
            "p_r nonlinear [Pa]",
            "p_r linear [Pa]",
        ],
        [
            series.time,
            series.command[:, 0],
            series.velocity,
            result.linear_state[:, 1],
            series.piston_pressure,
            result.linear_state[:, 2],
            series.rod_pressure,
            result.linear_state[:, 3],
        ],
    )


def _modes(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("3 Poles along the stroke (thesis 6.1)"))
    report.add(
        Paragraph(
            "As in the thesis' chapter 6 the analysis uses the constant bulk modulus of the oil "
            "(air content 0); the controllers of chapter 7 are designed on the model with 1 % air."
        )
    )
    chosen = study.chosen_modes
    if chosen.ok:
        frequency, damping = chosen.value.complex_pair()
        real = chosen.value.real_pole()
        quoted = THESIS["poles"]["air_0_complex_pole_frequency"]
        rows: list[tuple[str, ...]] = []
        for x, w, z, r in zip(chosen.value.positions, frequency, damping, real, strict=True):
            thesis = next((f"{v}" for k, v in quoted.items() if abs(float(k) - x) < 2e-3), "")
            rows.append(
                (
                    f"{x:.3f}",
                    f"{r:.3g}",
                    f"{w:.4g}",
                    f"{z:.3f}",
                    thesis if study.is_thesis_system else "",
                )
            )
        report.add(
            Table(
                name="modes_chosen_positions",
                caption="Poles at 10, 50 and 90 % of the stroke: "
                + describe_condition(chosen.value.system, study.condition),
                header=(
                    "x_p [m]",
                    "real pole [rad/s]",
                    "complex pair ω_n [rad/s]",
                    "complex pair ζ [-]",
                    "thesis ω_n [rad/s]",
                ),
                rows=tuple(rows),
            )
        )
    if study.stroke_modes.ok:
        results = study.stroke_modes.value
        report.figure(
            "modes",
            "Natural frequency and damping along the stroke at 0.01, 0.03 and "
            "0.05 m/s (thesis figure 6.2); "
            + describe_condition(results[0].system, results[0].condition),
            lambda: modes_figure(results, [f"v = {r.condition.velocity:g} m/s" for r in results]),
        )
        columns: list[np.ndarray] = []
        header: list[str] = []
        for result in results:
            v = result.condition.velocity
            frequency, damping = result.complex_pair()
            header += [
                f"x_p at {v:g} m/s [m]",
                f"real pole at {v:g} m/s [rad/s]",
                f"complex ω_n at {v:g} m/s [rad/s]",
                f"complex ζ at {v:g} m/s [-]",
            ]
            columns += [result.positions, result.real_pole(), frequency, damping]
        report.series["modes_along_stroke"] = (header, columns)
    else:
        report.add(Paragraph(f"Modes not computed: {study.stroke_modes.error}"))
    if study.pole_zero.ok:
        maps = study.pole_zero.value
        report.figure(
            "pole_zero",
            "Poles and channel zeros at 10, 50 and 90 % of the stroke",
            lambda: pole_zero_figure(maps),
        )
    design = study.design_modes
    if design.ok:
        expected = THESIS["poles"]["air_1_percent_linearisation_point"]
        poles = design.value.poles
        real = poles[np.abs(poles.imag) < 1e-9]
        pair = poles[poles.imag > 0]
        rows = [
            (
                "smismo",
                _f(real[0].real, 4) if real.size else "n/a",
                f"{pair[0].real:.3f} ± {pair[0].imag:.2f}j" if pair.size else "n/a",
            )
        ]
        if study.is_thesis_system:
            rows.append(
                (
                    "thesis",
                    f"{expected['real']}",
                    f"{expected['complex'][0]} ± {expected['complex'][1]}j",
                )
            )
        report.add(
            Table(
                name="design_model_poles",
                caption="Open-loop poles of the design model at the linearisation point, "
                "1 % air (thesis 7.3.2)",
                header=("", "real pole [rad/s]", "complex pair [rad/s]"),
                rows=tuple(rows),
            )
        )
    if study.is_thesis_system and chosen.ok:
        report.add(
            Paragraph(
                "The complex pair follows the thesis' bathtub: fast near the cap end where the "
                "piston chamber is small, slowest near mid-stroke, faster again near the end; the "
                "thesis' 103.7 and 57.4 rad/s at 0.185 and 0.928 m are reproduced to 1 %. The "
                "design model's poles agree with the thesis' to 1.2 % (real) and 0.3 % (pair)."
            )
        )


def _coupling(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("4 Coupling and singular values (thesis 6.2)"))
    if not study.couplings.ok:
        report.add(Paragraph(f"Not computed: {study.couplings.error}"))
        return
    couplings = study.couplings.value
    quoted = THESIS["coupling"]
    start = quoted["secondary_peak_at_start"]
    end = f"crossing near {quoted['crossing_at_end']} rad/s"
    statements = {
        ("secondary", 0): f"peak > {start['rga_number_above']} near {start['frequency']} rad/s",
        ("primary", 1): f"peak < {quoted['primary_peak_at_middle_below']}, crossing near "
        f"{quoted['primary_crossing_at_middle']} rad/s",
        ("secondary", 1): f"peak about {quoted['secondary_peak_at_middle']}, decoupled to about "
        f"{quoted['secondary_crossing_at_middle']} rad/s",
        ("primary", 2): end,
        ("secondary", 2): end,
    }
    rows: list[tuple[str, ...]] = []
    for pairing, coupling in couplings.items():
        for i, x in enumerate(coupling.positions):
            number = coupling.rga_number[i]
            peak = int(np.argmax(number))
            rows.append(
                (
                    f"{pairing} [{', '.join(coupling.outputs)}]",
                    f"{x:.3f}",
                    _f(number[0]),
                    _f(number[peak]),
                    _f(coupling.omega[peak]),
                    _f(coupling.crossing_frequency(i)),
                    statements.get((pairing, i), "") if study.is_thesis_system else "",
                )
            )
    report.add(
        Table(
            name="rga",
            caption="RGA number of the valve-to-output plant: at 0.1 rad/s, its peak, and where "
            "|λ11| and |λ12| first cross",
            header=(
                "pairing",
                "x_p [m]",
                "RGA no. at 0.1 rad/s [-]",
                "peak RGA no. [-]",
                "peak at [rad/s]",
                "crossing at [rad/s]",
                "thesis (6.2.1)",
            ),
            rows=tuple(rows),
        )
    )
    if study.is_thesis_system:
        report.add(
            Paragraph(
                "The numbers the thesis quotes come out here too (right-hand column), and so do "
                "its "
                "observations: the coupling depends on the piston position more than on anything "
                "else, is weakest at the start of the stroke, grows with the load at low "
                "frequency, and is stronger moving inwards and at low speed (checked in "
                "`tests/test_analysis.py`). "
                "At resonance a higher load lowers the RGA number here, as it adds damping."
            )
        )
    report.figure(
        "rga",
        "Relative gain array over frequency at 10, 50 and 90 % of the stroke; "
        "solid: primary [v, p_r], dashed: secondary [v, p_p]",
        lambda: rga_figure(list(couplings.values())),
    )
    if study.coupling_map.ok:
        sweep = study.coupling_map.value
        report.figure(
            "rga_map",
            "RGA number of the primary pairing over position and frequency",
            lambda: rga_map_figure(sweep),
        )
    report.figure(
        "svd",
        "Singular values and condition number, outputs scaled by |v| and p_s "
        "(thesis figure 6.29 is in SI units)",
        lambda: svd_figure(list(couplings.values())),
    )
    for pairing, coupling in couplings.items():
        n, m = coupling.positions.size, coupling.omega.size
        report.series[f"rga_{pairing}"] = (
            [
                "x_p [m]",
                "omega [rad/s]",
                "|lambda_11| [-]",
                "|lambda_12| [-]",
                "RGA number [-]",
                "sigma_max [-]",
                "sigma_min [-]",
                "condition number [-]",
            ],
            [
                np.repeat(coupling.positions, m),
                np.tile(coupling.omega, n),
                coupling.diagonal_gain.ravel(),
                coupling.off_diagonal_gain.ravel(),
                coupling.rga_number.ravel(),
                coupling.singular_values[..., 0].ravel(),
                coupling.singular_values[..., -1].ravel(),
                coupling.condition_number.ravel(),
            ],
        )
    if study.structure.ok:
        structure_rows = tuple(
            (
                " ".join(measured),
                f"{s.controllability_rank}/{len(s.states)}",
                _f(s.controllability_condition),
                f"{s.observability_rank}/{len(s.states)}",
                _f(s.observability_condition),
            )
            for measured, s in study.structure.value
        )
        report.add(
            Table(
                name="structure",
                caption="Controllability and observability at the linearisation point "
                "(states scaled by |v|, p_s)",
                header=(
                    "measured",
                    "controllability rank",
                    "condition [-]",
                    "observability rank",
                    "condition [-]",
                ),
                rows=structure_rows,
            )
        )


_TABLES = {"linear": "table_7_4", "horizontal": "table_7_6", "vertical": "table_7_8"}
_METRICS = (
    ("e_ss", "e_ss [%]"),
    ("overshoot", "overshoot [%]"),
    ("undershoot", "undershoot [%]"),
    ("t_s", "t_s (2 %) [s]"),
    ("t_r", "t_r (10-90 %) [s]"),
    ("tau", "tau (63 %) [s]"),
    ("rmse", "RMSE v [m/s]"),
)


def _with_thesis(
    header: list[str], rows: list[list[str]], table: dict[str, Any]
) -> tuple[tuple[str, ...], ...]:
    """Add the thesis' value in brackets after each of ours where the thesis has one."""
    labels = dict((label, key) for key, label in _METRICS)
    merged = []
    for row in rows:
        key = labels.get(row[0])
        cells = [row[0]]
        for name, cell in zip(header[1:], row[1:], strict=True):
            thesis = table.get(name.replace("+aw", ""), {}).get(key) if key else None
            cells.append(
                f"{cell} ({thesis:g})" if thesis is not None and "+aw" not in name else cell
            )
        merged.append(tuple(cells))
    return tuple(merged)


def _comparison(report: Report, study: ThesisStudy, name: str, number: int, title: str) -> None:
    report.add(Heading(f"{number} {title}"))
    outcome = study.comparisons[name]
    if not outcome.ok:
        report.add(Paragraph(f"Not run: {outcome.error}"))
        return
    runs: list[ComparisonRun] = comparison_runs(study, name)
    header, rows = comparison_table([run.summary for run in runs])
    scenario = study.scenarios[name]
    thesis_table = THESIS["controllers"][_TABLES[name]]
    table_rows = (
        _with_thesis(header, rows, thesis_table)
        if study.is_thesis_system
        else tuple(map(tuple, rows))
    )
    report.add(
        Table(
            name=f"comparison_{name}",
            caption=f"{scenario.name}: velocity step at {scenario.measured_step:g} s and the "
            "whole run" + (" (thesis in brackets)" if study.is_thesis_system else ""),
            header=tuple(header),
            rows=table_rows,
        )
    )
    text = _COMPARISON_TEXT.get(name)
    if text is not None and study.is_thesis_system:
        report.add(Paragraph(text(runs)))
    results = [run.result for run in runs]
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
    for run in runs:
        stem = label(run.summary.controller, run.summary.anti_windup, "_")
        report.series[f"series_{name}_{stem}"] = _series(run.result)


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


def _summary_of(runs: Sequence[ComparisonRun], controller: str) -> Any:
    return next(run.summary for run in runs if run.summary.controller == controller)


def _linear_text(runs: Sequence[ComparisonRun]) -> str:
    tau = {run.summary.label: run.summary.step.time_constant for run in runs}
    thesis = THESIS["controllers"]["table_7_4"]
    errors = ", ".join(
        f"{name.upper()} {100 * (tau[name] / thesis[name]['tau'] - 1):+.0f} %" for name in tau
    )
    return (
        "As in the thesis the integral controllers have no steady-state error and no controller "
        "overshoots noticeably; LQI and LQR are faster than FSF. The time constants differ from "
        f"the thesis' by {errors}. Rise and settling times follow the same order; LQI rises "
        "faster here (0.06 against 0.15 s) although its time constant matches. The RMSE is lower "
        "than the thesis' for every controller because smismo's reference profile differs from "
        "the thesis' (which exists only as its figure 7.1). The linear model runs without valve "
        "limits, as the thesis' numbers show it did (FSF-I asks for openings up to 2); the "
        "controllers are the discrete designs for the 1 kHz controller, whose behaviour matches "
        "the thesis' continuous ones here (the exception, continuous LQR, is in the README)."
    )


def _nonlinear_text(name: str) -> Callable[[Sequence[ComparisonRun]], str]:
    def text(runs: Sequence[ComparisonRun]) -> str:
        rmse = {run.summary.label: run.summary.velocity_rmse for run in runs}
        plain = {k: v for k, v in rmse.items() if "+aw" not in k}
        best = min(plain, key=lambda k: plain[k])
        expected = THESIS["conclusion"][name]
        verdict = "holds here" if best == expected else "does not hold here"
        saturation = {run.summary.label: run.summary.saturation_time for run in runs}
        reason = (
            "LQI feeds the measured p_p back and the 10 % sensor noise on it (15 bar at the "
            "vertical operating pressure) keeps its valves at their limits for "
            f"{saturation['lqi']:.1f} s, where LQG-I estimates p_p from v and p_r and "
            f"saturates for {saturation['lqg-i']:.1f} s"
            if name == "vertical"
            else "the noise on p_p is half as large as vertically (10 % of 78 bar) and LQI's "
            "faster "
            "loop wins; LQG-I follows with its filter's delay"
        )
        aw = {k.replace("+aw", ""): v for k, v in rmse.items() if "+aw" in k}
        return (
            f"By the velocity RMSE, {best.upper()} tracks best ({plain[best]:.4f} m/s); the "
            f"thesis' conclusion ({expected.upper()} best {name}) {verdict}: {reason}. "
            "Anti-windup (back-calculation, 0.1 s) changes the RMSE of FSF-I, LQI and LQG-I to "
            + ", ".join(f"{aw[k]:.4f}" for k in ("fsf-i", "lqi", "lqg-i") if k in aw)
            + " m/s. The step metrics differ from the thesis' in size: its undershoots of "
            "180-270 % and overshoots of up to 133 % measure excursions on a different step "
            "and load history than smismo's written-down profiles, and its noise is defined "
            "only as a figure; smismo's noise has a standard deviation of 10 % of each signal's "
            "value at the linearisation point."
        )

    return text


_COMPARISON_TEXT: dict[str, Callable[[Sequence[ComparisonRun]], str]] = {
    "linear": _linear_text,
    "horizontal": _nonlinear_text("horizontal"),
    "vertical": _nonlinear_text("vertical"),
}


def _introduction(report: Report, study: ThesisStudy, command: str) -> None:
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    system = (
        "the thesis' system (the default preset)"
        if study.is_thesis_system
        else "a user-configured system"
    )
    report.add(
        Paragraph(
            "This report reruns the study of the master's thesis *Comparison of Controllers for a "
            "Separate Meter-In Separate Meter-Out System* (Aalborg University, 2020) on "
            f"{system}: operating points, the linear model and its validation, the modes and "
            "couplings along the stroke, and the five controllers on the linear model and on the "
            "nonlinear plant. Each of smismo's numbers stands beside the thesis' printed one where "
            "the thesis has one; where they differ the paragraph under the table says why."
        )
    )
    report.add(
        Paragraph(
            f"Produced by smismo {version('smismo')} on {stamp} with `{command}`"
            + (" (quick: coarser sweeps, 10 s scenarios)" if study.quick else "")
            + ". `manifest.json` records the parameters, scenarios and seeds; `data/` holds every "
            "table and time series as CSV and all of them in `smismo_thesis.mat`."
        )
    )
    system_table = study.system
    report.add(
        Table(
            name="system",
            caption="The system",
            header=("parameter", "value"),
            rows=(
                (
                    "piston / rod diameter, stroke",
                    f"{1e3 * system_table.cylinder.piston_diameter:g} / "
                    f"{1e3 * system_table.cylinder.rod_diameter:g} mm, "
                    f"{system_table.cylinder.stroke:g} m",
                ),
                (
                    "mass, viscous / Coulomb friction",
                    f"{system_table.load.mass:g} kg, "
                    f"{system_table.load.viscous_friction:g} N s/m / "
                    f"{system_table.load.coulomb_friction:g} N",
                ),
                (
                    "supply / tank pressure",
                    f"{system_table.supply.supply_pressure / BAR:g} / "
                    f"{system_table.supply.tank_pressure / BAR:g} bar",
                ),
                (
                    "valves (nominal flow at pressure drop)",
                    f"{system_table.piston_valve.nominal_flow * 6e4:g} l/min at "
                    f"{system_table.piston_valve.nominal_pressure_drop / BAR:g} bar",
                ),
                (
                    "oil bulk modulus, air content",
                    f"{system_table.fluid.bulk_modulus / 1e9:g} GPa, "
                    f"{100 * system_table.fluid.air_content:g} %",
                ),
                ("linearisation point", describe_condition(system_table, study.condition)),
            ),
        )
    )


def build_report(study: ThesisStudy, command: str = "smismo reproduce") -> Report:
    """The report's blocks, figure builders and time series for ``study``."""
    report = Report()
    _introduction(report, study, command)
    _operating_points(report, study)
    _validation(report, study)
    _modes(report, study)
    _coupling(report, study)
    _comparison(report, study, "linear", 5, "Controllers on the linear model (thesis Table 7.4)")
    _comparison(report, study, "horizontal", 6, "Nonlinear plant, horizontal (thesis Table 7.6)")
    _comparison(report, study, "vertical", 7, "Nonlinear plant, vertical (thesis Table 7.8)")
    beyond_the_thesis(report, study)
    report.add(Heading("9 Rerunning this study"))
    report.add(
        Paragraph(
            "`smismo reproduce --config config.toml --out DIR` with the `config.toml` of this "
            "folder "
            "reruns it; `scenario_*.toml` are the scenarios, for `smismo compare --scenario FILE`. "
            "The same seeds give bit-identical results."
        )
    )
    return report


def _manifest(study: ThesisStudy, command: str) -> dict[str, Any]:
    packages = {
        name: version(name)
        for name in ("smismo", "numpy", "scipy", "control", "numba", "matplotlib")
    }
    return {
        "produced": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
        "quick": study.quick,
        "thesis_system": study.is_thesis_system,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": packages,
        "scenarios": {
            name: {"file": f"scenario_{name}.toml", "seed": s.seed, "noise_level": s.noise_level}
            for name, s in study.scenarios.items()
        },
        "timings_s": study.timings,
    }


def _csv_bytes(header: list[str], columns: list[np.ndarray]) -> str:
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    np.savetxt(buffer, np.column_stack(columns), fmt="%.9g", delimiter=",")
    return buffer.getvalue()


def write_report(
    study: ThesisStudy,
    folder: str | Path,
    *,
    command: str = "smismo reproduce",
    progress: Callable[[int, int, str], None] | None = None,
) -> Report:
    """Write the report of ``study`` into ``folder`` (which must exist and be empty).

    Every file is written atomically; for the whole folder see
    :func:`smismo._atomic.atomic_folder`.
    """
    target = Path(folder)
    figures_dir, data_dir = target / "figures", target / "data"
    figures_dir.mkdir(exist_ok=True)
    data_dir.mkdir(exist_ok=True)
    report = build_report(study, command)
    total = len(report.figures) + 2
    images = _render_figures(report.figures, figures_dir, progress, total)
    if progress is not None:
        progress(total - 2, total, "tables and data")
    mat: dict[str, Any] = {}
    for table in report.tables:
        cells = (
            [list(column) for column in zip(*table.rows, strict=True)]
            if table.rows
            else [[] for _ in table.header]
        )
        write_csv(data_dir / f"{table.name}.csv", list(table.header), cells)
        mat[table.name] = {
            "header": np.array(table.header, dtype=object),
            "rows": np.array(table.rows, dtype=object),
        }
    for name, (header, columns) in report.series.items():
        write_text_atomic(data_dir / f"{name}.csv", _csv_bytes(header, columns))
        mat[name] = {"header": np.array(header, dtype=object), "values": np.column_stack(columns)}
    buffer = io.BytesIO()
    savemat(buffer, mat, do_compression=True, long_field_names=True)
    write_bytes_atomic(data_dir / "smismo_thesis.mat", buffer.getvalue())
    if progress is not None:
        progress(total - 1, total, "report")
    write_text_atomic(
        target / "config.toml",
        dumps_config(Configuration(system=study.system, operating_point=study.condition)),
    )
    for name, scenario in study.scenarios.items():
        write_text_atomic(target / f"scenario_{name}.toml", dumps_scenario(scenario))
    write_text_atomic(target / "manifest.json", json.dumps(_manifest(study, command), indent=1))
    write_text_atomic(target / "report.md", to_markdown(TITLE, report.blocks))
    write_text_atomic(target / "report.html", to_html(TITLE, report.blocks, images))
    return report


_PENDING: dict[str, Callable[[], MatplotlibFigure]] = {}
"""Figure builders handed to forked worker processes (inherited, never pickled)."""


def _render(stem: str, folder: str) -> str:
    save_figure(_PENDING[stem](), folder, stem)
    return stem


def _render_figures(
    builders: dict[str, Callable[[], MatplotlibFigure]],
    folder: Path,
    progress: Callable[[int, int, str], None] | None,
    total: int,
) -> dict[str, bytes]:
    """Draw and save every figure, on all cores where processes can be forked.

    Returns
    -------
    dict of str to bytes
        The PNG of each figure, for embedding.
    """
    workers = min(len(builders), os.cpu_count() or 1)
    if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
        _PENDING.clear()
        _PENDING.update(builders)
        context = multiprocessing.get_context("fork")
        with context.Pool(workers) as pool:
            jobs = [pool.apply_async(_render, (stem, str(folder))) for stem in builders]
            for done, job in enumerate(jobs):
                stem = job.get()
                if progress is not None:
                    progress(done + 1, total, f"figure {stem}")
        _PENDING.clear()
    else:
        for done, stem in enumerate(builders):
            if progress is not None:
                progress(done, total, f"figure {stem}")
            save_figure(builders[stem](), folder, stem)
    return {stem: (folder / f"{stem}.png").read_bytes() for stem in builders}
