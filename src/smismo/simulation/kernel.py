"""The compiled fixed-step closed-loop kernel of one run (numba).

Per controller sample ``k`` (period T): measure ``y = [v, p_p, p_r] + noise`` (with a
scenario's axis effects, the readings of :func:`smismo.simulation.axis.sense`), run the
closed-loop sample of the controller (:mod:`smismo.simulation.loop`, shared with the batch
kernel), then advance the plant over T with the commands and the external force held
(with axis effects, over the segments between the delayed commands' due times):
the nonlinear plant (:func:`smismo.plant.derivatives`, the one source of the physics) by
:func:`~smismo.simulation.loop.substeps` classical Runge-Kutta steps, or the linear model by
its exact zero-order-hold transition. Everything is preallocated; the loop allocates
nothing.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import carray, jit, jit_entry, stack_buffer
from smismo.control.controller import ControllerArrays
from smismo.plant import PlantConstants, derivatives, local_rate
from smismo.simulation.axis import AxisState, segment_end, send, sense
from smismo.simulation.loop import (
    controller_input,
    controller_sample,
    lane_law,
    schedule_law,
    substeps,
)

__all__ = [
    "MAX_ORDER",
    "AxisRun",
    "LinearPlant",
    "RunLog",
    "all_finite",
    "axis_step",
    "plant_step",
    "run_closed_loop",
]

MAX_ORDER = 64
"""Largest controller order n_z the single-run kernel runs (its scratch space is on the
stack)."""


class LinearPlant(NamedTuple):
    """The linear model the kernels can run instead of the nonlinear plant (SI units).

    Attributes
    ----------
    transition, inputs : ndarray, shapes (4, 4) and (4, 3)
        The zero-order-hold transition and input matrix of the 4-state model
        ``[x_p, v, p_p, p_r]`` (inputs ``[x_vp, x_vr, F_ext]`` as deviations).
    offset : ndarray, shape (4,)
        Operating point of the linear model (plant state at zero deviation).
    operating_inputs : ndarray, shape (3,)
        Inputs ``[x_vp, x_vr, F_ext]`` at the operating point.
    """

    transition: NDArray[np.float64]
    inputs: NDArray[np.float64]
    offset: NDArray[np.float64]
    operating_inputs: NDArray[np.float64]


class RunLog(NamedTuple):
    """What a run records at every sample ``k`` (arrays of N rows, SI units).

    Attributes
    ----------
    states : ndarray, shape (N, n)
        The plant state (absolute).
    commands, raw : ndarray, shape (N, 2)
        The applied (clipped) and the unclipped commands.
    controller : ndarray, shape (N, n_z)
        The controller state.
    inputs : ndarray, shape (N, 5)
        The controller input w.
    end_state : ndarray, shape (n,)
        The plant's state after the last sample (the linear model's: its deviation), from
        which a run goes on (written when all samples completed).
    end_controller : ndarray, shape (n_z,)
        The controller's state after the last sample.
    """

    states: NDArray[np.float64]
    commands: NDArray[np.float64]
    raw: NDArray[np.float64]
    controller: NDArray[np.float64]
    inputs: NDArray[np.float64]
    end_state: NDArray[np.float64]
    end_controller: NDArray[np.float64]

    @classmethod
    def empty(cls, samples: int, width: int, order: int) -> RunLog:
        """A log of ``samples`` samples, a ``width``-state plant, an order-``order`` controller.

        Every entry NaN: what no sample writes (after a run stopped) stays NaN.
        """
        return cls(
            np.full((samples, width), np.nan), np.full((samples, 2), np.nan),
            np.full((samples, 2), np.nan), np.full((samples, order), np.nan),
            np.full((samples, 5), np.nan), np.full(width, np.nan), np.full(order, np.nan),
        )  # fmt: skip


class AxisRun(NamedTuple):
    """A run's axis effects (:mod:`smismo.simulation.axis`), in one lane.

    Attributes
    ----------
    on : bool
        Whether the run has any; without, the kernel reads the plant state plus noise and
        holds each command over its sample (the other fields are then unused).
    sensors : ndarray, shape (1, 4, 7)
        :func:`smismo.simulation.axis.sensor_table`.
    command_delay : float
        [samples].
    offsets : ndarray, shape (N + 1,)
        Each sample instant's offset from its grid point [samples].
    first : int
        The global index of the piece's first sample (a run computed in pieces).
    state : AxisState
        One lane's history, carried from piece to piece.
    measured : ndarray, shape (N, 4)
        Receives the readings ``[x_p, v, p_p, p_r]``.
    held : ndarray, shape (N, 2)
        Receives the commands the valves hold at each sample instant.
    """

    on: bool
    sensors: NDArray[np.float64]
    command_delay: float
    offsets: NDArray[np.float64]
    first: int
    state: AxisState
    measured: NDArray[np.float64]
    held: NDArray[np.float64]


@jit
def all_finite(values: NDArray[np.float64]) -> bool:
    """Whether every entry of ``values`` is finite."""
    for value in values:  # noqa: SIM110 - numba compiles loops, not generator expressions
        if not math.isfinite(value):
            return False
    return True


@jit_entry
def _rk4(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    force: float,
    c: PlantConstants,
    h: float,
    steps: int,
    k1: NDArray[np.float64],
    k2: NDArray[np.float64],
    k3: NDArray[np.float64],
    k4: NDArray[np.float64],
    trial: NDArray[np.float64],
) -> None:
    n = x.shape[0]
    for _ in range(steps):
        derivatives(x, u, force, c, k1)
        for i in range(n):
            trial[i] = x[i] + 0.5 * h * k1[i]
        derivatives(trial, u, force, c, k2)
        for i in range(n):
            trial[i] = x[i] + 0.5 * h * k2[i]
        derivatives(trial, u, force, c, k3)
        for i in range(n):
            trial[i] = x[i] + h * k3[i]
        derivatives(trial, u, force, c, k4)
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit
def plant_step(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    force: float,
    c: PlantConstants,
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    k1: NDArray[np.float64],
    k2: NDArray[np.float64],
    k3: NDArray[np.float64],
    k4: NDArray[np.float64],
    trial: NDArray[np.float64],
) -> None:
    """Advance the nonlinear plant over one sample with RK4 steps sized by its local rate.

    ``k1`` to ``k4`` and ``trial`` are scratch arrays shaped like ``x`` (separate arrays,
    not views of one: creating views in the loop costs reference counting).
    """
    steps = substeps(local_rate(x, u, c), sample_time, step_limit, max_substeps)
    _rk4(x, u, force, c, sample_time / steps, steps, k1, k2, k3, k4, trial)


@jit_entry
def axis_step(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    force: float,
    c: PlantConstants,
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    state: AxisState,
    delay: float,
    held: NDArray[np.float64],
    k: int,
    time: float,
    end: float,
    valve: NDArray[np.float64],
    k1: NDArray[np.float64],
    k2: NDArray[np.float64],
    k3: NDArray[np.float64],
    k4: NDArray[np.float64],
    trial: NDArray[np.float64],
) -> None:
    """Queue the sample's commands ``u``, then advance the plant from ``time`` to ``end``.

    Over each segment between the queued commands' due times (:func:`segment_end`) the
    plant takes RK4 steps sized by the segment's length; ``held[k]`` receives the
    command the valves hold at ``time`` [samples] (``delay`` after a sample its command
    falls due [samples]); ``valve`` (2,) is scratch space. The step-by-step path calls it
    too.
    """
    due, queued, sent, applied, command = (
        state.due, state.queued, state.sent, state.applied, state.command,
    )  # fmt: skip
    send(due, queued, sent, 0, time + delay, u[0], u[1])
    now = time
    first = True
    while now < end:
        stop = segment_end(due, queued, sent, applied, command, 0, now, end)
        valve[0], valve[1] = command[0, 0], command[1, 0]
        if first:
            held[k, 0], held[k, 1] = valve[0], valve[1]
            first = False
        if stop > now:
            duration = (stop - now) * sample_time
            steps = substeps(local_rate(x, valve, c), duration, step_limit, max_substeps)
            _rk4(x, valve, force, c, duration / steps, steps, k1, k2, k3, k4, trial)
        now = stop


@jit_entry
def run_closed_loop(
    initial_state: NDArray[np.float64],
    c: PlantConstants,
    linear: bool,
    model: LinearPlant,
    controller: ControllerArrays,
    initial_controller: NDArray[np.float64],
    command_limit: float,
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    log: RunLog,
    axis: AxisRun,
) -> int:
    """Run the closed loop for ``references.shape[0]`` samples.

    Parameters
    ----------
    initial_state : ndarray, shape (n,)
        Nonlinear: the plant state (SI units). Linear: the deviation from
        ``model.offset`` of the 4-state model ``[x_p, v, p_p, p_r]``.
    c : PlantConstants
    linear : bool
        Simulate the linear model instead of the nonlinear plant.
    model : LinearPlant
        The linear model (unused for the nonlinear plant).
    controller : ControllerArrays
        The controller realisation; its matrices are interpolated on the measured position.
    initial_controller : ndarray, shape (n_z,)
    command_limit : float
        Saturation of the valve commands [-].
    references : ndarray, shape (N, 2)
    forces : ndarray, shape (N,)
    noise : ndarray, shape (N, 3)
    sample_time : float
        [s].
    step_limit : float
        Largest ``|lambda| h`` of a Runge-Kutta step (nonlinear plant): each sample is
        split into :func:`~smismo.simulation.loop.substeps` steps, from the plant's
        :func:`~smismo.plant.local_rate` at the sample's start.
    max_substeps : int
        Upper bound of the steps per sample.
    log : RunLog
        Receives the run, sample by sample.
    axis : AxisRun
        The axis effects: with them on, the controller reads :func:`~smismo.simulation.axis.sense`
        (and is scheduled on the read position), and the plant is advanced over the
        segments of each sample the queued commands fall due in.

    Returns
    -------
    int
        Number of samples completed: N, or fewer if the state stopped being finite.

    Notes
    -----
    The plant step is :func:`plant_step` written out: calling it here made the kernel
    slower than its budget against a plain C loop (benchmarks/bench_closed_loop.py). The
    step-by-step path (:mod:`smismo.simulation.stepwise`) calls it.
    """
    n = initial_state.shape[0]
    order = initial_controller.shape[0]
    if order > MAX_ORDER:
        raise ValueError("the controller's order exceeds the kernel's MAX_ORDER")
    scheduled = controller.schedule.shape[0] > 1
    law = lane_law(order, 1)
    position = np.zeros(1)
    schedule_law(controller, position, law)
    x = initial_state.copy()
    # The controller's quantities in one lane (the shape of the shared closed-loop sample),
    # on the stack: there the compiler keeps them in registers.
    z = carray(stack_buffer(MAX_ORDER), (order, 1))
    z_next = carray(stack_buffer(MAX_ORDER), (order, 1))
    for i in range(order):
        z[i, 0] = initial_controller[i]
    w = carray(stack_buffer(5), (5, 1))
    lane_u = carray(stack_buffer(2), (2, 1))
    lane_raw = carray(stack_buffer(2), (2, 1))
    u = np.empty(2)
    reading, valve = np.empty((4, 1)), np.empty(2)
    on, sensors, delay, offsets, first = (
        axis.on, axis.sensors, axis.command_delay, axis.offsets, axis.first,
    )  # fmt: skip
    measured, held = axis.measured, axis.held
    lagged, previous, times, history, recorded = (
        axis.state.lagged, axis.state.previous, axis.state.times, axis.state.history,
        axis.state.recorded,
    )  # fmt: skip
    k1, k2, k3, k4, trial = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    x_next = np.empty(n)
    states = log.states
    for k in range(references.shape[0]):
        if not all_finite(x):
            return k
        for i in range(n):
            states[k, i] = x[i] + (model.offset[i] if linear else 0.0)
        if on:
            time = first + k + offsets[k]
            sense(
                sensors, 0, lagged, previous, times, history, recorded, 0, time, states[k, 0],
                states[k, 1], states[k, 2], states[k, 3], noise[k, 0], noise[k, 1],
                noise[k, 2], reading,
            )  # fmt: skip
            for i in range(4):
                measured[k, i] = reading[i, 0]
            controller_input(
                controller, reading[1, 0], reading[2, 0], reading[3, 0], references[k, 0],
                references[k, 1], w, 0,
            )  # fmt: skip
            position[0] = reading[0, 0]
        else:
            controller_input(
                controller, states[k, 1] + noise[k, 0], states[k, 2] + noise[k, 1],
                states[k, 3] + noise[k, 2], references[k, 0], references[k, 1], w, 0,
            )  # fmt: skip
            position[0] = states[k, 0]
        if scheduled:
            schedule_law(controller, position, law)
        for i in range(order):
            log.controller[k, i] = z[i, 0]
        controller_sample(
            law, controller.command_offset, command_limit, z, w, lane_u, lane_raw, z_next, 1
        )
        for i in range(5):
            log.inputs[k, i] = w[i, 0]
        for j in range(2):
            u[j] = lane_u[j, 0]
            log.commands[k, j] = lane_u[j, 0]
            log.raw[k, j] = lane_raw[j, 0]
        if linear:
            for i in range(n):
                value = model.inputs[i, 2] * (forces[k] - model.operating_inputs[2])
                for m in range(n):
                    value += model.transition[i, m] * x[m]
                for j in range(2):
                    value += model.inputs[i, j] * (u[j] - model.operating_inputs[j])
                x_next[i] = value
            for i in range(n):
                x[i] = x_next[i]
        elif on:
            axis_step(
                x, u, forces[k], c, sample_time, step_limit, max_substeps, axis.state, delay,
                held, k, first + k + offsets[k], first + k + 1 + offsets[k + 1], valve, k1, k2,
                k3, k4, trial,
            )  # fmt: skip
        else:
            steps = substeps(local_rate(x, u, c), sample_time, step_limit, max_substeps)
            _rk4(x, u, forces[k], c, sample_time / steps, steps, k1, k2, k3, k4, trial)
    for i in range(n):
        log.end_state[i] = x[i]
    for i in range(order):
        log.end_controller[i] = z[i, 0]
    completed: int = references.shape[0]
    return completed
