"""The compiled fixed-step closed-loop kernel (numba).

Per controller sample ``k`` (period T): measure ``y = [v, p_p, p_r] + noise``, run the
controller realisation (:mod:`smismo.control.realisation`), clip the commands to the
valve limits, then advance the plant over T with the commands and the external force
held: the nonlinear plant (:func:`smismo.plant.derivatives`, the one source of the physics)
by ``substeps`` classical Runge-Kutta steps, or the linear model by its exact
zero-order-hold transition. Everything is preallocated; the loop allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo.plant import PlantConstants, derivatives, local_rate

__all__ = ["plant_step", "run_closed_loop", "schedule_matrices", "schedule_point"]


@jit
def _all_finite(values: NDArray[np.float64]) -> bool:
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
def schedule_point(schedule: NDArray[np.float64], position: float) -> tuple[int, int, float]:
    """Where ``position`` [m] lies on the schedule: grid points ``(j, upper)``, weight ``t``.

    The matrices at ``position`` are ``(1 - t) M[j] + t M[upper]``; outside the grid the
    end points apply (``t`` 0 or 1).
    """
    count = schedule.shape[0]
    j = 0
    t = 0.0
    if count > 1:
        x = min(max(position, schedule[0]), schedule[count - 1])
        while j < count - 2 and x >= schedule[j + 1]:
            j += 1
        t = (x - schedule[j]) / (schedule[j + 1] - schedule[j])
    upper = min(j + 1, count - 1)
    return j, upper, t


@jit
def schedule_matrices(
    schedule: NDArray[np.float64],
    position: float,
    stack_a: NDArray[np.float64],
    stack_b: NDArray[np.float64],
    stack_c: NDArray[np.float64],
    stack_d: NDArray[np.float64],
    stack_e: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    c: NDArray[np.float64],
    d: NDArray[np.float64],
    e: NDArray[np.float64],
) -> None:
    """The controller matrices at ``position`` [m], interpolated linearly on the schedule.

    ``stack_*`` hold one matrix per grid point (leading axis); the results go to ``a`` ...
    ``e``. Outside the grid the end points apply.
    """
    j, upper, t = schedule_point(schedule, position)
    _blend(stack_a, j, upper, t, a)
    _blend(stack_b, j, upper, t, b)
    _blend(stack_c, j, upper, t, c)
    _blend(stack_d, j, upper, t, d)
    _blend(stack_e, j, upper, t, e)


@jit
def _blend(
    stack: NDArray[np.float64], j: int, upper: int, t: float, out: NDArray[np.float64]
) -> None:
    for r in range(out.shape[0]):
        for q in range(out.shape[1]):
            out[r, q] = (1.0 - t) * stack[j, r, q] + t * stack[upper, r, q]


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
    wanted = math.ceil(sample_time * local_rate(x, u, c) / step_limit)
    steps = min(max(wanted, 1), max_substeps)
    _rk4(x, u, force, c, sample_time / steps, steps, k1, k2, k3, k4, trial)


@jit_entry
def run_closed_loop(
    initial_state: NDArray[np.float64],
    c: PlantConstants,
    linear: bool,
    transition: NDArray[np.float64],
    input_matrix: NDArray[np.float64],
    linear_offset: NDArray[np.float64],
    linear_inputs: NDArray[np.float64],
    schedule: NDArray[np.float64],
    stack_a: NDArray[np.float64],
    stack_b: NDArray[np.float64],
    stack_c: NDArray[np.float64],
    stack_d: NDArray[np.float64],
    stack_e: NDArray[np.float64],
    initial_controller: NDArray[np.float64],
    measurement_offset: NDArray[np.float64],
    reference_offset: NDArray[np.float64],
    command_offset: NDArray[np.float64],
    command_limit: float,
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    states_out: NDArray[np.float64],
    commands_out: NDArray[np.float64],
    raw_out: NDArray[np.float64],
    controller_out: NDArray[np.float64],
    inputs_out: NDArray[np.float64],
) -> int:
    """Run the closed loop for ``references.shape[0]`` samples.

    Parameters
    ----------
    initial_state : ndarray, shape (n,)
        Nonlinear: the plant state (SI units). Linear: the deviation from
        ``linear_offset`` of the 4-state model ``[x_p, v, p_p, p_r]``.
    c : PlantConstants
    linear : bool
        Simulate the linear model instead of the nonlinear plant.
    transition, input_matrix : ndarray, shapes (4, 4) and (4, 3)
        The linear model's zero-order-hold transition and input matrix (inputs
        ``[x_vp, x_vr, F_ext]`` as deviations); unused for the nonlinear plant.
    linear_offset : ndarray, shape (4,)
        Operating point of the linear model (plant state at zero deviation).
    linear_inputs : ndarray, shape (3,)
        Inputs ``[x_vp, x_vr, F_ext]`` at the linear model's operating point.
    schedule : ndarray, shape (G,)
        Positions [m] of the controller's grid (one entry for a fixed controller).
    stack_a, stack_b, stack_c, stack_d, stack_e : ndarray
        The realisation's matrices at each grid point, shapes (G, n_z, n_z), (G, n_z, 5),
        (G, 2, n_z), (G, 2, 5), (G, n_z, 2); interpolated on the measured position.
    initial_controller : ndarray, shape (n_z,)
    measurement_offset, reference_offset, command_offset : ndarray
        y_0 (3,), r_0 (2,), u_0 (2,).
    command_limit : float
        Saturation of the valve commands [-].
    references : ndarray, shape (N, 2)
    forces : ndarray, shape (N,)
    noise : ndarray, shape (N, 3)
    sample_time : float
        [s].
    step_limit : float
        Largest ``|lambda| h`` of a Runge-Kutta step (nonlinear plant): each sample is
        split into ``ceil(T * rate / step_limit)`` steps, ``rate`` the plant's
        :func:`~smismo.plant.local_rate` at the sample's start (at least one step).
    max_substeps : int
        Upper bound of the steps per sample.
    states_out : ndarray, shape (N, n)
        Receives the plant state at each sample time (absolute, SI units).
    commands_out, raw_out : ndarray, shape (N, 2)
        Receive the applied (clipped) and the unclipped commands.
    controller_out : ndarray, shape (N, n_z)
        Receives the controller state at each sample.
    inputs_out : ndarray, shape (N, 5)
        Receives the controller input w.

    Returns
    -------
    int
        Number of samples completed: N, or fewer if the state stopped being finite.

    Notes
    -----
    The plant step is :func:`plant_step` written out: calling it here made the kernel
    15-25 % slower (benchmarks/bench_closed_loop.py), past its budget of 1.5 times a plain
    C loop. The step-by-step path (:mod:`smismo.simulate.stepwise`) calls it.
    """
    n = initial_state.shape[0]
    order = initial_controller.shape[0]
    scheduled = schedule.shape[0] > 1
    ctrl_a, ctrl_b = np.empty((order, order)), np.empty((order, 5))
    ctrl_c, ctrl_d, ctrl_e = np.empty((2, order)), np.empty((2, 5)), np.empty((order, 2))
    schedule_matrices(
        schedule,
        0.0,
        stack_a,
        stack_b,
        stack_c,
        stack_d,
        stack_e,
        ctrl_a,
        ctrl_b,
        ctrl_c,
        ctrl_d,
        ctrl_e,
    )
    x = initial_state.copy()
    z = initial_controller.copy()
    z_next = np.empty(order)
    w = np.empty(5)
    u = np.empty(2)
    raw = np.empty(2)
    k1, k2, k3, k4, trial = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    x_next = np.empty(n)
    for k in range(references.shape[0]):
        if not _all_finite(x):
            return k
        for i in range(n):
            states_out[k, i] = x[i] + (linear_offset[i] if linear else 0.0)
        for i in range(3):
            w[i] = states_out[k, i + 1] + noise[k, i] - measurement_offset[i]
        w[3] = references[k, 0] - reference_offset[0]
        w[4] = references[k, 1] - reference_offset[1]
        if scheduled:
            schedule_matrices(
                schedule,
                states_out[k, 0],
                stack_a,
                stack_b,
                stack_c,
                stack_d,
                stack_e,
                ctrl_a,
                ctrl_b,
                ctrl_c,
                ctrl_d,
                ctrl_e,
            )
        for j in range(2):
            value = command_offset[j]
            for i in range(order):
                value += ctrl_c[j, i] * z[i]
            for i in range(5):
                value += ctrl_d[j, i] * w[i]
            raw[j] = value
            u[j] = min(command_limit, max(-command_limit, value))
        for i in range(order):
            value = 0.0
            for m in range(order):
                value += ctrl_a[i, m] * z[m]
            for m in range(5):
                value += ctrl_b[i, m] * w[m]
            for j in range(2):
                value += ctrl_e[i, j] * (u[j] - raw[j])
            z_next[i] = value
        for i in range(order):
            controller_out[k, i] = z[i]
            z[i] = z_next[i]
        for i in range(5):
            inputs_out[k, i] = w[i]
        for j in range(2):
            commands_out[k, j] = u[j]
            raw_out[k, j] = raw[j]
        if linear:
            for i in range(n):
                value = input_matrix[i, 2] * (forces[k] - linear_inputs[2])
                for m in range(n):
                    value += transition[i, m] * x[m]
                for j in range(2):
                    value += input_matrix[i, j] * (u[j] - linear_inputs[j])
                x_next[i] = value
            for i in range(n):
                x[i] = x_next[i]
        else:
            wanted = math.ceil(sample_time * local_rate(x, u, c) / step_limit)
            steps = min(max(wanted, 1), max_substeps)
            _rk4(x, u, forces[k], c, sample_time / steps, steps, k1, k2, k3, k4, trial)
    completed: int = references.shape[0]
    return completed
