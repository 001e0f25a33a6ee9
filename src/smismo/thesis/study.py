"""The whole study of the thesis, end to end, as numbers (no plotting, no files).

:func:`run_thesis_study` computes, for a system and its linearisation point:

1. operating points (thesis Tables 6.1-6.11, A.2-A.6, 4.1) and the unreachable case;
2. the linear-model validation (thesis 5.3);
3. modes along the stroke (thesis 6.1) and the design model's poles (7.3);
4. the coupling analysis: RGA, RGA number, singular values, controllability (6.2);
5. the controller comparisons on the linear model (Table 7.4) and on the nonlinear plant,
   horizontal and vertical, with and without anti-windup (Tables 7.6, 7.8);
6. beyond the thesis: gain scheduling on the full-stroke scenario, H-infinity and
   predictive control on the thesis' scenarios and at the valve capacity, and a Monte
   Carlo ranking of every controller under uncertain parameters, both mountings.

Each section that cannot be computed for the given system (an operating point the valves
cannot hold, say) records the reason instead of stopping the study.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smismo.analysis.coupling import default_frequencies
from smismo.analysis.stroke import DEFAULT_POSITION_COUNT, chosen_positions
from smismo.config import Identification
from smismo.control import catalogue
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario
from smismo.study.comparison import ComparisonRun, design_point
from smismo.study.pools import WorkerPools
from smismo.thesis.monte_carlo import queue_monte_carlos
from smismo.thesis.outline import (
    AXIS_CONTROLLERS,
    QUICK_FREQUENCY_COUNT,
    QUICK_POSITION_COUNT,
    QUICK_RANKING_SAMPLES,
    RANKING_SAMPLES,
    Outcome,
    attempt,
    monte_carlo_scenarios,
    thesis_scenarios,
)
from smismo.thesis.sections import SECTIONS, Work

__all__ = ["ThesisStudy", "comparison_runs", "design_operating_point", "run_thesis_study"]


@dataclass(frozen=True, slots=True)
class ThesisStudy:
    """Every number of the study (see the module notes).

    Attributes
    ----------
    system : SystemParameters
    condition : OperatingCondition
        The linearisation point.
    is_thesis_system : bool
        Whether ``system`` is the thesis preset (then the thesis' numbers apply).
    identified : Identification or None
        The parameters of ``system`` fitted to a record, if it was identified.
    quick : bool
    operating_points : list of (dict, Outcome)
        Each case of the thesis' tables (its printed row) and the point found here.
    table_4_1 : Outcome
        The fixed-opening steady state of thesis Table 4.1.
    unreachable : Outcome
        The 270 kN / 0.05 m/s case: its error message, as the value, when it is unreachable.
    validation : Outcome
        :class:`~smismo.analysis.StepComparison` of thesis 5.3.
    stroke_modes : Outcome
        List of :class:`~smismo.analysis.StrokeModes`, one per velocity of
        :data:`~smismo.thesis.outline.VELOCITIES` (constant bulk modulus, as the thesis' chapter 6).
    chosen_modes : Outcome
        :class:`~smismo.analysis.StrokeModes` at the chosen positions (constant bulk modulus).
    design_modes : Outcome
        :class:`~smismo.linear.Modes` of the design model at the linearisation point.
    pole_zero : Outcome
        List of :class:`~smismo.analysis.PoleZeroMap` at the chosen positions.
    couplings : Outcome
        Dict pairing -> :class:`~smismo.analysis.CouplingMap` at the chosen positions,
        singular values of the outputs scaled by |v| and p_s.
    coupling_map : Outcome
        :class:`~smismo.analysis.CouplingMap` of the primary pairing over the stroke.
    structure : Outcome
        List of (measured outputs, :class:`~smismo.analysis.StructuralProperties`).
    comparisons : dict of str to Outcome
        ``"linear"``, ``"horizontal"``, ``"vertical"`` (the thesis') and, beyond it,
        ``"full-stroke"`` (gain scheduling), ``"beyond-linear"``, ``"beyond-horizontal"``,
        ``"beyond-vertical"`` (H-infinity and MPC on the thesis' scenarios) and
        ``"valve-capacity"``: lists of :class:`~smismo.study.ComparisonRun`.
    rankings : dict of str to Outcome
        ``"horizontal"``, ``"vertical"``: the Monte Carlo
        :class:`~smismo.study.summary.StudyTable` of every controller; ``"axis-horizontal"``
        and ``"axis-vertical"``: the same over a delay of every measurement and a valve
        dead band (:func:`smismo.study.real_axis.axis_uncertainty`). The comparisons
        ``"axis-horizontal"`` and ``"axis-vertical"`` run every controller on the thesis'
        scenarios on a real axis (:data:`smismo.study.real_axis.REALISTIC`).
    scenarios : dict of str to Scenario
        The scenarios of the comparisons.
    timings : dict of str to float
        Wall time of each section in this process [s]; ``Monte Carlos queued``: setting
        the Monte Carlos up on the workers, before the first section.
    savings : dict of str to Outcome
        Per scenario of :data:`~smismo.thesis.outline.METERING_SCENARIOS`, the
        :class:`~smismo.study.savings.SavingStudy` of the LQI with metering modes over
        the default uncertainty; the comparisons ``"metering-<scenario>"`` run it
        normal, powered and with every mode (:data:`~smismo.study.savings.MODE_CHOICES`).
    """

    system: SystemParameters
    condition: OperatingCondition
    is_thesis_system: bool
    identified: Identification | None
    quick: bool
    operating_points: list[tuple[dict[str, Any], Outcome]]
    table_4_1: Outcome
    unreachable: Outcome
    validation: Outcome
    stroke_modes: Outcome
    chosen_modes: Outcome
    design_modes: Outcome
    pole_zero: Outcome
    couplings: Outcome
    coupling_map: Outcome
    structure: Outcome
    comparisons: dict[str, Outcome]
    scenarios: dict[str, Scenario]
    rankings: dict[str, Outcome] = field(default_factory=dict)
    ranking_samples: int = RANKING_SAMPLES
    timings: dict[str, float] = field(default_factory=dict)
    savings: dict[str, Outcome] = field(default_factory=dict)

    @property
    def chosen_positions(self) -> np.ndarray:
        """The chosen positions [m]: 10, 50 and 90 % of the stroke."""
        return chosen_positions(self.system)


def _constant_bulk_modulus(system: SystemParameters) -> SystemParameters:
    return dataclasses.replace(system, fluid=dataclasses.replace(system.fluid, air_content=0.0))


def run_thesis_study(
    system: SystemParameters,
    condition: OperatingCondition,
    *,
    quick: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
    identified: Identification | None = None,
) -> ThesisStudy:
    """Run the thesis' study on ``system`` linearised at ``condition``.

    Parameters
    ----------
    system : SystemParameters
    condition : OperatingCondition
        The linearisation point (the thesis': 0.03 m/s, 100 kN, p_r = 20 bar, mid-stroke).
    quick : bool
        Coarser sweeps (fewer positions and frequencies) and 10 s scenarios.
    progress : callable, optional
        Called as ``progress(done, total, label)`` before each section.
    identified : Identification, optional
        Where ``system``'s fitted values come from (the report names them).

    Returns
    -------
    ThesisStudy

    Notes
    -----
    Without ``quick``, the Monte Carlos (the rankings and the metering draws) are queued
    first on one pool of worker processes, which computes them while this process
    computes the other sections; each section's timing (``timings``) is this process'
    time in it, and a Monte Carlo's section is what is left to wait for.
    """
    steps = [label for label, _ in SECTIONS]
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    scenarios = thesis_scenarios(quick)
    extra = monte_carlo_scenarios(scenarios, quick)
    samples = QUICK_RANKING_SAMPLES if quick else RANKING_SAMPLES
    # a quick study leaves the predictive controllers (a programme per sample) out of the
    # real axis' comparisons and rankings
    on_axis = tuple(n for n in AXIS_CONTROLLERS if not (quick and catalogue.entry(n).predictive))
    with contextlib.ExitStack() as stack:
        # the Monte Carlos (rankings, metering draws) queued first on one pool of workers,
        # which computes them while this process computes every other section (a quick
        # study's few runs take less time than starting the workers: computed here, in
        # turn, as their sections come)
        if progress is not None:
            progress(0, len(steps), "setting the Monte Carlos up")
        pools = None if quick else stack.enter_context(WorkerPools())
        queued = queue_monte_carlos(
            system, condition, {**scenarios, **extra}, samples, quick, pools, stack
        )
        timings["Monte Carlos queued"] = time.perf_counter() - clock
        work = Work(
            system=system,
            condition=condition,
            quick=quick,
            count=QUICK_POSITION_COUNT if quick else DEFAULT_POSITION_COUNT,
            omega=default_frequencies(QUICK_FREQUENCY_COUNT) if quick else default_frequencies(),
            positions=chosen_positions(system),
            analysis_system=_constant_bulk_modulus(system),
            scenarios=scenarios,
            extra=extra,
            on_axis=on_axis,
            queued=queued,
        )
        for index, (label, compute) in enumerate(SECTIONS):
            if index > 0:
                timings[steps[index - 1]] = time.perf_counter() - clock
            clock = time.perf_counter()
            if progress is not None:
                progress(index, len(steps), label)
            compute(work)
    timings[steps[-1]] = time.perf_counter() - clock  # with the workers' shutdown
    return ThesisStudy(
        system=system,
        condition=condition,
        is_thesis_system=system == SystemParameters() and condition == OperatingCondition(),
        identified=identified,
        quick=quick,
        comparisons=work.comparisons,
        scenarios=scenarios,
        rankings=work.rankings,
        ranking_samples=samples,
        timings=timings,
        savings=work.savings,
        **work.found,
    )


def comparison_runs(study: ThesisStudy, name: str) -> list[ComparisonRun]:
    """The runs of comparison ``name``, or an empty list if it could not be run."""
    outcome = study.comparisons.get(name)
    return list(outcome.value) if outcome is not None and outcome.ok else []


def design_operating_point(study: ThesisStudy, scenario: Scenario) -> Outcome:
    """The controllers' linearisation point in the scenario's mounting."""
    return attempt(lambda: design_point(study.system, study.condition, scenario))
