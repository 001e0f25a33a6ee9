"""Compare controllers on one scenario: design, realise, simulate, measure (thesis 7.9-7.10).

Examples
--------
>>> from smismo.params import OperatingCondition, SystemParameters
>>> from smismo.scenario import preset
>>> runs = compare_controllers(SystemParameters(), OperatingCondition(), ["lqi"],
...                            preset("thesis-linear"), plant="linear")
>>> runs[0].summary.step.steady_state_error < 0.1
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from smismo.control import catalogue
from smismo.control.controller import Controller, label
from smismo.control.mpc import PredictiveController, QpSolver, check_solver
from smismo.control.synthesis import Domain
from smismo.errors import ParameterError
from smismo.metrics import (
    EnergyBalance,
    StepMetrics,
    energy_balance,
    rmse,
    saturation_time,
    step_metrics,
)
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario
from smismo.simulation import PlantKind, SimulationResult, simulate
from smismo.study.savings import MODE_CHOICES, build_metered
from smismo.trim import OperatingPoint, operating_point_for

__all__ = [
    "ComparisonRun",
    "RunSummary",
    "build_controller",
    "compare_controllers",
    "design_point",
    "summarise",
]

_NAN_STEP = StepMetrics(
    step_time=math.nan,
    step_size=math.nan,
    steady_state_error=math.nan,
    overshoot=math.nan,
    undershoot=math.nan,
    rise_time=math.nan,
    settling_time=math.nan,
    time_constant=math.nan,
)


@dataclass(frozen=True, slots=True)
class RunSummary:
    """The metrics of one run.

    Attributes
    ----------
    controller : str
        The controller's name.
    anti_windup : bool
        Whether its anti-windup was on.
    step : StepMetrics
        Of the velocity at the scenario's measured step (NaN without one).
    velocity_rmse : float
        [m/s] over the whole run.
    rod_pressure_rmse : float
        [Pa] over the whole run.
    end_rmse : float
        RMSE of the velocity [m/s] while the piston is in the outer 10 % of the stroke at
        either end (NaN if it never is).
    saturation_time : float
        [s] with a valve command at its limit.
    energy : EnergyBalance
        [J].
    diverged : bool
        The run stopped because its state stopped being finite.
    status : str
        One of :data:`smismo.simulation.setup.STATUSES`.
    status_reason : str
        Why it is not ``ok`` (``""`` if it is).
    lowest_pressure, highest_pressure : float
        The run's lowest and highest chamber pressure [Pa].
    plant : {"nonlinear", "linear"}
        What it ran on.
    """

    controller: str
    anti_windup: bool
    step: StepMetrics
    velocity_rmse: float
    rod_pressure_rmse: float
    end_rmse: float
    saturation_time: float
    energy: EnergyBalance
    diverged: bool
    status: str = "ok"
    status_reason: str = ""
    plant: str = "nonlinear"
    lowest_pressure: float = math.nan
    highest_pressure: float = math.nan

    @property
    def label(self) -> str:
        """The controller's name with ``+aw`` when anti-windup was on."""
        return label(self.controller, self.anti_windup)

    def as_dict(self) -> dict[str, float | str | bool]:
        """Flat metrics by name (SI units); ``controller`` is the label."""
        return {
            "controller": self.label,
            **self.step.as_dict(),
            "velocity_rmse": self.velocity_rmse,
            "rod_pressure_rmse": self.rod_pressure_rmse,
            "end_rmse": self.end_rmse,
            "saturation_time": self.saturation_time,
            **{f"energy_{key}": value for key, value in self.energy.as_dict().items()},
            "lowest_pressure": self.lowest_pressure,
            "highest_pressure": self.highest_pressure,
            "diverged": self.diverged,
            "status": self.status,
            "status_reason": self.status_reason,
        }


@dataclass(frozen=True, slots=True)
class ComparisonRun:
    """One controller's run, its summary and the controller that ran."""

    result: SimulationResult
    summary: RunSummary
    controller: Controller


END_FRACTION = 0.1
"""The outer part of the stroke at each end the end RMSE looks at [-]."""


def _near_the_ends(result: SimulationResult) -> np.ndarray:
    stroke = result.system.cylinder.stroke
    x = result.position
    return np.asarray((x < END_FRACTION * stroke) | (x > (1.0 - END_FRACTION) * stroke))


def summarise(result: SimulationResult) -> RunSummary:
    """Step metrics, RMSE, saturation time, energy and status of a run."""
    status, reason = result.status
    step = result.scenario.measured_step
    finite = slice(0, result.completed)
    time = result.time[finite]
    if step is None or result.diverged:
        metrics = _NAN_STEP
    else:
        metrics = step_metrics(
            time, result.velocity[finite], result.velocity_reference[finite], step_time=step
        )
    energy = energy_balance(
        result.system,
        time,
        result.state[finite],
        result.openings[finite],
        result.external_force[finite],
        result.plant_constants() if result.scenario.axis.valves.active else None,
        None if result.supply_pressure is None else result.supply_pressure[finite],
    )
    return RunSummary(
        controller=result.controller,
        anti_windup=result.anti_windup,
        step=metrics,
        velocity_rmse=math.nan
        if result.diverged
        else rmse(result.velocity, result.velocity_reference),
        rod_pressure_rmse=math.nan
        if result.diverged
        else rmse(result.rod_pressure, result.rod_pressure_reference),
        end_rmse=math.nan
        if result.diverged
        else rmse(result.velocity, result.velocity_reference, _near_the_ends(result)),
        saturation_time=saturation_time(result.raw_command[finite], result.scenario.sample_time),
        energy=energy,
        diverged=result.diverged,
        status=status,
        status_reason=reason,
        plant=result.plant,
        lowest_pressure=result.lowest_pressure,
        highest_pressure=result.highest_pressure,
    )


def design_point(
    system: SystemParameters, condition: OperatingCondition, scenario: Scenario
) -> OperatingPoint:
    """The linearisation point of the controllers: ``condition`` in the scenario's mounting."""
    return operating_point_for(system.with_mounting(vertical=scenario.vertical), condition)


def build_controller(
    name: str,
    system: SystemParameters,
    condition: OperatingCondition,
    scenario: Scenario | None = None,
    *,
    domain: Domain = "discrete",
    anti_windup: bool = False,
) -> Controller:
    """Design and realise controller ``name`` (a key of ``CATALOGUE``) at ``condition``.

    Parameters
    ----------
    name : str
        A catalogue name: ``fsf``, ``fsf-i``, ``lqr``, ``lqi``, ``lqg-i``, ``hinf``,
        ``lqi-gs``, ``lqg-i-gs``, ``mpc`` or ``mpc-kf``.
    system : SystemParameters
    condition : OperatingCondition
        The linearisation point.
    scenario : Scenario, optional
        Where the controller will run: its mounting of ``system``, its sample time [s]
        and anti-windup tracking time [s]. Without it, ``system`` as mounted, 1 ms and
        the default tracking time.
    domain : {"discrete", "continuous"}
        Where the gains are synthesised (the thesis designs in continuous time).
    anti_windup : bool
        Back-calculation anti-windup, where the controller has integrators.

    Returns
    -------
    Controller

    Examples
    --------
    >>> import smismo
    >>> lqi = smismo.build_controller("lqi", smismo.SystemParameters(),
    ...                               smismo.OperatingCondition(), anti_windup=True)
    >>> lqi.label, lqi.sample_time
    ('lqi+aw', 0.001)
    """
    if scenario is None:
        return catalogue.build(name, system, condition, domain=domain, anti_windup=anti_windup)
    return catalogue.build(
        name,
        system.with_mounting(vertical=scenario.vertical),
        condition,
        sample_time=scenario.sample_time,
        domain=domain,
        anti_windup=anti_windup,
        tracking_time=scenario.tracking_time,
    )


def _within(
    progress: Callable[[float, int, str], None], done: int, total: int, name: str, step: float
) -> Callable[[int, int], None]:
    """A run's own progress (samples done of all) as the comparison's."""

    def report(samples: int, of: int) -> None:
        progress(done + samples / of, total, f"{name}: {samples * step:.0f} of {of * step:.0f} s")

    return report


def compare_controllers(
    system: SystemParameters,
    condition: OperatingCondition,
    controllers: Sequence[str],
    scenario: Scenario,
    *,
    plant: PlantKind = "nonlinear",
    domain: Domain = "discrete",
    anti_windup: Sequence[bool] = (False,),
    seed: int | None = None,
    progress: Callable[[float, int, str], None] | None = None,
    built: Sequence[Controller] = (),
    metering: Sequence[str] = ("normal",),
    qp_solver: QpSolver = "active-set",
) -> list[ComparisonRun]:
    """Design each controller at the linearisation point and run it through ``scenario``.

    Parameters
    ----------
    system : SystemParameters
    condition : OperatingCondition
        The linearisation point (thesis Tables 7.5, 7.7).
    controllers : sequence of str
        Names of the catalogue (:mod:`smismo.control.catalogue`).
    scenario : Scenario
    plant : {"nonlinear", "linear"}
    domain : {"discrete", "continuous"}
        Design domain (discrete: for the sampled controller).
    anti_windup : sequence of bool
        Run each controller that has anti-windup with each setting; ``(False, True)`` runs
        both.
    seed : int, optional
        Noise seed (the scenario's by default); the same for every controller.
    progress : callable, optional
        Called as ``progress(done, total, label)`` before each run and, within a run,
        with ``done`` the runs done and the share of this one.
    built : sequence of Controller
        Controllers to run as they are (read from files, say) after the named ones.
    metering : sequence of str
        Run each named controller in each of these ways of metering
        (:data:`smismo.study.savings.MODE_CHOICES`): ``normal`` as the thesis, ``powered``
        or ``auto`` with metering modes (those designed at one point only).
    qp_solver : {"active-set", "osqp"}
        The programme's solver of the named predictive controllers
        (:mod:`smismo.control.mpc`); ``built`` ones keep their own.

    Returns
    -------
    list of ComparisonRun
    """
    if not controllers and not built:
        raise ParameterError("no controllers to compare")
    check_solver(qp_solver)
    for way in metering:
        if way not in MODE_CHOICES:
            raise ParameterError(f"metering {way!r}: allowed {', '.join(MODE_CHOICES)}")
    plan: list[tuple[str, bool, str] | Controller] = []
    for name in controllers:
        found = catalogue.entry(name)
        for way in dict.fromkeys(metering):
            if way != "normal" and found.method is None:
                designed = ", ".join(catalogue.designed_at_one_point())
                raise ParameterError(
                    f"{name} with metering modes {way}: allowed for the controllers designed "
                    f"at one point ({designed})"
                )
            for aw in [a for a in dict.fromkeys(anti_windup) if found.winds_up or not a] or [False]:
                plan.append((name, aw, way))
    plan += built
    runs = []
    for done, planned in enumerate(plan):
        if isinstance(planned, Controller):
            controller, title = planned, planned.label
        else:
            name, aw, way = planned
            title = label(name if way == "normal" else f"{name} ({way})", aw)
        if progress is not None:
            progress(done, len(plan), title)
        if not isinstance(planned, Controller):
            if way == "normal":
                controller = build_controller(
                    name, system, condition, scenario, domain=domain, anti_windup=aw
                )
            else:
                controller = build_metered(
                    name, system, condition, scenario, way, domain=domain, anti_windup=aw
                )
            if isinstance(controller, PredictiveController):
                controller = controller.with_solver(qp_solver)
        within = None
        if progress is not None:
            within = _within(progress, done, len(plan), title, scenario.sample_time)
        result = simulate(system, controller, scenario, plant=plant, seed=seed, progress=within)
        runs.append(ComparisonRun(result=result, summary=summarise(result), controller=controller))
    return runs
