"""The batch kernel: many closed-loop scenarios side by side, parallel over the cores.

Each scenario of a batch has its own plant (a row of constants: mass, bulk modulus,
friction, supply pressure, valve gains, ...), its own load level, its own noise and start;
all share one controller realisation and the reference. The loop per scenario is the one of
:mod:`smismo.simulate.kernel` (the same plant functions, the same Runge-Kutta steps sized
by the plant's local rate), but nothing is logged per sample: the kernel keeps what the
metrics need, the velocity around the measured step and running sums (squared tracking
errors, saturated samples, the trapezoidal integrals of the power flows).

Scenarios are independent: a scenario's result does not depend on the batch it runs in,
nor on the number of threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from smismo.plant import constants_from_row, power_flows_at
from smismo.simulate.kernel import controller_step, plant_step, schedule_matrices

__all__ = ["SUMS", "run_batch"]

SUMS = (
    "squared_velocity_error",
    "squared_rod_pressure_error",
    "saturated_samples",
    "pump",
    "tank_return",
    "piston_valve_loss",
    "rod_valve_loss",
    "mechanical_work",
    "friction_loss",
    "gravity_work",
    "completed",
)
"""The running sums the batch kernel returns per scenario, in this order."""


@numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def run_batch(
    initial_states: NDArray[np.float64],
    constants: NDArray[np.float64],
    schedule: NDArray[np.float64],
    stack_a: NDArray[np.float64],
    stack_b: NDArray[np.float64],
    stack_c: NDArray[np.float64],
    stack_d: NDArray[np.float64],
    stack_e: NDArray[np.float64],
    initial_controllers: NDArray[np.float64],
    measurement_offset: NDArray[np.float64],
    reference_offset: NDArray[np.float64],
    command_offset: NDArray[np.float64],
    command_limit: float,
    references: NDArray[np.float64],
    base_forces: NDArray[np.float64],
    load_levels: NDArray[np.float64],
    noise: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    window_start: int,
    window_end: int,
    window_out: NDArray[np.float64],
    sums_out: NDArray[np.float64],
) -> None:
    """Run ``B`` scenarios of ``N`` samples each.

    Parameters
    ----------
    initial_states : ndarray, shape (B, n)
        Plant states at t = 0 (SI units).
    constants : ndarray, shape (B, 27)
        Plant constants per scenario (:func:`smismo.plant.constants_row`).
    schedule, stack_a, stack_b, stack_c, stack_d, stack_e : ndarray
        The shared controller realisation, as for
        :func:`smismo.simulate.kernel.run_closed_loop`.
    initial_controllers : ndarray, shape (B, n_z)
    measurement_offset, reference_offset, command_offset : ndarray
        y_0 (3,), r_0 (2,), u_0 (2,).
    command_limit : float
        Valve limit [-].
    references : ndarray, shape (N, 2)
        Shared ``[v_ref, p_r,ref]``.
    base_forces : ndarray, shape (N,)
        The load profile [N], scaled per scenario by ``load_levels`` (B,).
    noise : ndarray, shape (B, N, 3)
        Measurement noise per scenario.
    sample_time, step_limit, max_substeps
        As in :func:`smismo.simulate.kernel.run_closed_loop`.
    window_start, window_end : int
        Samples whose velocity is kept (the measured step).
    window_out : ndarray, shape (B, window_end - window_start)
        Receives the velocity in the window.
    sums_out : ndarray, shape (B, len(SUMS))
        Receives the running sums of :data:`SUMS` (``completed``: samples run).
    """
    count = initial_states.shape[0]
    samples = references.shape[0]
    n = initial_states.shape[1]
    order = stack_a.shape[1]
    scheduled = schedule.shape[0] > 1
    for b in numba.prange(count):
        c = constants_from_row(constants[b])
        ctrl_a, ctrl_b = np.empty((order, order)), np.empty((order, 5))
        ctrl_c, ctrl_d, ctrl_e = np.empty((2, order)), np.empty((2, 5)), np.empty((order, 2))
        schedule_matrices(
            schedule, 0.0, stack_a, stack_b, stack_c, stack_d, stack_e,
            ctrl_a, ctrl_b, ctrl_c, ctrl_d, ctrl_e,
        )  # fmt: skip
        x = initial_states[b].copy()
        z = initial_controllers[b].copy()
        z_next = np.empty(order)
        w = np.empty(5)
        u = np.empty(2)
        raw = np.empty(2)
        k1, k2, k3, k4, trial = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        sums = np.zeros(11)
        previous = np.zeros(7)
        completed = samples
        for k in range(samples):
            finite = True
            for i in range(n):
                if not math.isfinite(x[i]):
                    finite = False
            if not finite:
                completed = k
                break
            force = base_forces[k] * load_levels[b]
            for i in range(3):
                w[i] = x[i + 1] + noise[b, k, i] - measurement_offset[i]
            w[3] = references[k, 0] - reference_offset[0]
            w[4] = references[k, 1] - reference_offset[1]
            if scheduled:
                schedule_matrices(
                    schedule, x[0], stack_a, stack_b, stack_c, stack_d, stack_e,
                    ctrl_a, ctrl_b, ctrl_c, ctrl_d, ctrl_e,
                )  # fmt: skip
            controller_step(
                z,
                w,
                ctrl_a,
                ctrl_b,
                ctrl_c,
                ctrl_d,
                ctrl_e,
                command_offset,
                command_limit,
                u,
                raw,
                z_next,
            )
            if window_start <= k < window_end:
                window_out[b, k - window_start] = x[1]
            sums[0] += (x[1] - references[k, 0]) ** 2
            sums[1] += (x[3] - references[k, 1]) ** 2
            if abs(raw[0]) >= 1.0 or abs(raw[1]) >= 1.0:
                sums[2] += 1.0
            flows = power_flows_at(x, u[0], u[1], force, c)
            for j in range(7):
                if k > 0:
                    sums[3 + j] += 0.5 * (previous[j] + flows[j]) * sample_time
                previous[j] = flows[j]
            plant_step(x, u, force, c, sample_time, step_limit, max_substeps, k1, k2, k3, k4, trial)
        sums[10] = completed
        for j in range(11):
            sums_out[b, j] = sums[j]
