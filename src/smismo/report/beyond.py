"""Section 8 of the report: beyond the thesis.

Gain scheduling along the stroke, H-infinity and predictive control on the thesis'
scenarios and at the valve capacity, the robustness margins of every controller, and a
Monte Carlo ranking of all of them: the comparison the thesis set out to make, under
uncertain parameters. Every statement with a number is computed from the study.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

from smismo.control import catalogue
from smismo.control.margins import loop_margins
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.report.simulation_figures import COMPARISON_FIGURES
from smismo.report.tables import (
    comparison_table,
    margins_label,
    margins_table,
    step_time_table,
)
from smismo.study.comparison import ComparisonRun
from smismo.study.ranking import Ranked, rank_controllers, ranking_table
from smismo.study.thesis import RANKING_SEED, ThesisStudy, comparison_runs
from smismo.study.uncertainty import PARAMETERS, default_uncertainty, uncertainty_to_document
from smismo.thesis import THESIS
from smismo.units import BAR

__all__ = ["beyond_the_thesis"]


def beyond_the_thesis(report: Report, study: ThesisStudy) -> None:
    """Append section 8 to ``report``."""
    report.add(Heading("8 Beyond the thesis"))
    report.add(
        Paragraph(
            "The thesis names gain scheduling and other controllers as future work. This "
            "section adds gain-scheduled LQI and LQG-I, an H-infinity mixed-sensitivity "
            "controller and two predictive controllers that respect the valve limits, "
            "measures every controller's robustness margins, and ranks all of them over "
            "draws of uncertain plant parameters."
        )
    )
    _gain_scheduling(report, study)
    _robust_and_predictive(report, study)
    _margins(report, study)
    _ranking(report, study)


def _table(report: Report, name: str, caption: str, runs: Sequence[ComparisonRun]) -> None:
    header, rows = comparison_table([run.summary for run in runs])
    report.add(
        Table(name=name, caption=caption, header=tuple(header), rows=tuple(map(tuple, rows)))
    )


def _figures(report: Report, stem: str, caption: str, runs: Sequence[ComparisonRun]) -> None:
    results = [run.result for run in runs]
    for kind, what in (("velocity", "Velocity"), ("pressures", "Pressures")):
        report.figure(
            f"{stem}_{kind}",
            f"{what}: {caption}",
            functools.partial(COMPARISON_FIGURES[kind], results),
        )


def _by_name(runs: Sequence[ComparisonRun]) -> dict[str, ComparisonRun]:
    return {run.summary.label: run for run in runs}


def _gain_scheduling(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("8.1 Gain scheduling along the stroke", level=3))
    report.add(
        Paragraph(
            "The scheduled LQI and LQG-I are designed at 13 positions from 1 % to 99 % of the "
            "stroke and interpolate their matrices on the measured position (bumpless); they "
            "run on the full-stroke scenario, 0.02 m to L - 0.02 m and back at 0.05 m/s "
            "against 100 kN with 10 % noise, where the pressure dynamics change several-fold."
        )
    )
    outcome = study.comparisons.get("full-stroke")
    if outcome is None or not outcome.ok:
        report.add(Paragraph(f"Not run: {outcome.error if outcome else 'missing'}"))
        return
    runs = comparison_runs(study, "full-stroke")
    _table(report, "comparison_full_stroke", "full-stroke: the whole run", runs)
    end = {name: run.summary.end_rmse for name, run in _by_name(runs).items()}
    lqg, lqg_gs = end.get("lqg-i", math.nan), end.get("lqg-i-gs", math.nan)
    lqi, lqi_gs = end.get("lqi", math.nan), end.get("lqi-gs", math.nan)
    report.add(
        Paragraph(
            "In the outer 10 % of the stroke the mid-stroke LQG-I tracks with an RMSE of "
            f"{lqg:.4f} m/s, the scheduled one with {lqg_gs:.4f} m/s; the mid-stroke LQI with "
            f"{lqi:.4f} m/s, scheduled {lqi_gs:.4f} m/s. Near the cap end the piston chamber "
            "holds a few hundred cm^3 and the plant is several times faster than at "
            "mid-stroke: the Kalman filter's mid-stroke model no longer matches it."
        )
    )
    _figures(report, "full_stroke", "full stroke", runs)


def _merged(study: ThesisStudy, name: str) -> list[ComparisonRun]:
    """The thesis' LQI and LQG-I (with anti-windup on the nonlinear plant), then the new."""
    suffix = "" if name == "linear" else "+aw"
    thesis = _by_name(comparison_runs(study, name))
    picked = [thesis[c + suffix] for c in ("lqi", "lqg-i") if c + suffix in thesis]
    return picked + comparison_runs(study, f"beyond-{name}")


def _robust_and_predictive(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("8.2 H-infinity and predictive control", level=3))
    report.add(
        Paragraph(
            "**hinf** is the suboptimal H-infinity controller (1.1 times the optimal gamma) "
            "of the mixed-sensitivity problem on the tracking errors of v and p_r: |S| below "
            "the inverse of W1 (both loops faster than 10 rad/s, sensitivity peak below 2, "
            "steady-state error below 1e-4), |K S| below 10 on the scaled commands, and a 30 % "
            "valve disturbance weighted so that the controller damps the piston-mass mode "
            "rather than cancelling it. **mpc** is the thesis' discrete LQI solving, at every "
            "sample, its own cost over 20 samples with the LQI's Riccati matrix as terminal "
            "cost and the valve limits as constraints (OSQP); without active limits it is the "
            "LQI exactly. **mpc-kf** is the same on the LQG-I's Kalman filter. The thesis' LQI "
            "and LQG-I are shown beside them. On the nonlinear plant every controller runs "
            "with anti-windup: back-calculation of the integrators, and for H-infinity, "
            "which has none, its states driven by the applied commands (observer form, "
            "poles from 10 rad/s)."
        )
    )
    for name in ("linear", "horizontal", "vertical"):
        outcome = study.comparisons.get(f"beyond-{name}")
        if outcome is None or not outcome.ok:
            report.add(Paragraph(f"{name}: not run ({outcome.error if outcome else 'missing'})"))
            continue
        scenario = study.scenarios[name]
        _table(report, f"beyond_{name}", f"{scenario.name}", _merged(study, name))
    capacity = study.comparisons.get("valve-capacity")
    if capacity is not None and capacity.ok:
        runs = comparison_runs(study, "valve-capacity")
        report.add(
            Paragraph(
                "At the valve capacity: velocity steps of +-0.06 m/s against 100 kN without "
                "noise. Extending at 0.06 m/s while holding 20 bar is beyond the rod valve's "
                "reach, so the valves stay at their limits for seconds."
            )
        )
        _table(report, "beyond_valve_capacity", "valve-capacity", runs)
        report.add(Paragraph(_capacity_text(runs)))
        _figures(report, "valve_capacity", "valve capacity", runs)
    _step_times(report, study)


def _capacity_text(runs: Sequence[ComparisonRun]) -> str:
    by_name = _by_name(runs)
    pressure = {name: run.summary.rod_pressure_rmse / BAR for name, run in by_name.items()}
    planned = {
        name: float(abs(run.result.raw_command).max())
        for name, run in by_name.items()
        if name.startswith("mpc")
    }
    parts = [
        f"{name} {value:.2f} bar" for name, value in sorted(pressure.items(), key=lambda x: x[1])
    ]
    limits = ", ".join(f"{name} {value:.6f}" for name, value in planned.items())
    return (
        "The rod pressure's RMSE, best first: "
        + ", ".join(parts)
        + f". The largest planned command of the predictive controllers: {limits} (the "
        "limit is 1): they plan within the limits, where the others' commands are clipped."
    )


def _step_times(report: Report, study: ThesisStudy) -> None:
    results = [
        run.result
        for key in ("beyond-linear", "beyond-horizontal", "beyond-vertical", "valve-capacity")
        for run in comparison_runs(study, key)
        if run.result.step_time is not None
    ]
    header, rows = step_time_table(results)
    if not rows:
        return
    for row, result in zip(rows, results, strict=True):
        row[0] = f"{row[0]} ({result.scenario.name})"
    report.add(
        Table(
            name="mpc_step_times",
            caption="Wall time per control step of the predictive controllers on this machine "
            "(sample time 1 ms): the programme update, the solve where the limits bind, the "
            "integrator and filter update",
            header=tuple(header),
            rows=tuple(map(tuple, rows)),
        )
    )
    report.add(
        Paragraph(
            "Most samples need no solver: where the unconstrained plan stays within the "
            "limits it is the exact solution. The worst steps include the machine's own "
            "interruptions (a shared one here); `benchmarks/bench_mpc.py` sets them against "
            "a peer loop running the LQI's plain step and reports OSQP's own solve times."
        )
    )


def _margins(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("8.3 Robustness margins", level=3))
    controllers = [run.controller for run in comparison_runs(study, "linear")]
    controllers += [run.controller for run in comparison_runs(study, "beyond-linear")]
    if not controllers:
        report.add(Paragraph("Not run: the linear comparison could not be computed."))
        return
    margins = [loop_margins(controller) for controller in controllers]
    header, rows = margins_table(controllers, margins)
    report.add(
        Table(
            name="margins",
            caption="Sensitivity peaks and the margins they guarantee, on the sampled linear "
            "model at the linearisation point, loop broken at the valves",
            header=tuple(header),
            rows=tuple(map(tuple, rows)),
        )
    )
    labelled = sorted(
        zip(map(margins_label, controllers), margins, strict=True),
        key=lambda item: item[1].input_peak,
    )
    report.add(
        Paragraph(
            "Robustness, which the thesis does not quantify: the input sensitivity peak "
            "bounds the simultaneous gain and phase changes at both valves the loop "
            "tolerates. From most to least robust: "
            + ", ".join(
                f"{name} {m.input_peak:.3g} ({m.phase_margin:.0f} deg)" for name, m in labelled
            )
            + ". A peak of 1 is the LQ optimum's guarantee (gain factors from 0.5 up, 60 deg); "
            "a peak of 7 leaves about 15 % of gain change. The predictive controllers have "
            "the margins of the LQ law they extend while the limits are inactive."
        )
    )


def _ranking(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("8.4 Which controller? A Monte Carlo ranking", level=3))
    ranges = []
    for name, entry in uncertainty_to_document(default_uncertainty()).items():
        ((kind, (low, high)),) = entry.items()
        ranges.append(f"{name} {kind} {low:g} to {high:g} {PARAMETERS[name][0]}")
    report.add(
        Paragraph(
            f"Every controller ran the thesis' horizontal and vertical scenarios on "
            f"{study.ranking_samples} draws of the uncertain parameters ("
            + "; ".join(ranges)
            + "), the same draws and the same noise for each "
            "(paired), with anti-windup where it applies. The ranking puts controllers that "
            "finished every draw first, then orders by the mean velocity RMSE; the paired "
            "difference to the first with its 95 % interval tells whether places are apart."
        )
    )
    winners: dict[str, Ranked] = {}
    thesis_best: dict[str, Ranked] = {}
    for name in ("horizontal", "vertical"):
        outcome = study.rankings.get(name)
        if outcome is None or not outcome.ok:
            report.add(Paragraph(f"{name}: not run ({outcome.error if outcome else 'missing'})"))
            continue
        ranked = rank_controllers(outcome.value)
        winners[name] = ranked[0]
        thesis_best[name] = next(
            entry for entry in ranked if catalogue.entry(entry.controller).thesis
        )
        header, rows = ranking_table(ranked)
        report.add(
            Table(
                name=f"ranking_{name}",
                caption=f"Ranking, {name} mounting ({study.ranking_samples} draws)",
                header=tuple(header),
                rows=tuple(map(tuple, rows)),
            )
        )
    if winners:
        report.add(Paragraph(_verdict(winners, thesis_best, study)))


def _verdict(winners: dict[str, Ranked], thesis_best: dict[str, Ranked], study: ThesisStudy) -> str:
    thesis = THESIS["conclusion"]
    found = "; ".join(
        f"{name}: {entry.controller} ({1e3 * entry.velocity_rmse:.2f} mm/s, p_r "
        f"{entry.rod_pressure_rmse / BAR:.2f} bar; lowest in {100 * entry.best_share:.0f} % "
        "of the draws)"
        for name, entry in winners.items()
    )
    new = sorted(
        {e.controller for e in winners.values() if not catalogue.entry(e.controller).thesis}
    )
    among = "; ".join(
        f"{name}: {entry.controller} ({1e3 * entry.velocity_rmse:.2f} mm/s, p_r "
        f"{entry.rod_pressure_rmse / BAR:.2f} bar)"
        for name, entry in thesis_best.items()
    )
    rerun = (
        "(A quick report: 10 s scenarios and few draws; without `--quick` the full ones.)"
        if study.quick
        else f"`smismo study montecarlo --controllers all --anti-windup --samples "
        f"{study.ranking_samples} --seed {RANKING_SEED} --scenario thesis-horizontal --out DIR` "
        "reruns the horizontal table (thesis-vertical the vertical one) with every run's row."
    )
    return (
        f"First by the velocity RMSE: {found}. The thesis found "
        f"{thesis['horizontal'].upper()} best horizontally and "
        f"{thesis['vertical'].upper()} vertically"
        + (f"; of the controllers beyond it, {', '.join(new)} comes first here" if new else "")
        + f". Among the thesis' own five: {among}. "
        + rerun
    )
