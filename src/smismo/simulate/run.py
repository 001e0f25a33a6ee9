"""Run a controller realisation on the plant through a scenario.

:func:`simulate` prepares the arrays and calls the compiled kernel (a predictive
controller, which solves a programme per sample, runs on the step-by-step loop of
:mod:`smismo.simulate.stepwise` instead);
:func:`simulate_reference` runs the same loop in plain Python with scipy's ``solve_ivp``
between samples: slow, and the trusted reference the kernel is tested against.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import control as ct
import numpy as np
from numpy.typing import NDArray

from smismo import plant as physics
from smismo.control.mpc import PredictiveController
from smismo.control.realisation import COMMAND_LIMIT, Realisation
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.linear import state_matrices
from smismo.openloop import integrate_interval
from smismo.params import SystemParameters
from smismo.scenario import Scenario
from smismo.simulate.kernel import run_closed_loop
from smismo.simulate.result import SimulationResult
from smismo.simulate.stepwise import run_stepwise
from smismo.trim import OperatingPoint, find_operating_point

__all__ = [
    "STEP_LIMIT",
    "PlantKind",
    "bumpless_state",
    "simulate",
    "simulate_reference",
    "start_state",
    "substep_bound",
]

PlantKind = Literal["nonlinear", "linear"]
STEP_LIMIT = 1.0
"""Largest |lambda| h of a Runge-Kutta step: a margin of 2.8 to RK4's stability limit on
the real axis, for dynamics that grow within a sample."""


def substep_bound(
    system: SystemParameters, sample_time: float, step_limit: float = STEP_LIMIT
) -> int:
    """Most Runge-Kutta steps a sample can need: from the plant's global fastest rate."""
    rate = physics.fastest_rate(physics.plant_constants(system))
    return max(1, math.ceil(sample_time * rate / step_limit))


@dataclass(frozen=True, slots=True)
class _Setup:
    """Everything a run needs, as arrays: shared by the kernel and the reference path."""

    system: SystemParameters
    constants: physics.PlantConstants
    start: OperatingPoint
    initial_state: NDArray[np.float64]
    initial_controller: NDArray[np.float64]
    references: NDArray[np.float64]
    forces: NDArray[np.float64]
    noise: NDArray[np.float64]
    seed: int | tuple[int, ...]


def _setup(
    system: SystemParameters,
    controller: Realisation,
    scenario: Scenario,
    seed: int | Sequence[int] | None,
) -> _Setup:
    if abs(controller.sample_time - scenario.sample_time) > 1e-12 * scenario.sample_time:
        raise ParameterError(
            f"controller sample time {controller.sample_time:g} s differs from the "
            f"scenario's {scenario.sample_time:g} s"
        )
    mounted = system.with_mounting(vertical=scenario.vertical)
    references = scenario.references()
    forces = scenario.forces()
    design_point = controller.design.model.operating_point
    scale = np.array(
        [design_point.velocity, design_point.piston_pressure, design_point.rod_pressure]
    )
    chosen_seed: int | tuple[int, ...] = (
        scenario.seed if seed is None else int(seed) if isinstance(seed, int) else tuple(seed)
    )
    start = start_state(mounted, scenario, design_point)
    z0 = bumpless_state(controller, start)
    return _Setup(
        system=mounted,
        constants=physics.plant_constants(mounted),
        start=start,
        initial_state=start.state(),
        initial_controller=z0,
        references=references,
        forces=forces,
        noise=scenario.noise(scale, chosen_seed),
        seed=chosen_seed,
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


def bumpless_state(controller: Realisation, start: OperatingPoint) -> NDArray[np.float64]:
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


def _linear_plant(
    controller: Realisation, system: SystemParameters
) -> tuple[OperatingPoint, NDArray[np.float64], NDArray[np.float64]]:
    """The 4-state linear model at the controller's operating point, ZOH-discretised."""
    op = dataclasses.replace(controller.design.model.operating_point, system=system)
    a, b, e = state_matrices(op, include_position=True)
    sampled = ct.c2d(
        ct.ss(a[:4, :4], np.column_stack([b[:4], e[:4]]), np.eye(4), 0), controller.sample_time
    )
    return op, np.asarray(sampled.A), np.asarray(sampled.B)


def _linear_start(
    op: OperatingPoint,
    start: OperatingPoint,
    transition: NDArray[np.float64],
    inputs: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Deviation of the linear model's own steady state holding the start's v and p_r."""
    # Unknowns [dp_p, du_1, du_2]; x_p is free (its row is dx_p = v T) and v, p_r are given.
    d_v = start.velocity - op.velocity
    d_pr = start.rod_pressure - op.rod_pressure
    d_f = start.external_force - op.external_force
    reduced_a = transition[1:, 1:] - np.eye(3)
    lhs = np.column_stack([reduced_a[:, 1], inputs[1:, :2]])
    rhs = -(reduced_a[:, 0] * d_v + reduced_a[:, 2] * d_pr + inputs[1:, 2] * d_f)
    d_pp, *_ = np.linalg.solve(lhs, rhs)
    return np.array([start.position - op.position, d_v, d_pp, d_pr])


def simulate(
    system: SystemParameters,
    controller: Realisation,
    scenario: Scenario,
    *,
    plant: PlantKind = "nonlinear",
    seed: int | Sequence[int] | None = None,
    step_limit: float = STEP_LIMIT,
) -> SimulationResult:
    """Run ``controller`` on the plant through ``scenario`` with the compiled kernel.

    Parameters
    ----------
    system : SystemParameters
        The plant; the scenario's mounting is applied to it.
    controller : Realisation
        From :func:`smismo.control.realise` (or a
        :class:`~smismo.control.mpc.PredictiveController`), at the scenario's sample time.
    scenario : Scenario
    plant : {"nonlinear", "linear"}
        The nonlinear plant, or the linear model at the controller's operating point.
    seed : int or sequence of int, optional
        Noise seed (a sequence is entropy for ``default_rng``, as the robustness studies
        use); the scenario's by default. The same seed gives bit-identical results.
    step_limit : float
        Largest ``|lambda| h`` of the nonlinear plant's Runge-Kutta steps: each sample is
        split into as many steps as the plant's local rate asks for (usually one at 1 kHz;
        more near the cap end or in an end stop).

    Returns
    -------
    SimulationResult
        Starts at the steady state of the first references and load (bumpless).
    """
    if plant not in ("nonlinear", "linear"):
        raise ParameterError(f"plant {plant!r}: allowed nonlinear, linear")
    setup = _setup(system, controller, scenario, seed)
    if not 0.0 < step_limit <= 2.5:
        raise ParameterError(f"step_limit = {step_limit:g} is out of range: allowed (0, 2.5]")
    n_samples = scenario.samples
    if plant == "linear":
        op, transition, inputs = _linear_plant(controller, setup.system)
        initial = _linear_start(op, setup.start, transition, inputs)
        offset = op.state()[:4]
        linear_inputs = np.array([op.piston_opening, op.rod_opening, op.external_force])
        width = 4
    else:
        transition, inputs = np.zeros((4, 4)), np.zeros((4, 3))
        initial, offset, linear_inputs = setup.initial_state, np.zeros(4), np.zeros(3)
        width = initial.size
    states = np.full((n_samples, width), np.nan)
    commands = np.full((n_samples, 2), np.nan)
    raw = np.full((n_samples, 2), np.nan)
    controller_states = np.full((n_samples, controller.order), np.nan)
    inputs_log = np.full((n_samples, 5), np.nan)
    limit = COMMAND_LIMIT if scenario.valve_limits else np.inf
    if isinstance(controller, PredictiveController):
        step_times = np.full(n_samples, np.nan)
        completed = run_stepwise(
            controller.session(limit), initial, setup.constants, plant == "linear",
            transition, inputs, offset, linear_inputs, setup.initial_controller,
            setup.references, setup.forces, setup.noise, scenario.sample_time,
            float(step_limit), substep_bound(setup.system, scenario.sample_time, step_limit),
            states, commands, raw, controller_states, inputs_log, step_times,
        )  # fmt: skip
        return _result(
            setup, controller, scenario, plant, states, commands, raw, controller_states,
            inputs_log, completed, step_times,
        )  # fmt: skip
    completed = run_closed_loop(
        np.ascontiguousarray(initial, dtype=np.float64),
        setup.constants,
        plant == "linear",
        np.ascontiguousarray(transition),
        np.ascontiguousarray(inputs),
        np.ascontiguousarray(offset, dtype=np.float64),
        np.ascontiguousarray(linear_inputs, dtype=np.float64),
        *controller.stack(),
        np.ascontiguousarray(setup.initial_controller),
        controller.measurement_offset,
        controller.reference_offset,
        controller.command_offset,
        limit,
        setup.references,
        setup.forces,
        setup.noise,
        scenario.sample_time,
        float(step_limit),
        substep_bound(setup.system, scenario.sample_time, step_limit),
        states,
        commands,
        raw,
        controller_states,
        inputs_log,
    )
    return _result(
        setup,
        controller,
        scenario,
        plant,
        states,
        commands,
        raw,
        controller_states,
        inputs_log,
        completed,
    )


def _result(
    setup: _Setup,
    controller: Realisation,
    scenario: Scenario,
    plant: str,
    states: NDArray[np.float64],
    commands: NDArray[np.float64],
    raw: NDArray[np.float64],
    controller_states: NDArray[np.float64],
    inputs_log: NDArray[np.float64],
    completed: int,
    step_time: NDArray[np.float64] | None = None,
) -> SimulationResult:
    measurement = states[:, 1:4] + setup.noise
    estimate = (
        controller.measurement_offset
        + np.hstack([controller_states, inputs_log]) @ controller.estimate.T
    )
    return SimulationResult(
        system=setup.system,
        scenario=scenario,
        controller=controller.name + ("+aw" if controller.anti_windup else ""),
        plant=plant,
        seed=setup.seed,
        time=scenario.time(),
        state=states,
        command=commands,
        raw_command=raw,
        reference=setup.references,
        external_force=setup.forces,
        measurement=measurement,
        estimate=estimate,
        completed=int(completed),
        step_time=step_time,
    )


def simulate_reference(
    system: SystemParameters,
    controller: Realisation,
    scenario: Scenario,
    *,
    seed: int | Sequence[int] | None = None,
    rtol: float = 1e-10,
) -> SimulationResult:
    """The same closed loop on the nonlinear plant, in Python, with ``solve_ivp`` (DOP853).

    Slow (a solver call per sample); the reference the compiled kernel is checked against.
    """
    setup = _setup(system, controller, scenario, seed)
    n_samples = scenario.samples
    states = np.empty((n_samples, setup.initial_state.size))
    commands = np.empty((n_samples, 2))
    raw = np.empty((n_samples, 2))
    controller_states = np.empty((n_samples, controller.order))
    inputs_log = np.empty((n_samples, 5))
    x = setup.initial_state.copy()
    z = setup.initial_controller.copy()
    t = scenario.sample_time
    limit = COMMAND_LIMIT if scenario.valve_limits else np.inf
    session = controller.session(limit) if isinstance(controller, PredictiveController) else None
    for k in range(n_samples):
        states[k] = x
        measured = x[1:4] + setup.noise[k]
        inputs_log[k] = np.concatenate(
            [
                measured - controller.measurement_offset,
                setup.references[k] - controller.reference_offset,
            ]
        )
        controller_states[k] = z
        if session is not None:
            commands[k], raw[k], z = session.step(z, measured, setup.references[k])
        else:
            commands[k], raw[k], z = controller.step(
                z, measured, setup.references[k], position=float(x[0]), limit=limit
            )
        x = integrate_interval(
            setup.constants,
            x,
            commands[k],
            setup.forces[k],
            np.array([k * t, (k + 1) * t]),
            rtol=rtol,
        )[-1]
    return _result(
        setup,
        controller,
        scenario,
        "nonlinear",
        states,
        commands,
        raw,
        controller_states,
        inputs_log,
        n_samples,
    )
