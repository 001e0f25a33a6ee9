"""Section 9 of the report: the controllers on a real axis.

The thesis' loops read perfect sensors and drive ideal valves. This section runs every
controller with the sensors, valves and timing of a real machine
(:data:`smismo.study.real_axis.REALISTIC`, the values and their sources in a table), sets
their delay margins beside it, and ranks them over draws of a delay of every measurement
and a valve dead band. Every statement with a number is computed from the study.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

from smismo.control import catalogue
from smismo.control.margins import delay_margin
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.report.simulation_figures import COMPARISON_FIGURES
from smismo.study.comparison import ComparisonRun
from smismo.study.ranking import Ranked, rank_controllers, ranking_table
from smismo.study.real_axis import AXIS_DEAD_BAND, AXIS_DELAY, AXIS_SEED, REALISTIC, SOURCES
from smismo.thesis.numbers import THESIS
from smismo.thesis.study import ThesisStudy, comparison_runs
from smismo.units import BAR

__all__ = ["on_a_real_axis"]


def on_a_real_axis(report: Report, study: ThesisStudy, number: int) -> None:
    """Append the section (numbered ``number``) to ``report``."""
    report.add(Heading(f"{number} On a real axis"))
    report.add(
        Paragraph(
            "The thesis' controllers read perfect sensors at each sample instant and drive "
            "valves that answer any command at once. A machine measures through transducers "
            "and a field bus, converts with a finite resolution, and meters through "
            "overlapped spools. The "
            "thesis' scenarios were run again with every controller (anti-windup where it "
            "applies) on the axis of the next table; the values are typical of the data "
            "sheets of their classes of device, not those of one product."
        )
    )
    report.add(
        Table(
            name="real_axis",
            caption="The real axis: each effect, its value and where the value comes from",
            header=("effect", "value", "source"),
            rows=tuple(SOURCES),
        )
    )
    ideal: dict[str, list[ComparisonRun]] = {}
    real: dict[str, list[ComparisonRun]] = {}
    for name in ("horizontal", "vertical"):
        real[name] = comparison_runs(study, f"axis-{name}")
        ideal[name] = _ideal_runs(study, name, [run.summary.label for run in real[name]])
        if not real[name]:
            outcome = study.comparisons.get(f"axis-{name}")
            report.add(Paragraph(f"{name}: not run ({outcome.error if outcome else 'missing'})"))
            continue
        header, rows = _side_by_side(ideal[name], real[name])
        report.add(
            Table(
                name=f"real_axis_{name}",
                caption=f"Ideal and real axis, {name} mounting (thesis scenario)",
                header=tuple(header),
                rows=tuple(map(tuple, rows)),
            )
        )
        report.figure(
            f"real_axis_{name}_velocity",
            f"Velocity on a real axis, {name} mounting",
            functools.partial(COMPARISON_FIGURES["velocity"], [run.result for run in real[name]]),
        )
    if real["horizontal"]:
        report.add(Paragraph(_margins_text(real["horizontal"])))
    ranked = _monte_carlo(report, study)
    report.add(Paragraph(_verdict(study, ideal, real, ranked)))


def _ideal_runs(study: ThesisStudy, name: str, labels: Sequence[str]) -> list[ComparisonRun]:
    """The ideal axis' runs of the controllers ``labels`` (the thesis' and beyond)."""
    found = {
        run.summary.label: run
        for key in (name, f"beyond-{name}")
        for run in comparison_runs(study, key)
    }
    return [found[label] for label in labels if label in found]


def _rmse(run: ComparisonRun | None, metric: str, scale: float, digits: str) -> str:
    if run is None:
        return "-"
    value = getattr(run.summary, metric)
    return format(value / scale, digits) if math.isfinite(value) else run.summary.status


def _places(runs: Sequence[ComparisonRun]) -> dict[str, int]:
    """Each run's place by the velocity RMSE (runs that did not finish last)."""

    def key(run: ComparisonRun) -> float:
        value = run.summary.velocity_rmse
        return value if math.isfinite(value) else math.inf

    return {run.summary.label: place for place, run in enumerate(sorted(runs, key=key), 1)}


def _side_by_side(
    ideal: Sequence[ComparisonRun], real: Sequence[ComparisonRun]
) -> tuple[list[str], list[list[str]]]:
    header = [
        "controller",
        "RMSE v, ideal [mm/s]",
        "RMSE v, real axis [mm/s]",
        "RMSE p_r, ideal [bar]",
        "RMSE p_r, real axis [bar]",
        "at a valve limit, real axis [s]",
        "place, ideal",
        "place, real axis",
    ]
    by_label = {run.summary.label: run for run in ideal}
    ideal_places, real_places = _places(ideal), _places(real)
    rows = []
    for run in real:
        label = run.summary.label
        before = by_label.get(label)
        rows.append(
            [
                label,
                _rmse(before, "velocity_rmse", 1e-3, ".2f"),
                _rmse(run, "velocity_rmse", 1e-3, ".2f"),
                _rmse(before, "rod_pressure_rmse", BAR, ".2f"),
                _rmse(run, "rod_pressure_rmse", BAR, ".2f"),
                f"{run.summary.saturation_time:.2f}",
                str(ideal_places.get(label, "-")),
                str(real_places[label]),
            ]
        )
    return header, rows


def _margins_text(runs: Sequence[ComparisonRun]) -> str:
    sensors = REALISTIC.sensors
    margins = sorted(
        ((run.summary.label, delay_margin(run.controller)) for run in runs),
        key=lambda item: item[1],
    )
    listed = ", ".join(
        f"{label} {1e3 * value:.3g} ms" if math.isfinite(value) else f"{label} over 200 ms"
        for label, value in margins
    )
    return (
        "How much delay each loop takes before it goes unstable (every measurement delayed "
        f"alike, on the sampled linear loop at the linearisation point; section 8.3): {listed}. "
        f"The real axis above delays the measurements by {1e3 * sensors.v.delay:g} ms, the "
        f"commands by {1e3 * REALISTIC.command_delay:g} ms more and lags the transducers by "
        f"{1e3 * sensors.p_p.lag:g} ms."
    )


def _monte_carlo(report: Report, study: ThesisStudy) -> dict[str, list[Ranked]]:
    report.add(
        Paragraph(
            f"A Monte Carlo ranking over what a real axis adds most: {study.ranking_samples} "
            f"draws per mounting of a delay of every measurement, uniform from "
            f"{1e3 * AXIS_DELAY[0]:g} to {1e3 * AXIS_DELAY[1]:g} ms, and a valve dead band, "
            f"uniform from {100 * AXIS_DEAD_BAND[0]:g} to {100 * AXIS_DEAD_BAND[1]:g} %, the "
            "plant otherwise nominal, every controller on the same draws and the same noise "
            f"(seed {AXIS_SEED}), ranked as in section 8.4."
        )
    )
    rankings: dict[str, list[Ranked]] = {}
    for name in ("horizontal", "vertical"):
        outcome = study.rankings.get(f"axis-{name}")
        if outcome is None or not outcome.ok:
            report.add(Paragraph(f"{name}: not run ({outcome.error if outcome else 'missing'})"))
            continue
        ranked = rank_controllers(outcome.value)
        rankings[name] = ranked
        header, rows = ranking_table(ranked)
        report.add(
            Table(
                name=f"real_axis_ranking_{name}",
                caption=f"Ranking over delay and dead band, {name} mounting "
                f"({study.ranking_samples} draws)",
                header=tuple(header),
                rows=tuple(map(tuple, rows)),
            )
        )
    return rankings


def _first(runs: Sequence[ComparisonRun], thesis_only: bool = False) -> str:
    chosen = [r for r in runs if catalogue.entry(r.summary.controller).thesis or not thesis_only]
    places = _places(chosen)
    return min(places, key=places.__getitem__) if places else "-"


def _order(ranked: Sequence[Ranked]) -> list[str]:
    return [entry.controller for entry in ranked]


def _verdict(
    study: ThesisStudy,
    ideal: dict[str, list[ComparisonRun]],
    real: dict[str, list[ComparisonRun]],
    rankings: dict[str, list[Ranked]],
) -> str:
    thesis = THESIS["conclusion"]
    parts = []
    for name in ("horizontal", "vertical"):
        if not real[name]:
            continue
        unfinished = [r.summary.label for r in real[name] if r.summary.status != "ok"]
        text = (
            f"{name}: the thesis found {thesis[name].upper()} best; on the ideal axis here "
            f"{_first(ideal[name])} comes first ({_first(ideal[name], True)} of the thesis' "
            f"own), on the real axis {_first(real[name])} ({_first(real[name], True)})"
            + (f", {', '.join(unfinished)} not within the plant's range" if unfinished else "")
        )
        ranked = rankings.get(name)
        if ranked:
            best_own = next(e for e in ranked if catalogue.entry(e.controller).thesis)
            text += (
                f"; over delay and dead band {ranked[0].controller} "
                f"({1e3 * ranked[0].velocity_rmse:.2f} mm/s mean; {best_own.controller} of "
                f"the thesis' own, {1e3 * best_own.velocity_rmse:.2f} mm/s), the worst "
                f"{ranked[-1].controller} ({1e3 * ranked[-1].velocity_rmse:.1f} mm/s)"
            )
            over_plant = study.rankings.get(name)
            if over_plant is not None and over_plant.ok:
                before = _order(rank_controllers(over_plant.value))
                after = _order(ranked)
                text += (
                    ", in the same order as over the plant's uncertain parameters (8.4)"
                    if before == after
                    else f", in the order {', '.join(after)} (over the plant's uncertain "
                    f"parameters, 8.4: {', '.join(before)})"
                )
        parts.append(text)
    if not parts:
        return "How the thesis' conclusion changes: not run."
    return "How the thesis' conclusion changes. " + "; ".join(parts) + "."
