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

__all__ = [
    "STEP_LIMIT",
    "RunStart",
    "bumpless_state",
    "check_sample_time",
    "noise_scale",
    "run_start",
    "start_state",
    "substep_bound",
    "valve_limit",
]

STEP_LIMIT = 1.0
"""Largest |lambda| h of a Runge-Kutta step: a margin of 2.8 to RK4's stability limit on
the real axis, for dynamics that grow within a sample."""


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
    """

    system: SystemParameters
    constants: physics.PlantConstants
    start: OperatingPoint
    controller_state: NDArray[np.float64]
    noise_scale: NDArray[np.float64]
    limit: float


def substep_bound(
    system: SystemParameters, sample_time: float, step_limit: float = STEP_LIMIT
) -> int:
    """Most Runge-Kutta steps a sample can need: from the plant's global fastest rate."""
    rate = physics.fastest_rate(physics.plant_constants(system))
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


def run_start(system: SystemParameters, controller: Controller, scenario: Scenario) -> RunStart:
    """The start of a run of ``controller`` on ``system`` through ``scenario``.

    Raises
    ------
    ParameterError
        If the controller's sample time is not the scenario's.
    """
    check_sample_time(controller, scenario)
    mounted = system.with_mounting(vertical=scenario.vertical)
    start = start_state(mounted, scenario, controller.design.model.operating_point)
    return RunStart(
        system=mounted,
        constants=physics.plant_constants(mounted),
        start=start,
        controller_state=bumpless_state(controller, start),
        noise_scale=noise_scale(controller),
        limit=valve_limit(scenario),
    )


def start_state(
    system: SystemParameters, scenario: Scenario, fallback: OperatingPoint
) -> OperatingPoint:
    """The steady state a run starts from: the first references held at the first load.

    Where ``system`` cannot hold it, the run starts from ``fallback`` (the controller's
    linearisation point) at the scenario's start position instead.
    """
    velocity = float(scenario.velocity_reference_at(0.0))
    force = float(scenario.load.at(0.0))
    position = (
        system.cylinder.mid_stroke if scenario.start_position is None else scenario.start_position
    )
    try:
        return find_operating_point(
            system,
            velocity=velocity,
            external_force=force,
            position=position,
            rod_pressure=float(scenario.rod_pressure_reference),
        )
    except UnreachableOperatingPoint:
        return dataclasses.replace(fallback, system=system, position=position)


def bumpless_state(controller: Controller, start: OperatingPoint) -> NDArray[np.float64]:
    """Controller state that holds ``start`` with no initial jump (least squares).

    At a steady state the controller state is a fixed point, ``z = A z + B w``, and it
    commands the openings that hold it, ``C z + D w = u - u_0``.
    """
    order = controller.order
    if order == 0:
        return np.zeros(0)
    measured = np.array([start.velocity, start.piston_pressure, start.rod_pressure])
    w = np.concatenate(
        [measured - controller.measurement_offset, measured[[0, 2]] - controller.reference_offset]
    )
    a, b, c, d, _ = controller.at(start.position)
    lhs = np.vstack([np.eye(order) - a, c])
    rhs = np.concatenate([b @ w, start.command() - controller.command_offset - d @ w])
    solution, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return np.asarray(solution)
