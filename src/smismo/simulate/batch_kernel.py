"""The batch kernel: many closed-loop scenarios side by side, parallel over the cores (numba).

Each scenario of a batch has its own plant (a row of constants: mass, bulk modulus,
friction, supply pressure, valve gains, ...), its own load level, its own noise and start;
all share one controller realisation and the reference. Scenarios run in groups of
:data:`LANES`, one group per task of the thread pool: within a group every quantity is an
array with one column per scenario and every loop runs over the columns innermost, so the
compiler evaluates the plant (:func:`smismo.plant.state_rates`, the one source of the
physics) for several scenarios in one vector instruction. Each scenario keeps its own
Runge-Kutta steps, sized by its own local rate by the rule of the single-run kernel
(:func:`smismo.simulate.loop.substeps`); a scenario that needs fewer steps than its group's
slowest sits the extra ones out. The closed-loop sample is the single-run kernel's
(:mod:`smismo.simulate.loop`), with one lane per scenario.

Nothing is logged per sample: the kernel keeps what the metrics need, the velocity around
the measured step and running sums (squared tracking errors, saturated samples, the
trapezoidal integrals of the power flows). :func:`smismo.simulate.batch.simulate_batch`
is its front door.

Scenarios are independent: a scenario's result does not depend on the batch or the group
it runs in, nor on the number of threads (the operations per scenario are those of a
scalar loop, in the same order; no fast-math reassociation).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit_entry
from smismo.control.controller import COMMAND_LIMIT, ControllerArrays
from smismo.plant import (
    POWER_FLOWS,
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
from smismo.simulate.axis import axis_state_lanes, segment_end, send, sense
from smismo.simulate.loop import (
    controller_input,
    controller_sample,
    lane_law,
    schedule_law,
    substeps,
)

__all__ = ["LANES", "SUMS", "BatchOutputs", "BatchRuns", "BatchShared", "run_batch"]

LANES = 32
"""Scenarios per group: the columns of the group's arrays (measured: 8 columns 300, 16
columns 258, 32 columns 244 ns per scenario and sample on one core)."""
_SPOOL_COLUMN = PlantConstants._fields.index("spool_dynamics")
"""Column of the spool-dynamics flag in :func:`smismo.plant.constants_row`."""
_MASS_COLUMN = PlantConstants._fields.index("mass")
"""Column of the moved mass [kg]."""

SUMS = (
    "squared_velocity_error",
    "squared_rod_pressure_error",
    "saturated_samples",
    *POWER_FLOWS,
    "kinetic_energy",
    "lowest_pressure",
    "highest_pressure",
    "completed",
)
"""What the batch kernel returns per scenario, in this order: running sums, the energies
integrated from :data:`smismo.plant.POWER_FLOWS` [J], the kinetic energy gained over the
run [J], the lowest and highest chamber pressure [Pa], the samples completed."""
_KINETIC = SUMS.index("kinetic_energy")
_LOWEST = SUMS.index("lowest_pressure")
_HIGHEST = SUMS.index("highest_pressure")
_FLOWS = len(POWER_FLOWS)
_FIRST_FLOW = SUMS.index(POWER_FLOWS[0])


@jit_entry
def _openings(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    table: NDArray[np.float64],
    spool: bool,
    out: NDArray[np.float64],
) -> None:
    """Valve openings [-] of every column into ``out``, shape (2, L).

    The clipped commands, or with spool dynamics the clipped spool positions, through
    the column's valve overlap (:func:`smismo.plant.valve_openings`).
    """
    if spool:
        for lane in range(x.shape[1]):
            c = constants_at(table, lane)
            out[0, lane], out[1, lane] = clipped_openings(x[4, lane], x[6, lane], c)
    else:
        for lane in range(x.shape[1]):
            c = constants_at(table, lane)
            out[0, lane], out[1, lane] = clipped_openings(u[0, lane], u[1, lane], c)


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
    _openings(x, u, table, spool, opening)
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
    durations: NDArray[np.float64],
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
    """Advance every column over its duration [s]: classical RK4, steps sized per column.

    Column ``l`` takes :func:`~smismo.simulate.loop.substeps` steps over
    ``durations[l]``, from its local rate (none where the duration is zero).
    """
    n, lanes = x.shape
    most = 1
    _openings(x, u, table, spool, opening)
    for lane in range(lanes):
        c = constants_at(table, lane)
        x_vp, x_vr = opening[0, lane], opening[1, lane]
        rate = rate_bound(x[0, lane], x[1, lane], x[2, lane], x[3, lane], x_vp, x_vr, c)
        duration = durations[lane]
        steps[lane] = substeps(rate, duration, step_limit, max_substeps) if duration > 0.0 else 0
        h[lane] = duration / steps[lane] if duration > 0.0 else 0.0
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


class BatchRuns(NamedTuple):
    """The scenarios of a batch, one row each (SI units).

    Attributes
    ----------
    initial_states : ndarray, shape (B, n)
        Plant states at t = 0.
    constants : ndarray, shape (B, 29)
        Plant constants (:func:`smismo.plant.constants_row`).
    initial_controllers : ndarray, shape (B, n_z)
        Controller states at t = 0 (bumpless).
    load_levels : ndarray, shape (B,)
        Factors on the shared load profile [-].
    noise : ndarray, shape (B, N, 3)
        Measurement noise on ``[v, p_p, p_r]``.
    initial_commands : ndarray, shape (B, 2)
        The commands the valves hold at the start [-].
    sensors : ndarray, shape (B, 4, 7)
        Each scenario's :func:`smismo.simulate.axis.sensor_table` (axis effects).
    command_delays : ndarray, shape (B,)
        Each scenario's command delay [samples] (axis effects).
    offsets : ndarray, shape (B, N + 1) or (B, 1)
        Each scenario's sample instants off their grid points [samples] (axis effects;
        one zero column without jitter in the batch).
    """

    initial_states: NDArray[np.float64]
    constants: NDArray[np.float64]
    initial_controllers: NDArray[np.float64]
    load_levels: NDArray[np.float64]
    noise: NDArray[np.float64]
    initial_commands: NDArray[np.float64]
    sensors: NDArray[np.float64]
    command_delays: NDArray[np.float64]
    offsets: NDArray[np.float64]


class BatchShared(NamedTuple):
    """What the scenarios of a batch share (SI units).

    Attributes
    ----------
    references : ndarray, shape (N, 2)
        ``[v_ref, p_r,ref]``.
    base_forces : ndarray, shape (N,)
        The load profile [N], scaled per scenario by ``BatchRuns.load_levels``.
    command_limit : float
        Valve limit [-].
    sample_time, step_limit, max_substeps
        As in :func:`smismo.simulate.kernel.run_closed_loop`.
    window_start, window_end : int
        Samples whose velocity is kept (the measured step).
    axis : bool
        Whether any scenario has axis effects (:mod:`smismo.simulate.axis`): then every
        scenario reads its sensors and runs its command path (an ideal one exactly as
        without).
    ring : int
        Ring length of the axis histories (:func:`smismo.simulate.axis.ring_size`).
    """

    references: NDArray[np.float64]
    base_forces: NDArray[np.float64]
    command_limit: float
    sample_time: float
    step_limit: float
    max_substeps: int
    window_start: int
    window_end: int
    axis: bool = False
    ring: int = 1


class BatchOutputs(NamedTuple):
    """What the batch kernel fills in.

    Attributes
    ----------
    window : ndarray, shape (B, window_end - window_start)
        The velocity in the window of the measured step [m/s].
    sums : ndarray, shape (B, len(SUMS))
        The running sums of :data:`SUMS` (``completed``: samples run).
    """

    window: NDArray[np.float64]
    sums: NDArray[np.float64]


@jit_entry
def _run_group(
    first: int, last: int, runs: BatchRuns, controller: ControllerArrays, shared: BatchShared,
    out: BatchOutputs,
) -> None:  # fmt: skip
    """Scenarios ``first`` to ``last - 1`` (at most :data:`LANES`) as the columns of a group."""
    references, base_forces, command_limit = (
        shared.references, shared.base_forces, shared.command_limit,
    )  # fmt: skip
    sample_time, step_limit, max_substeps = (
        shared.sample_time, shared.step_limit, shared.max_substeps,
    )  # fmt: skip
    window_start, window_end = shared.window_start, shared.window_end
    lanes = last - first
    samples = references.shape[0]
    constants, noise = runs.constants, runs.noise
    n = runs.initial_states.shape[1]
    order = controller.a.shape[1]
    scheduled = controller.schedule.shape[0] > 1
    table = np.empty((constants.shape[1], lanes))
    x = np.empty((n, lanes))
    z = np.empty((order, lanes))
    level = np.empty(lanes)
    for lane in range(lanes):
        b = first + lane
        for j in range(constants.shape[1]):
            table[j, lane] = constants[b, j]
        for i in range(n):
            x[i, lane] = runs.initial_states[b, i]
        for i in range(order):
            z[i, lane] = runs.initial_controllers[b, i]
        level[lane] = runs.load_levels[b]
    spool = table[_SPOOL_COLUMN, 0] != 0.0
    on = shared.axis
    signals = np.empty((4, lanes))
    held = np.empty((2, lanes))
    for lane in range(lanes):
        for i in range(4):
            signals[i, lane] = x[i, lane]
        for j in range(2):
            held[j, lane] = runs.initial_commands[first + lane, j] if on else 0.0
    state = axis_state_lanes(shared.ring if on else 1, lanes, signals, held)
    lagged, before, times, history, recorded = (  # not "previous": the flows' below
        state.lagged, state.previous, state.times, state.history, state.recorded,
    )  # fmt: skip
    due, queued, sent, applied, command = (
        state.due, state.queued, state.sent, state.applied, state.command,
    )  # fmt: skip
    sensors, delays, offsets = runs.sensors, runs.command_delays, runs.offsets
    reading = np.empty((4, lanes))
    now, end, durations = np.empty(lanes), np.empty(lanes), np.full(lanes, sample_time)
    jitter = offsets.shape[1] > 1
    law = lane_law(order, lanes)
    schedule_law(controller, np.zeros(lanes), law)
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
    for lane in range(lanes):
        sums[_LOWEST, lane] = np.inf
        sums[_HIGHEST, lane] = -np.inf
    previous = np.zeros((_FLOWS, lanes))
    alive = np.ones(lanes, np.bool_)
    final_velocity = np.zeros(lanes)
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
        if on:
            for lane in range(lanes):
                b = first + lane
                now[lane] = k + (offsets[b, k] if jitter else 0.0)
                end[lane] = k + 1 + (offsets[b, k + 1] if jitter else 0.0)
                sense(
                    sensors, b, lagged, before, times, history, recorded, lane, now[lane],
                    x[0, lane], x[1, lane], x[2, lane], x[3, lane], noise[b, k, 0],
                    noise[b, k, 1], noise[b, k, 2], reading,
                )  # fmt: skip
                controller_input(
                    controller, reading[1, lane], reading[2, lane], reading[3, lane],
                    references[k, 0], references[k, 1], w, lane,
                )  # fmt: skip
            if scheduled:
                schedule_law(controller, reading[0], law)
        else:
            for lane in range(lanes):
                b = first + lane
                controller_input(
                    controller, x[1, lane] + noise[b, k, 0], x[2, lane] + noise[b, k, 1],
                    x[3, lane] + noise[b, k, 2], references[k, 0], references[k, 1], w, lane,
                )  # fmt: skip
            if scheduled:
                schedule_law(controller, x[0], law)
        controller_sample(
            law, controller.command_offset, command_limit, z, w, u, raw, z_next, lanes
        )
        if on:  # queue the commands; the valves hold those due now
            for lane in range(lanes):
                b = first + lane
                send(due, queued, sent, lane, now[lane] + delays[b], u[0, lane], u[1, lane])
                stop = segment_end(due, queued, sent, applied, command, lane, now[lane], end[lane])
                held[0, lane], held[1, lane] = command[0, lane], command[1, lane]
                durations[lane] = (stop - now[lane]) * sample_time
                now[lane] = stop
        for lane in range(lanes):
            if alive[lane]:
                final_velocity[lane] = x[1, lane]
        if window_start <= k < window_end:
            for lane in range(lanes):
                out.window[first + lane, k - window_start] = x[1, lane]
        for lane in range(lanes):
            if alive[lane]:
                sums[0, lane] += (x[1, lane] - references[k, 0]) ** 2
                sums[1, lane] += (x[3, lane] - references[k, 1]) ** 2
                low = min(x[2, lane], x[3, lane])
                high = max(x[2, lane], x[3, lane])
                sums[_LOWEST, lane] = min(sums[_LOWEST, lane], low)
                sums[_HIGHEST, lane] = max(sums[_HIGHEST, lane], high)
                if abs(raw[0, lane]) >= COMMAND_LIMIT or abs(raw[1, lane]) >= COMMAND_LIMIT:
                    sums[2, lane] += 1.0
        for lane in range(lanes):  # the openings of the single-run metrics (result.openings)
            c = constants_at(table, lane)
            if spool:
                x_vp, x_vr = clipped_openings(x[4, lane], x[6, lane], c)
            elif on:  # the commands the valves hold
                x_vp, x_vr = clipped_openings(held[0, lane], held[1, lane], c)
            else:  # the commands as the valves take them (clipped, with limits off too)
                x_vp, x_vr = clipped_openings(u[0, lane], u[1, lane], c)
            flows = power_flows(
                x[0, lane], x[1, lane], x[2, lane], x[3, lane], x_vp, x_vr, force[lane], c
            )
            for j in range(_FLOWS):
                if alive[lane] and k > 0:
                    trapezoid = 0.5 * (previous[j, lane] + flows[j]) * sample_time
                    sums[_FIRST_FLOW + j, lane] += trapezoid
                previous[j, lane] = flows[j]
        if not on:
            _plant_step(
                x, u, force, table, spool, durations, step_limit, max_substeps, steps, h,
                k1, k2, k3, k4, trial, beta, opening,
            )  # fmt: skip
            continue
        while True:  # the segments between the commands' due times, in every lane at once
            _plant_step(
                x, held, force, table, spool, durations, step_limit, max_substeps, steps, h,
                k1, k2, k3, k4, trial, beta, opening,
            )  # fmt: skip
            going = False
            for lane in range(lanes):
                if now[lane] < end[lane]:
                    stop = segment_end(
                        due, queued, sent, applied, command, lane, now[lane], end[lane]
                    )
                    held[0, lane] = command[0, lane]
                    held[1, lane] = command[1, lane]
                    durations[lane] = (stop - now[lane]) * sample_time
                    now[lane] = stop
                    going = True
                else:
                    durations[lane] = 0.0
            if not going:
                break
    for lane in range(lanes):
        if alive[lane]:  # the kinetic energy gained from the first sample to the last one
            start = runs.initial_states[first + lane, 1]
            sums[_KINETIC, lane] = (
                0.5 * table[_MASS_COLUMN, lane] * (final_velocity[lane] ** 2 - start**2)
            )
        for j in range(len(SUMS) - 1):
            out.sums[first + lane, j] = sums[j, lane]
        out.sums[first + lane, len(SUMS) - 1] = completed[lane]


@numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def run_batch(
    runs: BatchRuns, controller: ControllerArrays, shared: BatchShared, out: BatchOutputs
) -> None:
    """Run ``B`` scenarios of ``N`` samples each.

    Parameters
    ----------
    runs : BatchRuns
        The scenarios.
    controller : ControllerArrays
        The shared controller realisation.
    shared : BatchShared
        References, load profile, limits and step sizing.
    out : BatchOutputs
        Receives the window and the sums.
    """
    count = runs.initial_states.shape[0]
    groups = (count + LANES - 1) // LANES
    for g in numba.prange(groups):
        _run_group(g * LANES, min(count, (g + 1) * LANES), runs, controller, shared, out)
