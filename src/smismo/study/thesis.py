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
import functools
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smismo.analysis import (
    PAIRINGS,
    CouplingMap,
    StepComparison,
    StructuralProperties,
    coupling_along_stroke,
    modes_along_stroke,
    pole_zero_map,
    step_comparison,
    structural_properties,
)
from smismo.analysis.coupling import default_frequencies
from smismo.analysis.stroke import DEFAULT_POSITION_COUNT, chosen_positions
from smismo.analysis.structure import characteristic_scale
from smismo.config import Identification
from smismo.control import catalogue
from smismo.errors import SmismoError
from smismo.linear import linearise, modes
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, preset
from smismo.study.comparison import ComparisonRun, compare_controllers, design_point
from smismo.study.engines import QueuedStudy, WorkerPools
from smismo.study.metering import MODE_CHOICES, QueuedSavings, SavingStudy, saving_study
from smismo.study.real_axis import axis_ranking_definition, on_a_real_axis
from smismo.study.robustness import StudyDefinition
from smismo.study.summary import StudyTable, load_table
from smismo.study.uncertainty import default_uncertainty
from smismo.thesis import THESIS
from smismo.trim import OperatingPoint, find_operating_point, operating_point_for, steady_state
from smismo.units import BAR, KILONEWTON

__all__ = [
    "BEYOND_CONTROLLERS",
    "Outcome",
    "ThesisStudy",
    "comparison_runs",
    "design_operating_point",
    "ranking_definition",
    "run_thesis_study",
]

VELOCITIES = (0.01, 0.03, 0.05)
"""Velocities of the thesis' mode figures [m/s]."""
QUICK_POSITION_COUNT = 50
"""Positions of the stroke sweeps with ``quick``."""
QUICK_FREQUENCY_COUNT = 200
"""Frequencies of the coupling analysis with ``quick``."""
THESIS_CONTROLLERS = catalogue.names(thesis=True)
"""The thesis' five controllers, compared on the linear model (its 7.8)."""
NONLINEAR_CONTROLLERS = catalogue.names(thesis=True, integral=True)
"""The controllers the thesis took to the nonlinear plant (its 7.9): those with integral
action, FSF-I, LQI and LQG-I."""
SCHEDULING_COMPARISON = tuple(
    name
    for scheduled in catalogue.names(scheduled=True)
    for name in (catalogue.entry(scheduled).base or scheduled, scheduled)
)
"""Mid-stroke designs against the scheduled ones on the full-stroke scenario: LQI, LQI-GS,
LQG-I, LQG-I-GS."""
BASELINES = SCHEDULING_COMPARISON[::2]
"""The thesis' controllers the ones beyond it are set against: the LQI and the LQG-I, on
which the scheduled and the predictive controllers are built."""
BEYOND_CONTROLLERS = catalogue.names(thesis=False, scheduled=False)
"""The controllers beyond the thesis run on its scenarios (with anti-windup where it
applies) and on the valve-capacity scenario: H-infinity and the predictive ones."""
CAPACITY_COMPARISON = (*BASELINES, *BEYOND_CONTROLLERS)
"""The controllers on the valve-capacity scenario."""
AXIS_CONTROLLERS = (*NONLINEAR_CONTROLLERS, *BEYOND_CONTROLLERS)
"""The controllers run on a real axis: the thesis' ones with integral action and those
beyond it, with anti-windup where it applies."""
RANKING_SAMPLES = 16
"""Monte Carlo draws per mounting of the ranking."""
QUICK_RANKING_SAMPLES = 2
"""The same with ``quick``."""
RANKING_SEED = 2020
METERING_SCENARIOS = ("horizontal", "vertical", "press-cycle")
"""The scenarios of the metering modes (the thesis' two and a press's work cycle); a quick
study runs the press cycle only."""
METERING_DRAWS = 8
"""Monte Carlo draws of the saving per scenario (1 with ``quick``)."""
METERING_SEED = 2016


@dataclass(frozen=True, slots=True)
class Outcome:
    """A value, or why it could not be computed."""

    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the value was computed."""
        return self.error is None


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
        :data:`VELOCITIES` (constant bulk modulus, as the thesis' chapter 6).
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
        Per scenario of :data:`METERING_SCENARIOS`, the
        :class:`~smismo.study.metering.SavingStudy` of the LQI with metering modes over
        the default uncertainty; the comparisons ``"metering-<scenario>"`` run it
        normal, powered and with every mode (:data:`~smismo.study.metering.MODE_CHOICES`).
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


def _attempt(function: Callable[[], Any]) -> Outcome:
    try:
        return Outcome(value=function())
    except SmismoError as error:
        return Outcome(error=" ".join(str(error).split()))


def _constant_bulk_modulus(system: SystemParameters) -> SystemParameters:
    return dataclasses.replace(system, fluid=dataclasses.replace(system.fluid, air_content=0.0))


def _operating_point_case(system: SystemParameters, row: dict[str, Any]) -> OperatingPoint:
    given = {
        "rod_pressure" if row["given"] == "p_r" else "piston_pressure": row[row["given"]] * BAR
    }
    return find_operating_point(
        system.with_mounting(vertical=row["vertical"]),
        velocity=row["v"],
        external_force=row["F_ext"] * KILONEWTON,
        **given,
    )


def _unreachable_message(system: SystemParameters) -> str | None:
    try:
        find_operating_point(system, velocity=0.05, external_force=270e3, rod_pressure=20e5)
    except SmismoError as error:
        return " ".join(str(error).split())
    return None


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
    steps = [
        "operating points",
        "linear-model validation",
        "modes along the stroke",
        "coupling and singular values",
        "linear comparison",
        "nonlinear, horizontal",
        "nonlinear, vertical",
        "gain scheduling",
        "H-infinity and MPC",
        "controller ranking (Monte Carlo)",
        "a real axis",
        "metering modes",
    ]
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def section(index: int) -> None:
        nonlocal clock
        if index > 0:
            timings[steps[index - 1]] = time.perf_counter() - clock
        clock = time.perf_counter()
        if progress is not None and index < len(steps):
            progress(index, len(steps), steps[index])

    count = QUICK_POSITION_COUNT if quick else DEFAULT_POSITION_COUNT
    omega = default_frequencies(QUICK_FREQUENCY_COUNT) if quick else default_frequencies()
    positions = chosen_positions(system)
    analysis_system = _constant_bulk_modulus(system)

    scenarios = _scenarios(quick)
    extra = _monte_carlo_scenarios(scenarios, quick)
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
        queued = _queue_monte_carlos(
            system, condition, {**scenarios, **extra}, samples, quick, pools, stack
        )
        timings["Monte Carlos queued"] = time.perf_counter() - clock
        section(0)
        cases = [
            (row, _attempt(functools.partial(_operating_point_case, system, row)))
            for row in THESIS["operating_points"]["rows"]
        ]
        table_4_1 = _attempt(
            lambda: steady_state(system.without_friction(), openings=(1.0, 1.0), external_force=0.0)
        )
        unreachable = Outcome(value=_unreachable_message(system))

        section(1)

        def validation() -> StepComparison:
            op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
            return step_comparison(op, step=0.05, stages=3, stage_duration=1.0 if quick else 2.0)

        validated = _attempt(validation)

        section(2)
        stroke_modes = _attempt(
            lambda: [
                modes_along_stroke(
                    analysis_system, dataclasses.replace(condition, velocity=v), count=count
                )
                for v in VELOCITIES
            ]
        )
        chosen_modes = _attempt(lambda: modes_along_stroke(analysis_system, condition, positions))
        design_modes = _attempt(lambda: modes(linearise(operating_point_for(system, condition))))
        pole_zero = _attempt(
            lambda: [
                pole_zero_map(
                    operating_point_for(analysis_system, dataclasses.replace(condition, position=x))
                )
                for x in positions
            ]
        )

        section(3)

        def couplings_at_chosen() -> dict[str, CouplingMap]:
            scale_point = operating_point_for(analysis_system, condition)
            return {
                pairing: coupling_along_stroke(
                    analysis_system,
                    condition,
                    positions,
                    omega,
                    outputs=pairing,
                    output_scale=characteristic_scale(scale_point, PAIRINGS[pairing]),
                )
                for pairing in PAIRINGS
            }

        couplings = _attempt(couplings_at_chosen)
        coupling_map = _attempt(
            lambda: coupling_along_stroke(
                analysis_system, condition, np.linspace(0.0, system.cylinder.stroke, count), omega
            )
        )

        def structure() -> list[tuple[tuple[str, ...], StructuralProperties]]:
            op = operating_point_for(system, condition)
            return [
                (measured, structural_properties(op, measured))
                for measured in (("v", "p_p", "p_r"), ("v", "p_r"))
            ]

        structural = _attempt(structure)

        comparisons: dict[str, Outcome] = {}
        section(4)
        comparisons["linear"] = _attempt(
            lambda: compare_controllers(
                system, condition, THESIS_CONTROLLERS, scenarios["linear"], plant="linear"
            )
        )
        for index, name in ((5, "horizontal"), (6, "vertical")):
            section(index)
            comparisons[name] = _attempt(
                functools.partial(
                    compare_controllers,
                    system,
                    condition,
                    NONLINEAR_CONTROLLERS,
                    scenarios[name],
                    anti_windup=(False, True),
                )
            )
        section(7)
        stroke = preset("full-stroke")
        scenarios["full-stroke"] = stroke
        comparisons["full-stroke"] = _attempt(
            functools.partial(compare_controllers, system, condition, SCHEDULING_COMPARISON, stroke)
        )
        section(8)
        for name in ("linear", "horizontal", "vertical"):
            comparisons[f"beyond-{name}"] = _attempt(
                functools.partial(
                    compare_controllers, system, condition, BEYOND_CONTROLLERS, scenarios[name],
                    plant="linear" if name == "linear" else "nonlinear",
                    anti_windup=(name != "linear",),
                )
            )  # fmt: skip
        scenarios["valve-capacity"] = preset("valve-capacity")
        comparisons["valve-capacity"] = _attempt(
            functools.partial(
                compare_controllers, system, condition, CAPACITY_COMPARISON,
                scenarios["valve-capacity"], anti_windup=(True,),
            )
        )  # fmt: skip
        section(9)
        rankings = {name: _finished(queued[name]) for name in ("horizontal", "vertical")}
        section(10)
        for name in ("horizontal", "vertical"):
            scenarios[f"axis-{name}"] = extra[f"axis-{name}"]
            comparisons[f"axis-{name}"] = _attempt(
                functools.partial(
                    compare_controllers, system, condition, on_axis, scenarios[f"axis-{name}"],
                    anti_windup=(True,),
                )
            )  # fmt: skip
        for name in ("horizontal", "vertical"):
            rankings[f"axis-{name}"] = _finished(queued[f"axis-{name}"])
        section(11)
        savings = {}
        for name in _metering_names(quick):
            scenarios[f"metering-{name}"] = extra[f"metering-{name}"]
            comparisons[f"metering-{name}"] = _attempt(
                functools.partial(
                    compare_controllers, system, condition, ("lqi",), scenarios[f"metering-{name}"],
                    anti_windup=(True,), modes=MODE_CHOICES,
                )
            )  # fmt: skip
            savings[name] = _finished(queued[f"metering-{name}"])
    section(len(steps))
    return ThesisStudy(
        system=system,
        condition=condition,
        is_thesis_system=system == SystemParameters() and condition == OperatingCondition(),
        identified=identified,
        quick=quick,
        operating_points=cases,
        table_4_1=table_4_1,
        unreachable=unreachable,
        validation=validated,
        stroke_modes=stroke_modes,
        chosen_modes=chosen_modes,
        design_modes=design_modes,
        pole_zero=pole_zero,
        couplings=couplings,
        coupling_map=coupling_map,
        structure=structural,
        comparisons=comparisons,
        scenarios=scenarios,
        rankings=rankings,
        ranking_samples=samples,
        timings=timings,
        savings=savings,
    )


def ranking_definition(
    system: SystemParameters, condition: OperatingCondition, scenario: Scenario, samples: int
) -> StudyDefinition:
    """The Monte Carlo study that ranks every controller (anti-windup where it applies)."""
    return StudyDefinition(
        kind="montecarlo",
        controllers=catalogue.names(),
        samples=samples,
        seed=RANKING_SEED,
        uncertainty=default_uncertainty(),
        scenario=scenario,
        system=system,
        condition=condition,
        anti_windup=True,
    )


def _scenarios(quick: bool) -> dict[str, Scenario]:
    """The thesis' three scenarios (10 s long with ``quick``)."""
    scenarios = {name: preset(f"thesis-{name}") for name in ("linear", "horizontal", "vertical")}
    if quick:
        scenarios = {name: dataclasses.replace(s, duration=10.0) for name, s in scenarios.items()}
    return scenarios


def _metering_names(quick: bool) -> tuple[str, ...]:
    """The metering modes' scenarios: the press cycle alone with ``quick``."""
    return METERING_SCENARIOS[-1:] if quick else METERING_SCENARIOS


def _monte_carlo_scenarios(scenarios: dict[str, Scenario], quick: bool) -> dict[str, Scenario]:
    """The real axis' scenarios (``axis-<name>``) and the metering modes' (``metering-<name>``).

    The thesis' ``scenarios`` on a real axis, and :data:`METERING_SCENARIOS` (at most
    10 s long with ``quick``).
    """
    extra = {f"axis-{name}": on_a_real_axis(scenarios[name]) for name in ("horizontal", "vertical")}
    for name in _metering_names(quick):
        scenario = scenarios[name] if name in scenarios else preset(name)
        if quick:
            scenario = dataclasses.replace(scenario, duration=min(scenario.duration, 10.0))
        extra[f"metering-{name}"] = scenario
    return extra


def _queue_monte_carlos(
    system: SystemParameters,
    condition: OperatingCondition,
    scenarios: dict[str, Scenario],
    samples: int,
    quick: bool,
    pools: WorkerPools | None,
    stack: contextlib.ExitStack,
) -> dict[str, Outcome]:
    """The study's Monte Carlos queued on ``pools``; each an :class:`Outcome` of its result.

    On ``scenarios`` (the thesis' and :func:`_monte_carlo_scenarios`'): the rankings of
    the ideal axis (``horizontal``, ``vertical``: every controller) and of the real axis
    (``axis-<name>``: a quick study's without the predictive ones), and the metering
    modes' saving studies (``metering-<name>``). Each value is a function giving the
    result (:func:`_finished` calls it): with ``pools``, the
    :class:`~smismo.study.engines.QueuedStudy` (in a temporary folder) or
    :class:`~smismo.study.metering.QueuedSavings` set up now, closed (its folder
    removed) with ``stack``, or the reason one could not be set up; without, the
    Monte Carlo computed here when it is called, as a quick study did before.
    """
    ranked = tuple(n for n in catalogue.names() if not (quick and catalogue.entry(n).predictive))
    draws = 1 if quick else METERING_DRAWS

    def ranking(define: Callable[[], StudyDefinition]) -> Callable[[], StudyTable]:
        if pools is None:
            return functools.partial(_ranking_here, define)
        folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="smismo-ranking-"))
        queued = QueuedStudy(define(), folder, pools.current())
        stack.callback(queued.close)
        return lambda: load_table(queued.finish().results)

    def savings(scenario: Scenario) -> Callable[[], SavingStudy]:
        if pools is None:
            return functools.partial(
                saving_study, system, condition, scenario, draws, METERING_SEED
            )
        queued = QueuedSavings(
            system, condition, scenario, draws, METERING_SEED, executor=pools.current()
        )
        stack.callback(queued.close)
        return queued.finish

    queued = {
        name: _attempt(
            functools.partial(
                ranking,
                functools.partial(ranking_definition, system, condition, scenarios[name], samples),
            )
        )
        for name in ("horizontal", "vertical")
    }
    for name in ("horizontal", "vertical"):
        queued[f"axis-{name}"] = _attempt(
            functools.partial(
                ranking,
                functools.partial(
                    axis_ranking_definition, system, condition, scenarios[name], samples,
                    ranked,
                ),
            )
        )  # fmt: skip
    for name in _metering_names(quick):
        queued[f"metering-{name}"] = _attempt(
            functools.partial(savings, scenarios[f"metering-{name}"])
        )
    return queued


def _ranking_here(define: Callable[[], StudyDefinition]) -> StudyTable:
    """A ranking study's table, computed here (serially) in a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="smismo-ranking-") as folder:
        return load_table(QueuedStudy(define(), folder, None, serial=True).finish().results)


def _finished(queued: Outcome) -> Outcome:
    """A queued Monte Carlo's result (:func:`_queue_monte_carlos`), or why there is none."""
    if not queued.ok:
        return queued
    return _attempt(queued.value)


def comparison_runs(study: ThesisStudy, name: str) -> list[ComparisonRun]:
    """The runs of comparison ``name``, or an empty list if it could not be run."""
    outcome = study.comparisons.get(name)
    return list(outcome.value) if outcome is not None and outcome.ok else []


def design_operating_point(study: ThesisStudy, scenario: Scenario) -> Outcome:
    """The controllers' linearisation point in the scenario's mounting."""
    return _attempt(lambda: design_point(study.system, study.condition, scenario))
