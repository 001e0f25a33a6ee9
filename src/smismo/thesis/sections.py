"""The sections of the thesis study, in the thesis' order: each computes its numbers.

Each section is a function of :class:`Work`, what the sections share: the system, the
sweeps, the scenarios, the queued Monte Carlos and what the sections before it found.
:data:`SECTIONS` lists them with the label the progress display shows.
"""

from __future__ import annotations

import dataclasses
import functools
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
from smismo.analysis.structure import characteristic_scale
from smismo.errors import SmismoError
from smismo.linear import linearise, modes
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, preset
from smismo.study.comparison import compare_controllers
from smismo.study.savings import MODE_CHOICES
from smismo.thesis.monte_carlo import finished
from smismo.thesis.numbers import THESIS
from smismo.thesis.outline import (
    BEYOND_CONTROLLERS,
    CAPACITY_COMPARISON,
    NONLINEAR_CONTROLLERS,
    SCHEDULING_COMPARISON,
    THESIS_CONTROLLERS,
    VELOCITIES,
    Outcome,
    attempt,
    metering_names,
)
from smismo.trim import OperatingPoint, find_operating_point, operating_point_for, steady_state
from smismo.units import BAR, KILONEWTON

__all__ = ["SECTIONS", "Work"]


@dataclass(slots=True)
class Work:
    """What the sections share (see the module notes); ``found`` holds their results."""

    system: SystemParameters
    condition: OperatingCondition
    quick: bool
    count: int
    """Positions of the stroke sweeps."""
    omega: np.ndarray
    """Frequencies of the coupling analysis [rad/s]."""
    positions: np.ndarray
    """The chosen positions [m]."""
    analysis_system: SystemParameters
    """``system`` with a constant bulk modulus, as the thesis' chapter 6."""
    scenarios: dict[str, Scenario]
    extra: dict[str, Scenario]
    """The Monte Carlos' own scenarios (the real axis', the metering modes')."""
    on_axis: tuple[str, ...]
    """The controllers compared on a real axis."""
    queued: dict[str, Outcome]
    found: dict[str, Any] = field(default_factory=dict)
    comparisons: dict[str, Outcome] = field(default_factory=dict)
    rankings: dict[str, Outcome] = field(default_factory=dict)
    savings: dict[str, Outcome] = field(default_factory=dict)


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


def operating_points(work: Work) -> None:
    """The thesis' operating points, Table 4.1's steady state and the unreachable case."""
    system = work.system
    work.found["operating_points"] = [
        (row, attempt(functools.partial(_operating_point_case, system, row)))
        for row in THESIS["operating_points"]["rows"]
    ]
    work.found["table_4_1"] = attempt(
        lambda: steady_state(system.without_friction(), openings=(1.0, 1.0), external_force=0.0)
    )
    work.found["unreachable"] = Outcome(value=_unreachable_message(system))


def validation(work: Work) -> None:
    """The linear model against the nonlinear plant in valve steps (thesis 5.3)."""

    def compared() -> StepComparison:
        op = steady_state(work.system, openings=(0.5, 0.25), external_force=100e3)
        return step_comparison(op, step=0.05, stages=3, stage_duration=1.0 if work.quick else 2.0)

    work.found["validation"] = attempt(compared)


def stroke_modes(work: Work) -> None:
    """Modes along the stroke (thesis 6.1), the design model's poles and pole-zero maps."""
    system, condition, analysis = work.system, work.condition, work.analysis_system
    work.found["stroke_modes"] = attempt(
        lambda: [
            modes_along_stroke(
                analysis, dataclasses.replace(condition, velocity=v), count=work.count
            )
            for v in VELOCITIES
        ]
    )
    work.found["chosen_modes"] = attempt(
        lambda: modes_along_stroke(analysis, condition, work.positions)
    )
    work.found["design_modes"] = attempt(
        lambda: modes(linearise(operating_point_for(system, condition)))
    )
    work.found["pole_zero"] = attempt(
        lambda: [
            pole_zero_map(operating_point_for(analysis, dataclasses.replace(condition, position=x)))
            for x in work.positions
        ]
    )


def coupling(work: Work) -> None:
    """RGA, RGA number, singular values and controllability (thesis 6.2)."""
    system, condition, analysis = work.system, work.condition, work.analysis_system

    def couplings_at_chosen() -> dict[str, CouplingMap]:
        scale_point = operating_point_for(analysis, condition)
        return {
            pairing: coupling_along_stroke(
                analysis,
                condition,
                work.positions,
                work.omega,
                outputs=pairing,
                output_scale=characteristic_scale(scale_point, PAIRINGS[pairing]),
            )
            for pairing in PAIRINGS
        }

    work.found["couplings"] = attempt(couplings_at_chosen)
    work.found["coupling_map"] = attempt(
        lambda: coupling_along_stroke(
            analysis, condition, np.linspace(0.0, system.cylinder.stroke, work.count),
            work.omega,
        )
    )  # fmt: skip

    def structure() -> list[tuple[tuple[str, ...], StructuralProperties]]:
        op = operating_point_for(system, condition)
        return [
            (measured, structural_properties(op, measured))
            for measured in (("v", "p_p", "p_r"), ("v", "p_r"))
        ]

    work.found["structure"] = attempt(structure)


def linear_comparison(work: Work) -> None:
    """The thesis' five controllers on the linear model (its Table 7.4)."""
    work.comparisons["linear"] = attempt(
        lambda: compare_controllers(
            work.system, work.condition, THESIS_CONTROLLERS, work.scenarios["linear"],
            plant="linear",
        )
    )  # fmt: skip


def _nonlinear(name: str) -> Callable[[Work], None]:
    def nonlinear(work: Work) -> None:
        work.comparisons[name] = attempt(
            functools.partial(
                compare_controllers,
                work.system,
                work.condition,
                NONLINEAR_CONTROLLERS,
                work.scenarios[name],
                anti_windup=(False, True),
            )
        )

    nonlinear.__doc__ = f"The controllers with integral action on the nonlinear plant, {name}."
    return nonlinear


def gain_scheduling(work: Work) -> None:
    """Mid-stroke designs against the scheduled ones on the full-stroke scenario."""
    stroke = preset("full-stroke")
    work.scenarios["full-stroke"] = stroke
    work.comparisons["full-stroke"] = attempt(
        functools.partial(
            compare_controllers, work.system, work.condition, SCHEDULING_COMPARISON, stroke
        )
    )


def beyond(work: Work) -> None:
    """H-infinity and the predictive controllers on the thesis' scenarios and at capacity."""
    system, condition = work.system, work.condition
    for name in ("linear", "horizontal", "vertical"):
        work.comparisons[f"beyond-{name}"] = attempt(
            functools.partial(
                compare_controllers, system, condition, BEYOND_CONTROLLERS, work.scenarios[name],
                plant="linear" if name == "linear" else "nonlinear",
                anti_windup=(name != "linear",),
            )
        )  # fmt: skip
    work.scenarios["valve-capacity"] = preset("valve-capacity")
    work.comparisons["valve-capacity"] = attempt(
        functools.partial(
            compare_controllers, system, condition, CAPACITY_COMPARISON,
            work.scenarios["valve-capacity"], anti_windup=(True,),
        )
    )  # fmt: skip


def ranking(work: Work) -> None:
    """The Monte Carlo ranking of every controller, both mountings (queued earlier)."""
    work.rankings.update({name: finished(work.queued[name]) for name in ("horizontal", "vertical")})


def real_axis(work: Work) -> None:
    """The controllers on a real axis, and their rankings there."""
    for name in ("horizontal", "vertical"):
        work.scenarios[f"axis-{name}"] = work.extra[f"axis-{name}"]
        work.comparisons[f"axis-{name}"] = attempt(
            functools.partial(
                compare_controllers, work.system, work.condition, work.on_axis,
                work.scenarios[f"axis-{name}"], anti_windup=(True,),
            )
        )  # fmt: skip
    for name in ("horizontal", "vertical"):
        work.rankings[f"axis-{name}"] = finished(work.queued[f"axis-{name}"])


def metering(work: Work) -> None:
    """The LQI with metering modes, and their saving over Monte Carlo draws."""
    for name in metering_names(work.quick):
        work.scenarios[f"metering-{name}"] = work.extra[f"metering-{name}"]
        work.comparisons[f"metering-{name}"] = attempt(
            functools.partial(
                compare_controllers, work.system, work.condition, ("lqi",),
                work.scenarios[f"metering-{name}"], anti_windup=(True,), metering=MODE_CHOICES,
            )
        )  # fmt: skip
        work.savings[name] = finished(work.queued[f"metering-{name}"])


SECTIONS: tuple[tuple[str, Callable[[Work], None]], ...] = (
    ("operating points", operating_points),
    ("linear-model validation", validation),
    ("modes along the stroke", stroke_modes),
    ("coupling and singular values", coupling),
    ("linear comparison", linear_comparison),
    ("nonlinear, horizontal", _nonlinear("horizontal")),
    ("nonlinear, vertical", _nonlinear("vertical")),
    ("gain scheduling", gain_scheduling),
    ("H-infinity and MPC", beyond),
    ("controller ranking (Monte Carlo)", ranking),
    ("a real axis", real_axis),
    ("metering modes", metering),
)
"""The study's sections in order, each with its label."""
