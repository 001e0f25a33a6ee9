"""Section 8 of the report: beyond the thesis.

Gain scheduling along the stroke, H-infinity and predictive control on the thesis'
scenarios and at the valve capacity, the robustness margins of every controller, and a
Monte Carlo ranking of all of them: the comparison the thesis set out to make, under
uncertain parameters. Every statement with a number is computed from the study.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import numpy as np

from smismo.control import PredictiveController, catalogue
from smismo.control.controller import COMMAND_LIMIT
from smismo.control.margins import LoopMargins, guaranteed_margins, loop_margins
from smismo.control.scheduling import SCHEDULE_GRID
from smismo.errors import SmismoError
from smismo.linear import linearise, modes
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.report.simulation_figures import COMPARISON_FIGURES
from smismo.report.tables import (
    comparison_table,
    margins_label,
    margins_table,
    step_time_table,
)
from smismo.simulation.setup import PRESSURE_MARGIN
from smismo.study.comparison import END_FRACTION, ComparisonRun
from smismo.study.ranking import CONFIDENCE, Ranked, rank_controllers, ranking_table
from smismo.study.uncertainty import PARAMETERS, default_uncertainty, uncertainty_to_document
from smismo.thesis.numbers import THESIS
from smismo.thesis.outline import BASELINES, RANKING_SEED
from smismo.thesis.report.introduction import shortened
from smismo.thesis.study import ThesisStudy, comparison_runs
from smismo.trim import operating_point_for
from smismo.units import BAR, KILONEWTON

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
    scenario = study.scenarios.get("full-stroke")
    outcome = study.comparisons.get("full-stroke")
    if scenario is None or outcome is None or not outcome.ok:
        report.add(Paragraph(f"Not run: {outcome.error if outcome else 'missing'}"))
        return
    runs = comparison_runs(study, "full-stroke")
    scheduled = [run for run in runs if catalogue.entry(run.summary.controller).scheduled]
    margin = scenario.start_position or 0.0
    speed = max(abs(segment.value) for segment in scenario.velocity_reference)
    load = float(np.max(np.abs(scenario.load.forces)))
    report.add(
        Paragraph(
            f"The scheduled {' and '.join(_upper(r.summary.controller) for r in scheduled)} are "
            f"designed at {len(SCHEDULE_GRID)} positions from {100 * SCHEDULE_GRID[0]:g} % to "
            f"{100 * SCHEDULE_GRID[-1]:g} % of the stroke and interpolate their matrices on the "
            "measured position (bumpless); they run on the full-stroke scenario, "
            f"{margin:g} m to L - {margin:g} m and back at {speed:g} m/s against "
            f"{load / KILONEWTON:g} kN with {100 * scenario.noise_level:g} % noise."
        )
    )
    _table(report, "comparison_full_stroke", "full-stroke: the whole run", runs)
    end = {name: run.summary.end_rmse for name, run in _by_name(runs).items()}
    pairs = [
        (base, name)
        for name in catalogue.names(scheduled=True)
        for base in [catalogue.entry(name).base]
        if base is not None and base in end and name in end
    ]
    fraction = 100 * END_FRACTION
    report.add(
        Paragraph(
            f"In the outer {fraction:g} % of the stroke the velocity RMSE is "
            + "; ".join(
                f"{end[base]:.4f} m/s with the mid-stroke {_upper(base)}, {end[name]:.4f} m/s "
                "scheduled"
                for base, name in pairs
            )
            + ". "
            + _cap_end(study)
        )
    )
    _figures(report, "full_stroke", "full stroke", runs)


def _upper(name: str) -> str:
    return name.upper()


def linearised_pair(op: object) -> complex:
    """The complex pole of the linear model at operating point ``op`` (upper half) [rad/s]."""
    poles = modes(linearise(op)).poles  # type: ignore[arg-type]
    pair = poles[poles.imag > 0]
    return complex(pair[0]) if pair.size else complex("nan")


def _cap_end(study: ThesisStudy) -> str:
    """How much smaller and faster the plant is at the schedule's cap end than mid-stroke."""
    system = study.system
    grid = np.array(SCHEDULE_GRID) * system.cylinder.stroke
    condition = study.condition
    middle = operating_point_for(system, condition)
    near = operating_point_for(system, dataclasses.replace(condition, position=float(grid[0])))
    volume = system.cylinder.dead_volume_piston + system.cylinder.piston_area * grid[0]
    mid_volume = system.cylinder.dead_volume_piston + system.cylinder.piston_area * middle.position
    fast = abs(linearised_pair(near))
    slow = abs(linearised_pair(middle))
    return (
        f"At {grid[0]:.3g} m the piston chamber holds {1e6 * volume:.0f} cm^3 against "
        f"{1e3 * mid_volume:.1f} l at mid-stroke, and the plant's complex pair is "
        f"{fast / slow:.1f} times as fast ({fast:.0f} against {slow:.0f} rad/s): a mid-stroke "
        "model no longer matches it there."
    )


def _merged(study: ThesisStudy, name: str) -> list[ComparisonRun]:
    """The thesis' LQI and LQG-I (with anti-windup on the nonlinear plant), then the new."""
    anti_windup = name != "linear"
    thesis = {
        run.summary.controller: run
        for run in comparison_runs(study, name)
        if run.summary.anti_windup == anti_windup
    }
    picked = [thesis[base] for base in BASELINES if base in thesis]
    return picked + comparison_runs(study, f"beyond-{name}")


def _robust_and_predictive(report: Report, study: ThesisStudy) -> None:
    report.add(Heading("8.2 H-infinity and predictive control", level=3))
    runs = [run for key in ("beyond-linear", "beyond-horizontal")
            for run in comparison_runs(study, key)]  # fmt: skip
    report.add(Paragraph(_beyond_text(runs)))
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
        report.add(Paragraph(_capacity_intro(study)))
        _table(report, "beyond_valve_capacity", "valve-capacity", runs)
        report.add(Paragraph(_capacity_text(runs)))
        _figures(report, "valve_capacity", "valve capacity", runs)
    _step_times(report, study)


def _beyond_text(runs: Sequence[ComparisonRun]) -> str:
    """What H-infinity and the predictive controllers are, from the controllers that ran."""
    parts = []
    hinf = next((run.controller for run in runs if run.controller.design.feedback is not None),
                None)  # fmt: skip
    if hinf is not None:
        tuning = hinf.design.tuning
        bandwidth = tuning["bandwidth [rad/s]"]
        assert isinstance(bandwidth, list)
        gamma, optimal = float(tuning["gamma"]), float(tuning["optimal gamma"])  # type: ignore[arg-type]
        parts.append(
            f"**{hinf.name}** is the suboptimal H-infinity controller ({gamma / optimal:.2g} "
            "times the optimal gamma) of the mixed-sensitivity problem on the tracking errors "
            "of v and p_r: |S| below the inverse of W1 (both loops faster than "
            f"{min(bandwidth):g} rad/s, sensitivity peak below {tuning['sensitivity peak M']:g}, "
            f"steady-state error below {tuning['steady-state error A']:g}), |K S| below "
            f"{1.0 / float(tuning['effort weight']):g} on the scaled commands, and a "  # type: ignore[arg-type]
            f"{100 * float(tuning['input disturbance weight']):g} % valve disturbance "  # type: ignore[arg-type]
            "weighted so that the controller damps the piston-mass mode rather than "
            "cancelling it."
        )
    predictive = [
        run.controller for run in runs if isinstance(run.controller, PredictiveController)
    ]
    seen: dict[str, PredictiveController] = {}
    for controller in predictive:
        assert isinstance(controller, PredictiveController)
        seen.setdefault(controller.name, controller)
    for name, controller in seen.items():
        base = catalogue.entry(name).base or name
        on = "its Kalman filter's estimate" if controller.estimates else "the measured states"
        parts.append(
            f"**{name}** is the thesis' discrete {_upper(base)} on {on}, solving at every sample "
            f"its own cost over {controller.horizon} samples with the LQI's Riccati matrix as "
            "terminal cost and the valve limits as constraints (an exact active-set solve); "
            "without active limits "
            f"it is the {_upper(base)} exactly."
        )
    tracking = sorted({run.controller.tracking_time for run in runs if run.controller.anti_windup})
    if tracking:
        times = ", ".join(f"{t:g}" for t in tracking)
        poles = ", ".join(f"{1.0 / t:g}" for t in tracking)
        parts.append(
            f"The thesis' {' and '.join(map(_upper, BASELINES))} are shown beside them. On the "
            "nonlinear plant every controller runs with anti-windup: back-calculation of the "
            f"integrators with a tracking time of {times} s, and for H-infinity, which has "
            "none, its states driven by the applied commands (observer form, poles from "
            f"{poles} rad/s)."
        )
    return " ".join(parts)


def _capacity_intro(study: ThesisStudy) -> str:
    """The valve-capacity scenario, and why the valves cannot follow it."""
    scenario = study.scenarios["valve-capacity"]
    step = max(abs(segment.value) for segment in scenario.velocity_reference)
    load = float(np.max(np.abs(scenario.load.forces)))
    noise = "without noise" if scenario.noise_level == 0.0 else (
        f"with {100 * scenario.noise_level:g} % noise")  # fmt: skip
    text = (
        f"At the valve capacity: velocity steps of +-{step:g} m/s against "
        f"{load / KILONEWTON:g} kN {noise}."
    )
    try:
        operating_point_for(
            study.system,
            dataclasses.replace(
                study.condition, velocity=step, external_force=load,
                rod_pressure=scenario.rod_pressure_reference, piston_pressure=None,
            ),
        )  # fmt: skip
    except SmismoError as error:
        text += (
            f" Extending at {step:g} m/s while holding {scenario.rod_pressure_reference / BAR:g} "
            f"bar is beyond the valves' reach ({' '.join(str(error).split())}), so the valves "
            "stay at their limits for seconds."
        )
    return text


def _capacity_text(runs: Sequence[ComparisonRun]) -> str:
    by_name = _by_name(runs)
    pressure = {name: run.summary.rod_pressure_rmse / BAR for name, run in by_name.items()}
    planned = {
        name: float(abs(run.result.raw_command).max())
        for name, run in by_name.items()
        if isinstance(run.controller, PredictiveController)
    }
    parts = [
        f"{name} {value:.2f} bar" for name, value in sorted(pressure.items(), key=lambda x: x[1])
    ]
    limits = ", ".join(f"{name} {value:.6f}" for name, value in planned.items())
    return (
        "The rod pressure's RMSE, best first: "
        + ", ".join(parts)
        + f". The largest planned command of the predictive controllers: {limits} (the "
        f"limit is {COMMAND_LIMIT:g}): they plan within the limits, where the others' "
        "commands are clipped."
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
            f"(sample time {1e3 * results[0].scenario.sample_time:g} ms): the programme update, "
            "the solve where the limits bind, the integrator and filter update",
            header=tuple(header),
            rows=tuple(map(tuple, rows)),
        )
    )
    report.add(
        Paragraph(
            "Most samples need no solver: where the unconstrained plan stays within the "
            "limits it is the exact solution, computed in the simulator's compiled loop "
            "(timed by the processor's time-stamp counter); at a sample where the limits "
            "bind, the loop solves the programme itself, by smismo's dual active-set "
            "method warm-started from the last sample's working set, and a solve that "
            "reached its step cap would fall back to the clipped LQI (the fallbacks "
            "column). The worst steps include the machine's own interruptions (a shared "
            "one here); `benchmarks/bench_predictive.py` sets whole runs against the LQI "
            "and the solver against OSQP."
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
            + f". {_guarantees(labelled[-1][1])} The predictive controllers have the margins "
            "of the LQ law they extend while the limits are inactive."
        )
    )


def _guarantees(weakest: LoopMargins) -> str:
    """What the LQ optimum's peak of 1 and the weakest loop's peak guarantee."""
    (low, _), phase = guaranteed_margins(1.0)
    (weak_low, weak_high), _ = guaranteed_margins(weakest.input_peak)
    change = 100 * min(1.0 - weak_low, weak_high - 1.0)
    return (
        f"A peak of 1 is the LQ optimum's guarantee (gain factors from {low:g} up, "
        f"{phase:.0f} deg); the weakest, {weakest.input_peak:.3g}, leaves {change:.0f} % of "
        "gain change."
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
            "finished every draw (held its start, did not diverge) first, then orders by the "
            "mean velocity RMSE, counting beside each the draws whose chamber pressures left "
            f"the range from {study.system.model.cavitation_pressure / BAR:g} bar absolute "
            f"to the supply pressure plus {100 * PRESSURE_MARGIN:g} %; the paired "
            f"difference to the first with its {100 * CONFIDENCE:g} % interval tells whether "
            "places are apart."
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
        f"(A quick report: {shortened(study)}; without `--quick` the full ones.)"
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
