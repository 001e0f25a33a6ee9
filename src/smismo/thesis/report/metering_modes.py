"""Section 10 of the report: independent metering's modes and a planned pressure level.

The thesis holds the rod pressure at 20 bar and lets each valve take either line. This
section runs its LQI (anti-windup on) three ways on the thesis' scenarios and a press's
work cycle (:data:`smismo.study.savings.MODE_CHOICES`), sets their energy, tracking and
switching side by side, and gives the saving's spread over the default uncertainty.
Every statement with a number is computed from the runs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from smismo.control.metering_modes import ModeSupervisor, PressurePlanner
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.report.metering_figures import mode_timeline_figure
from smismo.report.metering_tables import metering_baseline, metering_table
from smismo.study.comparison import ComparisonRun
from smismo.study.savings import SavingStudy, saving
from smismo.study.uncertainty import default_uncertainty
from smismo.thesis.outline import METERING_SEED
from smismo.thesis.study import ThesisStudy, comparison_runs
from smismo.units import BAR, KILOJOULE

__all__ = ["metering_modes"]

_WAYS = {
    "lqi+aw": "normal (thesis, 20 bar)",
    "lqi-powered+aw": "powered modes, planned pressure",
    "lqi-modes+aw": "every mode, planned pressure",
}
"""The three ways' column titles, by the runs' labels."""


def metering_modes(report: Report, study: ThesisStudy, number: int) -> None:
    """Append the section (numbered ``number``) to ``report``."""
    report.add(Heading(f"{number} Independent metering: modes and a planned pressure"))
    planner = PressurePlanner()
    report.add(
        Paragraph(
            "Each chamber's valve is free, so a controller may keep it on one line (supply "
            "or tank) for the whole of a motion, plan the rod pressure as low as the load "
            "allows, and regenerate. The thesis' LQI (anti-windup on) was run three ways: "
            "as the thesis runs it (20 bar, each valve free to cross to the other line), in "
            "the powered modes only (extension and retraction, each valve kept on its "
            "mode's line, the rod pressure planned: the lowest with "
            f"{planner.cavitation_margin / BAR:g} bar to cavitation, {planner.opening:g} of "
            f"a valve's opening and {planner.least_drop / BAR:g} bar across a valve metering "
            "out), and with every mode switched by the supervisor (high-side regeneration "
            "extending, low-side regeneration under an overrunning load), each mode with its "
            "own design. The supply is the thesis' constant-pressure pump, so the pump's "
            "energy is p_s Q_s: only less pump flow saves energy."
        )
    )
    for name in ("horizontal", "vertical", "press-cycle"):
        key = f"metering-{name}"
        if key not in study.comparisons:
            continue
        runs = comparison_runs(study, key)
        if not runs:
            outcome = study.comparisons[key]
            report.add(Paragraph(f"{name}: not run ({outcome.error})"))
            continue
        scenario, stem = study.scenarios[key], f"metering_{name.replace('-', '_')}"
        results = [run.result for run in runs]
        for suffix, caption, (header, rows) in (
            ("", f"Three ways to run the LQI: {scenario.name} ({scenario.duration:g} s)",
             _side_by_side(runs)),
            ("_modes", f"The modes of {scenario.name}: time, energy, switching",
             metering_table(results)),
        ):  # fmt: skip
            report.add(Table(name=stem + suffix, caption=caption, header=tuple(header),
                             rows=tuple(map(tuple, rows))))  # fmt: skip
        auto = next((r for r in results if r.controller.endswith("-modes")), None)
        if auto is not None:
            report.figure(
                stem,
                f"Modes, pressures and pump power: {scenario.name}",
                functools.partial(mode_timeline_figure, auto, metering_baseline(auto, results)),
            )
        report.add(Paragraph(_verdict(runs, scenario.name)))
    _monte_carlo(report, study)


def _by_label(runs: Sequence[ComparisonRun]) -> dict[str, ComparisonRun]:
    return {run.summary.label: run for run in runs}


def _side_by_side(runs: Sequence[ComparisonRun]) -> tuple[list[str], list[list[str]]]:
    found = _by_label(runs)
    shown = [label for label in _WAYS if label in found]
    normal = found.get("lqi+aw")
    header = ["quantity", *(_WAYS[label] for label in shown)]

    def row(title: str, value: Callable[[ComparisonRun], str]) -> list[str]:
        return [title, *(value(found[label]) for label in shown)]

    rows = [
        row("RMSE v [mm/s]", lambda r: f"{1e3 * r.summary.velocity_rmse:.2f}"),
        row("pump energy p_s Q_s [kJ]", lambda r: f"{r.summary.energy.pump / KILOJOULE:.1f}"),
        row("throttling losses in the valves [kJ]", lambda r: f"{_losses(r) / KILOJOULE:.1f}"),
        row(
            "pump energy saved against normal [%]",
            lambda r: "-" if normal is None else f"{100 * saving(r.result, normal.result):.1f}",
        ),
        row("lowest absolute chamber pressure [bar]", lambda r: f"{_absolute(r) / BAR:.2f}"),
        row(
            "energy balance residual [% of pump]",
            lambda r: f"{100 * r.summary.energy.residual_share:.4f}",
        ),
    ]
    return header, rows


def _losses(run: ComparisonRun) -> float:
    """Both valves' throttling losses [J]."""
    return run.summary.energy.piston_valve_loss + run.summary.energy.rod_valve_loss


def _absolute(run: ComparisonRun) -> float:
    """The run's lowest chamber pressure, absolute [Pa]."""
    return run.summary.lowest_pressure + run.result.system.fluid.atmospheric_pressure


def _verdict(runs: Sequence[ComparisonRun], scenario: str) -> str:
    found = _by_label(runs)
    normal, auto = found.get("lqi+aw"), found.get("lqi-modes+aw")
    powered = found.get("lqi-powered+aw")
    if normal is None or auto is None:
        return f"{scenario}: the comparison is incomplete."
    ratio = auto.summary.velocity_rmse / normal.summary.velocity_rmse
    text = (
        f"On {scenario} every mode saves {100 * saving(auto.result, normal.result):.1f} % of "
        f"the pump energy at {100 * (ratio - 1):+.1f} % velocity RMSE"
    )
    if powered is not None:
        saved = saving(powered.result, normal.result)
        text += f"; the powered modes alone save {100 * saved:.1f} %"
        if saved > 0.0:
            text += (
                " (each valve kept on its line: the thesis' LQI has a valve on the other "
                f"line than its motion's in {100 * _crossed(normal):.0f} % of the samples in "
                "motion, its commands pushed across zero by the sensor noise, and each "
                "crossing draws oil from the supply and dumps it to tank)"
            )
    return text + f" ({'within' if ratio <= 1.1 else 'beyond'} the 10 % allowed)."


def _crossed(run: ComparisonRun) -> float:
    """The share of samples in motion with a valve on the other line than the direction's."""
    result = run.result
    reference = result.velocity_reference
    moving = np.abs(reference) > ModeSupervisor().hold_velocity
    direction = np.sign(reference[moving])[:, None]
    # extending: piston valve to supply (+), rod valve to tank (+); retracting: both -
    return float(np.mean(np.any(result.command[moving] * direction < 0.0, axis=1)))


def _monte_carlo(report: Report, study: ThesisStudy) -> None:
    studies: dict[str, SavingStudy] = {}
    for name, outcome in study.savings.items():
        if outcome.ok:
            studies[name] = outcome.value
        else:
            report.add(Paragraph(f"Monte Carlo of the saving, {name}: not run ({outcome.error})"))
    if not studies:
        return
    space = ", ".join(default_uncertainty().names)
    draws = {len(s.saving) for s in studies.values()}
    report.add(
        Paragraph(
            f"The saving over the default uncertainty ({space}; uniform ranges of section 8.4): "
            f"{'/'.join(map(str, sorted(draws)))} draws per scenario, both ways designed on the "
            f"nominal plant and run on the same drawn plant and noise (seed {METERING_SEED})."
        )
    )
    rows = []
    for name, found in studies.items():
        mean, low, high = found.interval()
        ratio_mean = found.interval(found.rmse_ratio)[0]
        rows.append(
            (
                name,
                str(found.saving.size),
                f"{100 * mean:.1f}",
                f"{100 * low:.1f} to {100 * high:.1f}",
                f"{ratio_mean:.3f}",
                f"{float(found.rmse_ratio.max()):.3f}",
                f"{float(found.lowest_absolute_pressure.min()) / BAR:.2f}",
                f"{100 * float(found.residual_share.max()):.4f}",
            )
        )
    report.add(
        Table(
            name="metering_saving",
            caption="Pump energy saved with every mode against the thesis' LQI, over drawn plants",
            header=(
                "scenario",
                "draws",
                "saving, mean [%]",
                "saving, 2.5 to 97.5 % of draws [%]",
                "RMSE v with / without modes, mean [-]",
                "RMSE v ratio, largest [-]",
                "lowest absolute pressure [bar]",
                "largest balance residual [% of pump]",
            ),
            rows=tuple(rows),
        )
    )
