"""The batch kernel: many closed-loop scenarios side by side, parallel over the cores.

Each scenario of a batch has its own plant (a row of constants: mass, bulk modulus,
friction, supply pressure, valve gains, ...), its own load level, its own noise and start;
all share one controller realisation and the reference. Scenarios run in groups of
:data:`LANES`, one group per task of the thread pool: within a group every quantity is an
array with one column per scenario and every loop runs over the columns innermost, so the
compiler evaluates the plant (:func:`smismo.plant.state_rates`, the one source of the
physics) for several scenarios in one vector instruction. Each scenario keeps its own
Runge-Kutta steps, sized by its own local rate as in :mod:`smismo.simulate.kernel`; a
scenario that needs fewer steps than its group's slowest sits the extra ones out.

Nothing is logged per sample: the kernel keeps what the metrics need, the velocity around
the measured step and running sums (squared tracking errors, saturated samples, the
trapezoidal integrals of the power flows).

Scenarios are independent: a scenario's result does not depend on the batch or the group
it runs in, nor on the number of threads (the operations per scenario are those of a
scalar loop, in the same order; no fast-math reassociation).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit_entry
from smismo.plant import (
    PlantConstants,
    air_expansion,
    bulk_modulus_with,
    clipped_openings,
    constants_at,
    power_flows,
    rate_bound,
    spool_rates,
    state_rates,
)
from smismo.simulate.kernel import schedule_point

__all__ = ["LANES", "SUMS", "run_batch"]

LANES = 32
"""Scenarios per group: the columns of the group's arrays (measured: 8 columns 300, 16
columns 258, 32 columns 244 ns per scenario and sample on one core)."""
_SPOOL_COLUMN = PlantConstants._fields.index("spool_dynamics")
"""Column of the spool-dynamics flag in :func:`smismo.plant.constants_row`."""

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


@jit_entry
def _openings(
    x: NDArray[np.float64], u: NDArray[np.float64], spool: bool, out: NDArray[np.float64]
) -> None:
    """Valve openings [-] of every column into ``out``, shape (2, L).

    The clipped commands, or with spool dynamics the clipped spool positions
    (:func:`smismo.plant.valve_openings`).
    """
    if spool:
        for lane in range(x.shape[1]):
            out[0, lane], out[1, lane] = clipped_openings(x[4, lane], x[6, lane])
    else:
        for lane in range(x.shape[1]):
            out[0, lane], out[1, lane] = clipped_openings(u[0, lane], u[1, lane])


@jit_entry
def _rates(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    force: NDArray[np.float64],
    table: NDArray[np.float64],
    spool: bool,
    beta: NDArray[np.float64],
    opening: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """State derivatives of every column: ``out[:, l] = f(x[:, l], u[:, l], force[l])``.

    The power functions of the bulk moduli (library calls) come first in a loop of their
    own; the rest of the bulk moduli and of the state equations follows in loops without
    branches between columns, which the compiler vectorises. ``beta`` and ``opening``,
    shape (2, L), are scratch space.
    """
    lanes = x.shape[1]
    for lane in range(lanes):
        c = constants_at(table, lane)
        beta[0, lane] = air_expansion(x[2, lane], c)
        beta[1, lane] = air_expansion(x[3, lane], c)
    for lane in range(lanes):
        c = constants_at(table, lane)
        beta[0, lane] = bulk_modulus_with(x[2, lane], beta[0, lane], c)
        beta[1, lane] = bulk_modulus_with(x[3, lane], beta[1, lane], c)
    _openings(x, u, spool, opening)
    for lane in range(lanes):
        c = constants_at(table, lane)
        out[0, lane], out[1, lane], out[2, lane], out[3, lane] = state_rates(
            x[0, lane], x[1, lane], x[2, lane], x[3, lane], opening[0, lane], opening[1, lane],
            force[lane], beta[0, lane], beta[1, lane], c,
        )  # fmt: skip
    if spool:
        for lane in range(lanes):
            c = constants_at(table, lane)
            out[4, lane], out[5, lane] = spool_rates(
                x[4, lane], x[5, lane], u[0, lane], c.piston_spool_frequency,
                c.piston_spool_damping,
            )  # fmt: skip
            out[6, lane], out[7, lane] = spool_rates(
                x[6, lane], x[7, lane], u[1, lane], c.rod_spool_frequency, c.rod_spool_damping
            )


@jit_entry
def _plant_step(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    force: NDArray[np.float64],
    table: NDArray[np.float64],
    spool: bool,
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    steps: NDArray[np.int64],
    h: NDArray[np.float64],
    k1: NDArray[np.float64],
    k2: NDArray[np.float64],
    k3: NDArray[np.float64],
    k4: NDArray[np.float64],
    trial: NDArray[np.float64],
    beta: NDArray[np.float64],
    opening: NDArray[np.float64],
) -> None:
    """Advance every column over one sample: classical RK4, steps sized per column.

    Column ``l`` takes ``ceil(T rate_l / step_limit)`` steps (1 to ``max_substeps``), the
    rule of :func:`smismo.simulate.kernel.plant_step`.
    """
    n, lanes = x.shape
    most = 1
    _openings(x, u, spool, opening)
    for lane in range(lanes):
        c = constants_at(table, lane)
        x_vp, x_vr = opening[0, lane], opening[1, lane]
        rate = rate_bound(x[0, lane], x[1, lane], x[2, lane], x[3, lane], x_vp, x_vr, c)
        wanted = math.ceil(sample_time * rate / step_limit) if math.isfinite(rate) else 1
        steps[lane] = min(max(wanted, 1), max_substeps)
        h[lane] = sample_time / steps[lane]
        most = max(most, steps[lane])
    for step in range(most):
        _rates(x, u, force, table, spool, beta, opening, k1)
        for i in range(n):
            for lane in range(lanes):
                trial[i, lane] = x[i, lane] + 0.5 * h[lane] * k1[i, lane]
        _rates(trial, u, force, table, spool, beta, opening, k2)
        for i in range(n):
            for lane in range(lanes):
                trial[i, lane] = x[i, lane] + 0.5 * h[lane] * k2[i, lane]
        _rates(trial, u, force, table, spool, beta, opening, k3)
        for i in range(n):
            for lane in range(lanes):
                trial[i, lane] = x[i, lane] + h[lane] * k3[i, lane]
        _rates(trial, u, force, table, spool, beta, opening, k4)
        for i in range(n):
            for lane in range(lanes):
                advanced = x[i, lane] + h[lane] / 6.0 * (
                    k1[i, lane] + 2.0 * k2[i, lane] + 2.0 * k3[i, lane] + k4[i, lane]
                )
                x[i, lane] = advanced if step < steps[lane] else x[i, lane]


@jit_entry
def _blend_column(
    stack: NDArray[np.float64],
    j: int,
    upper: int,
    t: float,
    out: NDArray[np.float64],
    lane: int,
) -> None:
    for r in range(out.shape[0]):
        for q in range(out.shape[1]):
            out[r, q, lane] = (1.0 - t) * stack[j, r, q] + t * stack[upper, r, q]


@jit_entry
def _schedule_columns(
    schedule: NDArray[np.float64],
    positions: NDArray[np.float64],
    stack_a: NDArray[np.float64],
    stack_b: NDArray[np.float64],
    stack_c: NDArray[np.float64],
    stack_d: NDArray[np.float64],
    stack_e: NDArray[np.float64],
    ctrl_a: NDArray[np.float64],
    ctrl_b: NDArray[np.float64],
    ctrl_c: NDArray[np.float64],
    ctrl_d: NDArray[np.float64],
    ctrl_e: NDArray[np.float64],
) -> None:
    """Each column's controller matrices at its position ``positions[l]`` [m].

    :func:`smismo.simulate.kernel.schedule_matrices` per column.
    """
    for lane in range(positions.shape[0]):
        j, upper, t = schedule_point(schedule, positions[lane])
        _blend_column(stack_a, j, upper, t, ctrl_a, lane)
        _blend_column(stack_b, j, upper, t, ctrl_b, lane)
        _blend_column(stack_c, j, upper, t, ctrl_c, lane)
        _blend_column(stack_d, j, upper, t, ctrl_d, lane)
        _blend_column(stack_e, j, upper, t, ctrl_e, lane)


@jit_entry
def _controller_step(
    z: NDArray[np.float64],
    w: NDArray[np.float64],
    ctrl_a: NDArray[np.float64],
    ctrl_b: NDArray[np.float64],
    ctrl_c: NDArray[np.float64],
    ctrl_d: NDArray[np.float64],
    ctrl_e: NDArray[np.float64],
    command_offset: NDArray[np.float64],
    command_limit: float,
    u: NDArray[np.float64],
    raw: NDArray[np.float64],
    z_next: NDArray[np.float64],
) -> None:
    """One sample of the controller realisation in every column.

    ``u_raw = u_0 + C z + D w``, ``u = clip(u_raw)``, ``z <- A z + B w + E (u - u_raw)``
    (:mod:`smismo.control.realisation`), summed in the order of the single-scenario kernel.
    """
    order, lanes = z.shape
    for j in range(2):
        for lane in range(lanes):
            raw[j, lane] = command_offset[j]
        for i in range(order):
            for lane in range(lanes):
                raw[j, lane] += ctrl_c[j, i, lane] * z[i, lane]
        for i in range(5):
            for lane in range(lanes):
                raw[j, lane] += ctrl_d[j, i, lane] * w[i, lane]
        for lane in range(lanes):
            u[j, lane] = min(command_limit, max(-command_limit, raw[j, lane]))
    for i in range(order):
        for lane in range(lanes):
            z_next[i, lane] = 0.0
        for m in range(order):
            for lane in range(lanes):
                z_next[i, lane] += ctrl_a[i, m, lane] * z[m, lane]
        for m in range(5):
            for lane in range(lanes):
                z_next[i, lane] += ctrl_b[i, m, lane] * w[m, lane]
        for j in range(2):
            for lane in range(lanes):
                z_next[i, lane] += ctrl_e[i, j, lane] * (u[j, lane] - raw[j, lane])
    for i in range(order):
        for lane in range(lanes):
            z[i, lane] = z_next[i, lane]


@jit_entry
def _run_group(
    first: int,
    last: int,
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
    """Scenarios ``first`` to ``last - 1`` (at most :data:`LANES`) as the columns of a group."""
    lanes = last - first
    samples = references.shape[0]
    n = initial_states.shape[1]
    order = stack_a.shape[1]
    scheduled = schedule.shape[0] > 1
    table = np.empty((constants.shape[1], lanes))
    x = np.empty((n, lanes))
    z = np.empty((order, lanes))
    level = np.empty(lanes)
    for lane in range(lanes):
        b = first + lane
        for j in range(constants.shape[1]):
            table[j, lane] = constants[b, j]
        for i in range(n):
            x[i, lane] = initial_states[b, i]
        for i in range(order):
            z[i, lane] = initial_controllers[b, i]
        level[lane] = load_levels[b]
    spool = table[_SPOOL_COLUMN, 0] != 0.0
    ctrl_a, ctrl_b = np.empty((order, order, lanes)), np.empty((order, 5, lanes))
    ctrl_c, ctrl_d = np.empty((2, order, lanes)), np.empty((2, 5, lanes))
    ctrl_e = np.empty((order, 2, lanes))
    matrices = (stack_a, stack_b, stack_c, stack_d, stack_e, ctrl_a, ctrl_b, ctrl_c, ctrl_d, ctrl_e)
    _schedule_columns(schedule, np.zeros(lanes), *matrices)
    w = np.empty((5, lanes))
    u, raw = np.empty((2, lanes)), np.empty((2, lanes))
    z_next = np.empty((order, lanes))
    force = np.empty(lanes)
    steps, h = np.empty(lanes, np.int64), np.empty(lanes)
    k1, k2, k3, k4 = (
        np.empty((n, lanes)),
        np.empty((n, lanes)),
        np.empty((n, lanes)),
        np.empty((n, lanes)),
    )
    trial, beta, opening = np.empty((n, lanes)), np.empty((2, lanes)), np.empty((2, lanes))
    sums = np.zeros((len(SUMS) - 1, lanes))
    previous = np.zeros((7, lanes))
    alive = np.ones(lanes, np.bool_)
    completed = np.full(lanes, samples, np.int64)
    for k in range(samples):
        running = False
        for lane in range(lanes):
            if alive[lane]:
                for i in range(n):
                    if not math.isfinite(x[i, lane]):
                        alive[lane] = False
                if alive[lane]:
                    running = True
                else:
                    completed[lane] = k
        if not running:
            break
        for lane in range(lanes):
            force[lane] = base_forces[k] * level[lane]
        for i in range(3):
            for lane in range(lanes):
                w[i, lane] = x[i + 1, lane] + noise[first + lane, k, i] - measurement_offset[i]
        for lane in range(lanes):
            w[3, lane] = references[k, 0] - reference_offset[0]
            w[4, lane] = references[k, 1] - reference_offset[1]
        if scheduled:
            _schedule_columns(schedule, x[0], *matrices)
        _controller_step(
            z, w, ctrl_a, ctrl_b, ctrl_c, ctrl_d, ctrl_e, command_offset, command_limit,
            u, raw, z_next,
        )  # fmt: skip
        if window_start <= k < window_end:
            for lane in range(lanes):
                window_out[first + lane, k - window_start] = x[1, lane]
        for lane in range(lanes):
            if alive[lane]:
                sums[0, lane] += (x[1, lane] - references[k, 0]) ** 2
                sums[1, lane] += (x[3, lane] - references[k, 1]) ** 2
                if abs(raw[0, lane]) >= 1.0 or abs(raw[1, lane]) >= 1.0:
                    sums[2, lane] += 1.0
        for lane in range(lanes):  # the openings of the single-run metrics (result.openings)
            c = constants_at(table, lane)
            if spool:
                x_vp, x_vr = clipped_openings(x[4, lane], x[6, lane])
            else:
                x_vp, x_vr = u[0, lane], u[1, lane]
            flows = power_flows(x[1, lane], x[2, lane], x[3, lane], x_vp, x_vr, force[lane], c)
            for j in range(7):
                if alive[lane] and k > 0:
                    sums[3 + j, lane] += 0.5 * (previous[j, lane] + flows[j]) * sample_time
                previous[j, lane] = flows[j]
        _plant_step(
            x, u, force, table, spool, sample_time, step_limit, max_substeps, steps, h,
            k1, k2, k3, k4, trial, beta, opening,
        )  # fmt: skip
    for lane in range(lanes):
        for j in range(len(SUMS) - 1):
            sums_out[first + lane, j] = sums[j, lane]
        sums_out[first + lane, len(SUMS) - 1] = completed[lane]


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
    groups = (count + LANES - 1) // LANES
    for g in numba.prange(groups):
        _run_group(
            g * LANES, min(count, (g + 1) * LANES), initial_states, constants, schedule,
            stack_a, stack_b, stack_c, stack_d, stack_e, initial_controllers,
            measurement_offset, reference_offset, command_offset, command_limit, references,
            base_forces, load_levels, noise, sample_time, step_limit, max_substeps,
            window_start, window_end, window_out, sums_out,
        )  # fmt: skip
