"""How a closed-loop run starts: the one set-up of single runs, batches and the reference.

A run of a controller through a scenario starts from the steady state of the scenario's
first references and load on the scenario's mounting of the system, with the controller
state that holds it without a jump (bumpless); its sensor noise is scaled by the
controller's linearisation point, and its valve commands are clipped unless the scenario
turns the limits off.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo import plant as physics
from smismo.control.controller import COMMAND_LIMIT, Controller
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import SystemParameters
from smismo.scenario import Scenario
from smismo.trim import OperatingPoint, find_operating_point
from smismo.units import BAR

__all__ = [
    "COMPLETED",
    "PRESSURE_MARGIN",
    "STATUSES",
    "STEP_LIMIT",
    "RunStart",
    "bumpless_state",
    "check_sample_time",
    "noise_scale",
    "pressure_limits",
    "run_constants",
    "run_start",
    "run_status",
    "start_state",
    "substep_bound",
    "valve_limit",
]

STEP_LIMIT = 1.0
"""Largest |lambda| h of a Runge-Kutta step: a margin of 2.8 to RK4's stability limit on
the real axis, for dynamics that grow within a sample."""
PRESSURE_MARGIN = 0.1
"""How far above the supply pressure a chamber may go before a run is reported as over
pressure, as a fraction of the supply pressure [-] (a relief valve's usual margin)."""
STATUSES = ("ok", "diverged", "unreachable", "overpressure", "cavitation")
"""What a run can be: finished within the plant's physical range; stopped because its
state stopped being finite; started from the controller's linearisation point because the
plant cannot hold the scenario's first reference and load; a chamber pressure above the
supply (by more than :data:`PRESSURE_MARGIN`); a chamber below the cavitation pressure."""
COMPLETED = ("ok", "overpressure", "cavitation")
"""The statuses of runs that ran to their end: their metrics are those of the whole run
(the model has no relief valve, and its bulk modulus collapses below the cavitation
pressure, so a run outside the pressure range says what the plant would go through there,
which a machine's relief and anti-cavitation valves would change)."""


@dataclass(frozen=True, slots=True)
class RunStart:
    """Where a run starts (SI units).

    Attributes
    ----------
    system : SystemParameters
        The system in the scenario's mounting.
    constants : PlantConstants
        Its plant constants.
    start : OperatingPoint
        The steady state the run starts from.
    controller_state : ndarray, shape (n_z,)
        The bumpless controller state at the start.
    noise_scale : ndarray, shape (3,)
        What the scenario's noise level refers to: ``[v, p_p, p_r]`` at the controller's
        linearisation point.
    limit : float
        The valve limit [-] (``inf`` without limits).
    unreachable : str
        Why the scenario's start could not be held (the run starts from the controller's
        linearisation point instead; or, where the valve effects would need commands
        beyond +-1 to hold it, from the scenario's start with the ideal valves'
        commands), or ``""``.
    """

    system: SystemParameters
    constants: physics.PlantConstants
    start: OperatingPoint
    controller_state: NDArray[np.float64]
    noise_scale: NDArray[np.float64]
    limit: float
    unreachable: str = ""


def substep_bound(
    system: SystemParameters,
    sample_time: float,
    step_limit: float = STEP_LIMIT,
    constants: physics.PlantConstants | None = None,
) -> int:
    """Most Runge-Kutta steps a sample can need: from the plant's global fastest rate.

    ``constants``: the simulated plant's where they are not the system's (a scenario's
    valve effects, :func:`run_constants`).
    """
    chosen = physics.plant_constants(system) if constants is None else constants
    rate = physics.fastest_rate(chosen)
    return max(1, math.ceil(sample_time * rate / step_limit))


def valve_limit(scenario: Scenario) -> float:
    """The valve commands' limit in ``scenario`` [-]: 1, or ``inf`` without limits."""
    return COMMAND_LIMIT if scenario.valve_limits else math.inf


def noise_scale(controller: Controller) -> NDArray[np.float64]:
    """``[v, p_p, p_r]`` at the controller's linearisation point (SI units)."""
    design_point = controller.design.model.operating_point
    return np.array(
        [design_point.velocity, design_point.piston_pressure, design_point.rod_pressure]
    )


def check_sample_time(controller: Controller, scenario: Scenario) -> None:
    """Raise :class:`ParameterError` unless the controller runs at the scenario's sample time."""
    if abs(controller.sample_time - scenario.sample_time) > 1e-12 * scenario.sample_time:
        raise ParameterError(
            f"controller sample time {controller.sample_time:g} s differs from the "
            f"scenario's {scenario.sample_time:g} s"
        )


def run_constants(system: SystemParameters, scenario: Scenario) -> physics.PlantConstants:
    """The plant constants a run of ``scenario`` on ``system`` simulates.

    The system's, with the scenario's valve dead band and flow asymmetry
    (:class:`~smismo.scenario.ValveEffects`) where it has them.
    """
    constants = physics.plant_constants(system)
    valves = scenario.axis.valves
    if valves.dead_band or valves.flow_asymmetry:
        constants = physics.with_valve_effects(constants, valves.dead_band, valves.flow_asymmetry)
    return constants


def _with_valve_commands(
    start: OperatingPoint, constants: physics.PlantConstants
) -> tuple[OperatingPoint, str]:
    """The start with the commands that hold it through the valves' effects.

    The valves' effects are static maps from the command to the flow: the plant's steady
    state is the ideal valves' one, at other commands (the openings of the returned
    point are those commands). A controller with integral action holds it from the start
    (its bumpless state takes the commands); a static one commands the ideal valves'
    openings and moves off it by the offset the effects give it.
    """
    if not (constants.dead_band or constants.flow_asymmetry):
        return start, ""
    piston = physics.command_for_opening(
        start.piston_opening, start.piston_opening >= 0.0, constants
    )
    rod = physics.command_for_opening(start.rod_opening, start.rod_opening < 0.0, constants)
    if max(abs(piston), abs(rod)) > COMMAND_LIMIT:
        return start, (
            f"the valve effects need commands ({piston:.3g}, {rod:.3g}) beyond +-1 to hold it"
        )
    return dataclasses.replace(start, piston_opening=piston, rod_opening=rod), ""


def run_start(system: SystemParameters, controller: Controller, scenario: Scenario) -> RunStart:
    """The start of a run of ``controller`` on ``system`` through ``scenario``.

    Raises
    ------
    ParameterError
        If the controller's sample time is not the scenario's.
    """
    check_sample_time(controller, scenario)
    mounted = system.with_mounting(vertical=scenario.vertical)
    start, unreachable = _start(mounted, scenario, controller.design.model.operating_point)
    constants = run_constants(mounted, scenario)
    start, beyond = _with_valve_commands(start, constants)
    unreachable = unreachable or beyond
    return RunStart(
        system=mounted,
        constants=constants,
        start=start,
        controller_state=bumpless_state(controller, start),
        noise_scale=noise_scale(controller),
        limit=valve_limit(scenario),
        unreachable=unreachable,
    )


def start_state(
    system: SystemParameters, scenario: Scenario, fallback: OperatingPoint
) -> OperatingPoint:
    """The steady state a run starts from: the first references held at the first load.

    Where ``system`` cannot hold it, the run starts from ``fallback`` (the controller's
    linearisation point) at the scenario's start position instead.
    """
    return _start(system, scenario, fallback)[0]


def _start(
    system: SystemParameters, scenario: Scenario, fallback: OperatingPoint
) -> tuple[OperatingPoint, str]:
    """:func:`start_state`, and why the scenario's own start is unreachable (or ``""``)."""
    velocity = float(scenario.velocity_reference_at(0.0))
    force = float(scenario.load.at(0.0))
    position = (
        system.cylinder.mid_stroke if scenario.start_position is None else scenario.start_position
    )
    try:
        found = find_operating_point(
            system,
            velocity=velocity,
            external_force=force,
            position=position,
            rod_pressure=float(scenario.rod_pressure_reference),
        )
    except UnreachableOperatingPoint as error:
        return dataclasses.replace(fallback, system=system, position=position), " ".join(
            str(error).split()
        )
    return found, ""


def pressure_limits(system: SystemParameters) -> tuple[float, float]:
    """The chamber pressures [Pa, gauge] a run must stay within: cavitation and supply.

    From the cavitation pressure (absolute; below it the oil's air comes out of solution
    and the bulk modulus collapses) to the supply pressure plus :data:`PRESSURE_MARGIN`.
    """
    low = system.model.cavitation_pressure - system.fluid.atmospheric_pressure
    return low, system.supply.supply_pressure * (1.0 + PRESSURE_MARGIN)


def run_status(
    system: SystemParameters, unreachable: str, diverged: bool, lowest: float, highest: float
) -> tuple[str, str]:
    """A run's status (:data:`STATUSES`) and, unless it is ``ok``, why, in one sentence.

    Parameters
    ----------
    system : SystemParameters
    unreachable : str
        :attr:`RunStart.unreachable`.
    diverged : bool
        Whether the state stopped being finite.
    lowest, highest : float
        The lowest and highest chamber pressure of the run [Pa].
    """
    low, high = pressure_limits(system)
    if diverged:
        return "diverged", "the state stopped being finite"
    if unreachable:
        return "unreachable", f"the scenario's start cannot be held ({unreachable})"
    if highest > high:
        return "overpressure", (
            f"a chamber reached {highest / BAR:.4g} bar, above the supply "
            f"{system.supply.supply_pressure / BAR:g} bar by more than {100 * PRESSURE_MARGIN:g} %"
        )
    if lowest < low:
        return "cavitation", (
            f"a chamber fell to {(lowest + system.fluid.atmospheric_pressure) / BAR:.3g} bar "
            f"absolute, below the cavitation pressure "
            f"{system.model.cavitation_pressure / BAR:g} bar"
        )
    return "ok", ""


def bumpless_state(controller: Controller, start: OperatingPoint) -> NDArray[np.float64]:
    """Controller state that holds ``start`` with no initial jump.

    :meth:`~smismo.control.controller.Controller.bumpless_state` at the start's
    measurements, references ``[v, p_r]`` and command.
    """
    measured = np.array([start.velocity, start.piston_pressure, start.rod_pressure])
    return controller.bumpless_state(
        measured, measured[[0, 2]], start.command(), position=start.position
    )
