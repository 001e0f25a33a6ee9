"""Run a controller on the plant through a scenario.

:func:`simulate` prepares the arrays and calls the compiled kernel (a predictive
controller, which solves a programme where the limits bind, runs on the compiled
predictive loop of :mod:`smismo.simulation.predictive`; the other kinds, a metered
controller and an exported controller's C, on the step-by-step loop of
:mod:`smismo.simulation.stepwise`);
:func:`simulate_reference` runs the same loop in plain Python with scipy's ``solve_ivp``
between samples: slow, and the trusted reference the kernel is tested against.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo._jit import compile_shared
from smismo.control.controller import Controller
from smismo.control.metered import MeteredSession
from smismo.control.mpc import PredictiveSession
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError
from smismo.linear import state_matrices
from smismo.openloop import integrate_interval
from smismo.params import SystemParameters
from smismo.scenario import Scenario
from smismo.simulation import axis as real_axis
from smismo.simulation.kernel import MAX_ORDER, AxisRun, LinearPlant, RunLog, run_closed_loop
from smismo.simulation.machine import MachineAxis, simulate_machine
from smismo.simulation.predictive import run_predictive
from smismo.simulation.result import SimulationResult, metered_signals
from smismo.simulation.setup import STEP_LIMIT, RunStart, run_start, substep_bound
from smismo.simulation.stepwise import PROGRESS_PERIOD, LoopInputs, run_stepwise
from smismo.trim import OperatingPoint

__all__ = ["PlantKind", "axis_run", "simulate", "simulate_reference"]

PlantKind = Literal["nonlinear", "linear"]


@dataclass(frozen=True, slots=True)
class _Setup:
    """Everything a run needs, as arrays: shared by the kernel and the reference path."""

    begin: RunStart
    references: NDArray[np.float64]
    forces: NDArray[np.float64]
    noise: NDArray[np.float64]
    seed: int | tuple[int, ...]
    axis: AxisRun


def axis_run(scenario: Scenario, begin: RunStart, seed: int | Sequence[int]) -> AxisRun:
    """The axis effects of a run as the kernels take them (one lane), at rest at the start.

    Without effects a placeholder the kernels do not read (``on`` false).
    """
    samples = scenario.samples
    if not scenario.axis.active:
        state = real_axis.axis_state(1, 1, np.zeros((4, 1)), np.zeros((2, 1)))
        return AxisRun(False, np.zeros((1, 4, 7)), 0.0, np.zeros(1), 0, state, np.zeros((0, 4)),
                       np.zeros((0, 2)))  # fmt: skip
    t = scenario.sample_time
    sensors = real_axis.sensor_table(scenario.axis, t)[np.newaxis]
    delay = real_axis.command_delay(scenario.axis, t)
    ring = real_axis.ring_size(np.append(sensors[0, :, real_axis.DELAY], delay))
    start = begin.start
    signals = np.array([[start.position], [start.velocity], [start.piston_pressure],
                        [start.rod_pressure]])  # fmt: skip
    state = real_axis.axis_state(ring, 1, signals, start.command().reshape(2, 1))
    return AxisRun(
        True, sensors, delay, scenario.sample_offsets(seed), 0, state,
        np.full((samples, 4), np.nan), np.full((samples, 2), np.nan),
    )  # fmt: skip


def _setup(
    system: SystemParameters,
    controller: Controller,
    scenario: Scenario,
    seed: int | Sequence[int] | None,
) -> _Setup:
    begin = run_start(system, controller, scenario)
    chosen_seed: int | tuple[int, ...] = (
        scenario.seed if seed is None else int(seed) if isinstance(seed, int) else tuple(seed)
    )
    return _Setup(
        begin=begin,
        references=scenario.references(),
        forces=scenario.forces(),
        noise=scenario.noise(begin.noise_scale, chosen_seed),
        seed=chosen_seed,
        axis=axis_run(scenario, begin, chosen_seed),
    )


def _linear_plant(
    controller: Controller, system: SystemParameters
) -> tuple[OperatingPoint, LinearPlant]:
    """The 4-state linear model at the controller's operating point, ZOH-discretised."""
    import control as ct

    op = dataclasses.replace(controller.design.model.operating_point, system=system)
    a, b, e = state_matrices(op, include_position=True)
    sampled = ct.c2d(
        ct.ss(a[:4, :4], np.column_stack([b[:4], e[:4]]), np.eye(4), 0), controller.sample_time
    )
    model = LinearPlant(
        transition=np.asarray(sampled.A),
        inputs=np.asarray(sampled.B),
        offset=np.ascontiguousarray(op.state()[:4], dtype=np.float64),
        operating_inputs=np.array([op.piston_opening, op.rod_opening, op.external_force]),
    )
    return op, model


def _contiguous(model: LinearPlant) -> LinearPlant:
    """The model with C-contiguous matrices, as the compiled kernel takes them."""
    return model._replace(
        transition=np.ascontiguousarray(model.transition),
        inputs=np.ascontiguousarray(model.inputs),
    )


_NO_LINEAR_PLANT = LinearPlant(np.zeros((4, 4)), np.zeros((4, 3)), np.zeros(4), np.zeros(3))
"""What the kernels are given when they run the nonlinear plant."""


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
    controller: Controller,
    scenario: Scenario,
    *,
    plant: PlantKind = "nonlinear",
    seed: int | Sequence[int] | None = None,
    step_limit: float = STEP_LIMIT,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Run ``controller`` on the plant through ``scenario``.

    A :class:`~smismo.control.realisation.Realisation` runs in the compiled kernel, a
    :class:`~smismo.control.mpc.PredictiveController` in the compiled predictive loop
    (its programme solved within); every other kind (a metered controller, an
    exported controller's C in the loop) on the step-by-step path (the same plant steps).

    Parameters
    ----------
    system : SystemParameters
        The plant; the scenario's mounting is applied to it.
    controller : Controller
        From :func:`smismo.build_controller` (or :func:`smismo.realise`), at the
        scenario's sample time.
    scenario : Scenario
    plant : {"nonlinear", "linear"}
        The nonlinear plant, or the linear model at the controller's operating point.
    seed : int or sequence of int, optional
        Noise seed (a sequence is entropy for ``numpy.random.SeedSequence``, as the
        robustness studies use); the scenario's by default. The same seed gives
        bit-identical results.
    step_limit : float
        Largest ``|lambda| h`` of the nonlinear plant's Runge-Kutta steps: each sample is
        split into as many steps as the plant's local rate asks for (usually one at 1 kHz;
        more near the cap end or in an end stop).
    progress : callable, optional
        Called as ``progress(done, total)`` [samples] about every
        :data:`~smismo.simulation.stepwise.PROGRESS_PERIOD` seconds; the run is then
        computed in pieces, with the same result to the last bit. (On a supply of its
        own, :attr:`smismo.supply.Supply.dynamic`, the run is a machine of one axis,
        :func:`~smismo.simulation.machine.simulate_machine`, computed in one piece.)

    Returns
    -------
    SimulationResult
        Starts at the steady state of the first references and load (bumpless).
    """
    if plant not in ("nonlinear", "linear"):
        raise ParameterError(f"plant {plant!r}: allowed nonlinear, linear")
    if system.supply.dynamic:
        return _on_own_supply(system, controller, scenario, plant, seed, step_limit)
    setup = _setup(system, controller, scenario, seed)
    if plant == "linear" and scenario.axis.active:
        raise ParameterError(
            "the scenario's axis effects need the nonlinear plant (the linear model is the "
            "ideal axis): plant = linear is allowed only without them"
        )
    if not 0.0 < step_limit <= 2.5:
        raise ParameterError(f"step_limit = {step_limit:g} is out of range: allowed (0, 2.5]")
    begin = setup.begin
    n_samples = scenario.samples
    if plant == "linear":
        op, model = _linear_plant(controller, begin.system)
        initial = _linear_start(op, begin.start, model.transition, model.inputs)
        width = 4
    else:
        model = _NO_LINEAR_PLANT
        initial = begin.start.state()
        width = initial.size
    log = RunLog.empty(n_samples, width, controller.order)
    max_substeps = substep_bound(begin.system, scenario.sample_time, step_limit, begin.constants)
    step_times = None
    if not isinstance(controller, Realisation):
        step_times = np.full(n_samples, np.nan)
        session = controller.session(begin.limit)
        shown = None if progress is None else lambda done: progress(done, n_samples)
        inputs = LoopInputs(
            initial_state=initial,
            constants=begin.constants,
            linear=plant == "linear",
            model=model,
            initial_controller=begin.controller_state,
            references=setup.references,
            forces=setup.forces,
            noise=setup.noise,
            sample_time=scenario.sample_time,
            step_limit=float(step_limit),
            max_substeps=max_substeps,
            log=log,
            step_times=step_times,
            axis=setup.axis,
            progress=shown,
        )
        if isinstance(session, PredictiveSession):
            completed = run_predictive(session, inputs._replace(model=_contiguous(model)))
        else:
            completed = run_stepwise(session, inputs)
        record = session.record() if isinstance(session, MeteredSession) else None
        result = _result(setup, controller, scenario, plant, log, completed, step_times, record)
        solves, fallbacks = session.programmes()
        return dataclasses.replace(result, solves=solves, fallbacks=fallbacks)
    if controller.order > MAX_ORDER:
        raise ParameterError(
            f"controller order {controller.order} is out of range: allowed 0 to {MAX_ORDER}"
        )
    arrays, contiguous = controller.arrays(), _contiguous(model)
    state = np.ascontiguousarray(initial, dtype=np.float64)
    controller_state = np.ascontiguousarray(begin.controller_state)
    completed = start = 0
    for stop in _pieces(n_samples, progress):
        arguments = (
            state, begin.constants, plant == "linear", contiguous, arrays, controller_state,
            begin.limit, setup.references[start:stop], setup.forces[start:stop],
            setup.noise[start:stop], scenario.sample_time, float(step_limit), max_substeps,
            _piece(log, start, stop), _axis_piece(setup.axis, start, stop),
        )  # fmt: skip
        compile_shared(run_closed_loop, *arguments)  # once per machine, not per process
        done = run_closed_loop(*arguments)
        completed = start + done
        if done < stop - start:
            break
        state, controller_state = log.end_state.copy(), log.end_controller.copy()
        start = stop
        if progress is not None:
            progress(completed, n_samples)
    return _result(setup, controller, scenario, plant, log, completed, step_times)


def _on_own_supply(
    system: SystemParameters,
    controller: Controller,
    scenario: Scenario,
    plant: PlantKind,
    seed: int | Sequence[int] | None,
    step_limit: float,
) -> SimulationResult:
    """:func:`simulate` on a supply of its own: a machine of one axis."""
    kind = system.supply.kind
    if plant != "nonlinear":
        raise ParameterError(
            f"supply.kind = {kind}: the linear model is fed by the constant source; plant = "
            "linear is allowed only with supply.kind = constant"
        )
    if scenario.axis.active:
        raise ParameterError(
            f"supply.kind = {kind} runs the ideal axis: the scenario's axis effects (delays, "
            "dead band) are allowed only with supply.kind = constant"
        )
    chosen = seed if seed is None or isinstance(seed, int) else tuple(seed)
    axis = MachineAxis("axis", system, controller, scenario, chosen)
    return simulate_machine([axis], system.supply, step_limit=step_limit).axes["axis"]


def _piece(log: RunLog, start: int, stop: int) -> RunLog:
    """The samples ``start`` to ``stop`` of ``log`` (views), with its end arrays."""
    return RunLog(
        log.states[start:stop], log.commands[start:stop], log.raw[start:stop],
        log.controller[start:stop], log.inputs[start:stop], log.end_state, log.end_controller,
    )  # fmt: skip


def _axis_piece(axis: AxisRun, start: int, stop: int) -> AxisRun:
    """The samples ``start`` to ``stop`` of a run's axis effects (views; the state shared)."""
    if not axis.on:
        return axis
    return axis._replace(
        offsets=axis.offsets[start : stop + 1], first=start,
        measured=axis.measured[start:stop], held=axis.held[start:stop],
    )  # fmt: skip


def _pieces(total: int, progress: Callable[[int, int], None] | None) -> Iterator[int]:
    """Where the pieces of a run end.

    One piece without ``progress``; with it, pieces sized to last about
    :data:`~smismo.simulation.stepwise.PROGRESS_PERIOD` each.
    """
    if progress is None:
        yield total
        return
    stop, size = 0, 1000
    while stop < total:
        began = time.perf_counter()
        stop = min(total, stop + size)
        yield stop
        elapsed = max(time.perf_counter() - began, 1e-6)
        size = max(100, min(total, int(size * PROGRESS_PERIOD / elapsed)))


def _result(
    setup: _Setup,
    controller: Controller,
    scenario: Scenario,
    plant: str,
    log: RunLog,
    completed: int,
    step_time: NDArray[np.float64] | None = None,
    record: dict[str, NDArray[np.float64]] | None = None,
) -> SimulationResult:
    """The result; ``record``: a metered session's modes, planned references, estimates."""
    measurement = setup.axis.measured[:, 1:4] if setup.axis.on else log.states[:, 1:4] + setup.noise
    reference, mode = setup.references, None
    if record is None:
        estimate = (
            controller.measurement_offset
            + np.hstack([log.controller, log.inputs]) @ controller.estimate.T
        )
    else:  # a sample whose commands stopped being finite is not the run's
        estimate, reference, mode = metered_signals(record, setup.references, completed)
    return SimulationResult(
        system=setup.begin.system,
        scenario=scenario,
        controller=controller.name,
        anti_windup=controller.anti_windup,
        estimates=controller.estimates,
        plant=plant,
        seed=setup.seed,
        time=scenario.time(),
        state=log.states,
        command=log.commands,
        raw_command=log.raw,
        reference=reference,
        external_force=setup.forces,
        measurement=measurement,
        estimate=estimate,
        completed=int(completed),
        step_time=step_time,
        unreachable=setup.begin.unreachable,
        valve_command=setup.axis.held if setup.axis.on else None,
        mode=mode,
    )


def simulate_reference(
    system: SystemParameters,
    controller: Controller,
    scenario: Scenario,
    *,
    seed: int | Sequence[int] | None = None,
    rtol: float = 1e-10,
) -> SimulationResult:
    """The same closed loop on the nonlinear plant, in Python, with ``solve_ivp`` (DOP853).

    Slow (a solver call per sample); the reference the compiled kernel is checked
    against. The controller runs its numpy sample
    (:meth:`~smismo.control.controller.ControllerSession.step`).
    """
    if scenario.axis.active:
        raise ParameterError(
            "the reference solver runs the ideal axis: simulate_reference is allowed only "
            "for a scenario without axis effects"
        )
    setup = _setup(system, controller, scenario, seed)
    begin = setup.begin
    n_samples = scenario.samples
    log = RunLog.empty(n_samples, begin.start.state().size, controller.order)
    x = begin.start.state()
    z = begin.controller_state.copy()
    t = scenario.sample_time
    session = controller.session(begin.limit)
    for k in range(n_samples):
        log.states[k] = x
        log.controller[k] = z
        measured = x[1:4] + setup.noise[k]
        sample = session.step(z, measured, setup.references[k], position=float(x[0]))
        log.inputs[k], log.commands[k], log.raw[k], z = (
            sample.input, sample.command, sample.raw, sample.state,
        )  # fmt: skip
        x = integrate_interval(
            begin.constants, x, sample.command, setup.forces[k], np.array([k * t, (k + 1) * t]),
            rtol=rtol,
        )[-1]  # fmt: skip
    return _result(setup, controller, scenario, "nonlinear", log, n_samples)
