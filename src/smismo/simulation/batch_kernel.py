"""The batch kernel: many closed-loop scenarios side by side, parallel over the cores (numba).

Each scenario of a batch has its own plant (a row of constants: mass, bulk modulus,
friction, supply pressure, valve gains, ...), its own load level, its own noise and start;
all share one controller realisation and the reference. Scenarios run in groups of
:data:`LANES`, one group per task of the thread pool. A group keeps every quantity of the
plant step in one workspace array, row ``r`` of lane ``l`` at ``r * LANES + l`` with the
rows at offsets fixed in this module: the compiler then sees one array with known offsets
(no checks of aliasing between arrays) and every loop over the lanes, innermost, becomes
vector instructions. The plant's functions (:func:`smismo.plant.state_rates`, the one
source of the physics) are straight-line code for that: each choice a selection between
values, the power function of eq. 4.9 in plain arithmetic (:mod:`smismo._vecmath`), no
library calls. Each scenario keeps its own Runge-Kutta steps, sized by its own local rate
by the rule of the single-run kernel (:func:`smismo.simulation.loop.substeps`); a scenario
that needs fewer steps than its group's slowest sits the extra ones out. The closed-loop
sample is the single-run kernel's (:mod:`smismo.simulation.loop`), with one lane per
scenario. Each scenario's noise is drawn in the loop from its key
(:func:`smismo._noise.sample_noise`): the numbers a single run of the same seed draws.

Nothing is logged per sample: the kernel keeps what the metrics need, the velocity around
the measured step and running sums (squared tracking errors, saturated samples, the
trapezoidal integrals of the power flows). :func:`smismo.simulation.batch.simulate_batch`
is its front door.

Scenarios are independent: a scenario's result does not depend on the batch or the group
it runs in, nor on the number of threads (the operations per scenario are those of a
scalar loop, in the same order; no fast-math reassociation or contraction), and it is the
single-run kernel's bit for bit.
"""

from __future__ import annotations

import math

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba
import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit_entry
from smismo._noise import CHANNELS, sample_noise
from smismo._vecmath import larger, smaller
from smismo.control.controller import COMMAND_LIMIT, ControllerArrays
from smismo.plant import (
    clipped_openings,
    power_flows,
)
from smismo.simulation.axis import axis_state_lanes, segment_end, send, sense
from smismo.simulation.batch_layout import (
    ALIVE,
    ENERGY,
    FIELDS,
    FINAL,
    FIRST_FLOW,
    FLOWS,
    FORCE,
    HIGH,
    HIGHEST,
    KINETIC,
    LANES,
    LOW,
    LOWEST,
    MASS_COLUMN,
    NOISE,
    RAW,
    SPOOL_COLUMN,
    SUMS,
    TABLE,
    TALLY,
    WORKSPACE,
    BatchOutputs,
    BatchRuns,
    BatchShared,
    U,
    X,
    at,
    lane_constants,
)
from smismo.simulation.batch_plant import (
    integrate_flow,
    plant_step_lanes,
)
from smismo.simulation.loop import (
    controller_input,
    controller_sample,
    lane_law,
    schedule_law,
)

__all__ = ["LANES", "SUMS", "BatchOutputs", "BatchRuns", "BatchShared", "run_batch"]


@jit_entry
def _account(
    ws: NDArray[np.float64], k: int, v_ref: float, p_ref: float, sample_time: float,
    spool: bool,
) -> None:  # fmt: skip
    """The running sums of sample ``k`` in every lane alive (one vectorised loop).

    Squared tracking errors, saturated samples, extreme pressures, the last velocity, and
    the trapezoids of the power flows at the openings the valves hold.
    """
    for lane in range(LANES):
        c = lane_constants(ws, lane)
        live = ws[at(ALIVE, lane)] != 0.0
        x_p, v = ws[at(X, lane)], ws[at(X + 1, lane)]
        p_p, p_r = ws[at(X + 2, lane)], ws[at(X + 3, lane)]
        tally = ws[at(TALLY, lane)] + (v - v_ref) ** 2
        ws[at(TALLY, lane)] = tally if live else ws[at(TALLY, lane)]
        tally = ws[at(TALLY + 1, lane)] + (p_r - p_ref) ** 2
        ws[at(TALLY + 1, lane)] = tally if live else ws[at(TALLY + 1, lane)]
        saturated = (
            abs(ws[at(RAW, lane)]) >= COMMAND_LIMIT or abs(ws[at(RAW + 1, lane)]) >= COMMAND_LIMIT
        )
        tally = ws[at(TALLY + 2, lane)] + 1.0
        ws[at(TALLY + 2, lane)] = tally if live and saturated else ws[at(TALLY + 2, lane)]
        low = smaller(ws[at(LOW, lane)], smaller(p_p, p_r))
        ws[at(LOW, lane)] = low if live else ws[at(LOW, lane)]
        high = larger(ws[at(HIGH, lane)], larger(p_p, p_r))
        ws[at(HIGH, lane)] = high if live else ws[at(HIGH, lane)]
        ws[at(FINAL, lane)] = v if live else ws[at(FINAL, lane)]
        if spool:  # the openings of the single-run metrics (result.openings)
            x_vp, x_vr = clipped_openings(ws[at(X + 4, lane)], ws[at(X + 6, lane)], c)
        else:  # the commands the valves hold (clipped, with limits off too)
            x_vp, x_vr = clipped_openings(ws[at(U, lane)], ws[at(U + 1, lane)], c)
        f = power_flows(x_p, v, p_p, p_r, x_vp, x_vr, ws[at(FORCE, lane)], c)
        on = live and k > 0
        # one call per flow: a tuple indexed in a loop compiles to a switch (not vectorised)
        integrate_flow(ws, 0, lane, f[0], on, sample_time)
        integrate_flow(ws, 1, lane, f[1], on, sample_time)
        integrate_flow(ws, 2, lane, f[2], on, sample_time)
        integrate_flow(ws, 3, lane, f[3], on, sample_time)
        integrate_flow(ws, 4, lane, f[4], on, sample_time)
        integrate_flow(ws, 5, lane, f[5], on, sample_time)
        integrate_flow(ws, 6, lane, f[6], on, sample_time)
        integrate_flow(ws, 7, lane, f[7], on, sample_time)
        integrate_flow(ws, 8, lane, f[8], on, sample_time)
        integrate_flow(ws, 9, lane, f[9], on, sample_time)
        integrate_flow(ws, 10, lane, f[10], on, sample_time)
        integrate_flow(ws, 11, lane, f[11], on, sample_time)


@jit_entry
def _fixed_sample(
    controller: ControllerArrays, limit: float, z: NDArray[np.float64], w: NDArray[np.float64],
    u: NDArray[np.float64], raw: NDArray[np.float64], z_next: NDArray[np.float64], lanes: int,
) -> None:  # fmt: skip
    """:func:`~smismo.simulation.loop.controller_sample` of a controller without a schedule.

    The same operations in the same order, with each matrix entry read once for all
    lanes (the scheduled form reads each lane's own copy): the loops over lanes vectorise.
    """
    a, b, c, d, e = (
        controller.a[0],
        controller.b[0],
        controller.c[0],
        controller.d[0],
        controller.e[0],
    )
    offset = controller.command_offset
    order = z.shape[0]
    for j in range(2):
        for lane in range(lanes):
            raw[j, lane] = offset[j]
        for i in range(order):
            gain = c[j, i]
            for lane in range(lanes):
                raw[j, lane] += gain * z[i, lane]
        for i in range(5):
            gain = d[j, i]
            for lane in range(lanes):
                raw[j, lane] += gain * w[i, lane]
        for lane in range(lanes):
            u[j, lane] = smaller(limit, larger(-limit, raw[j, lane]))
    for i in range(order):
        for lane in range(lanes):
            z_next[i, lane] = 0.0
        for m in range(order):
            gain = a[i, m]
            for lane in range(lanes):
                z_next[i, lane] += gain * z[m, lane]
        for m in range(5):
            gain = b[i, m]
            for lane in range(lanes):
                z_next[i, lane] += gain * w[m, lane]
        for j in range(2):
            gain = e[i, j]
            for lane in range(lanes):
                z_next[i, lane] += gain * (u[j, lane] - raw[j, lane])
    for i in range(order):
        for lane in range(lanes):
            z[i, lane] = z_next[i, lane]


@jit_entry
def _draw_noise(
    ws: NDArray[np.float64], keys: NDArray[np.uint64], factors: NDArray[np.float64], k: int
) -> None:
    """Each lane's noise of sample ``k`` into the workspace's noise rows.

    A padding lane draws its first lane's.
    """
    for lane in range(LANES):
        first, second, third = sample_noise(keys[lane], k)
        ws[at(NOISE, lane)] = factors[0, lane] * first
        ws[at(NOISE + 1, lane)] = factors[1, lane] * second
        ws[at(NOISE + 2, lane)] = factors[2, lane] * third


@jit_entry
def _run_group(
    first: int, last: int, runs: BatchRuns, controller: ControllerArrays, shared: BatchShared,
    out: BatchOutputs,
) -> None:  # fmt: skip
    """Scenarios ``first`` to ``last - 1`` (at most :data:`LANES`) as the lanes of a group.

    Lanes past ``last - first`` pad the group with copies of its first scenario: the
    plant step's loops always run over :data:`LANES` lanes.
    """
    references, base_forces, command_limit = (
        shared.references, shared.base_forces, shared.command_limit,
    )  # fmt: skip
    sample_time, step_limit, max_substeps = (
        shared.sample_time, shared.step_limit, shared.max_substeps,
    )  # fmt: skip
    window_start, window_end = shared.window_start, shared.window_end
    lanes = last - first
    samples = references.shape[0]
    constants = runs.constants
    n = runs.initial_states.shape[1]
    order = controller.a.shape[1]
    scheduled = controller.schedule.shape[0] > 1
    ws = np.zeros(WORKSPACE * LANES)
    keys = np.empty(LANES, np.uint64)
    factors = np.empty((CHANNELS, LANES))
    z = np.empty((order, lanes))
    level = np.empty(lanes)
    for lane in range(LANES):
        b = first + (lane if lane < lanes else 0)
        for j in range(FIELDS):
            ws[at(TABLE + j, lane)] = constants[b, j]
        for i in range(n):
            ws[at(X + i, lane)] = runs.initial_states[b, i]
        keys[lane] = runs.noise_keys[b]
        for j in range(CHANNELS):
            factors[j, lane] = runs.noise_factors[b, j]
    for lane in range(lanes):
        for i in range(order):
            z[i, lane] = runs.initial_controllers[first + lane, i]
        level[lane] = runs.load_levels[first + lane]
    spool = constants[first, SPOOL_COLUMN] != 0.0
    on = shared.axis
    signals = np.empty((4, lanes))
    held = np.empty((2, lanes))
    for lane in range(lanes):
        for i in range(4):
            signals[i, lane] = ws[at(X + i, lane)]
        for j in range(2):
            held[j, lane] = runs.initial_commands[first + lane, j] if on else 0.0
    state = axis_state_lanes(shared.ring if on else 1, lanes, signals, held)
    lagged, before, times, history, recorded = (
        state.lagged, state.previous, state.times, state.history, state.recorded,
    )  # fmt: skip
    due, queued, sent, applied, command = (
        state.due, state.queued, state.sent, state.applied, state.command,
    )  # fmt: skip
    sensors, delays, offsets = runs.sensors, runs.command_delays, runs.offsets
    reading = np.empty((4, lanes))
    now, end = np.empty(lanes), np.empty(lanes)
    durations = np.zeros(LANES)  # the padding lanes' stay zero: they take no steps
    durations[:lanes] = sample_time
    jitter = offsets.shape[1] > 1
    law = lane_law(order, lanes)
    schedule_law(controller, np.zeros(lanes), law)
    position = np.empty(lanes)
    w = np.empty((5, lanes))
    u, raw = np.empty((2, lanes)), np.empty((2, lanes))
    z_next = np.empty((order, lanes))
    for lane in range(LANES):
        ws[at(LOW, lane)] = np.inf
        ws[at(HIGH, lane)] = -np.inf
        ws[at(ALIVE, lane)] = 1.0 if lane < lanes else 0.0
    completed = np.full(lanes, samples, np.int64)
    for k in range(samples):
        running = False
        for lane in range(lanes):
            if ws[at(ALIVE, lane)] != 0.0:
                for i in range(n):
                    if not math.isfinite(ws[at(X + i, lane)]):
                        ws[at(ALIVE, lane)] = 0.0
                if ws[at(ALIVE, lane)] != 0.0:
                    running = True
                else:
                    completed[lane] = k
        if not running:
            break
        for lane in range(LANES):
            ws[at(FORCE, lane)] = base_forces[k] * level[lane if lane < lanes else 0]
        _draw_noise(ws, keys, factors, k)
        if on:
            for lane in range(lanes):
                b = first + lane
                now[lane] = k + (offsets[b, k] if jitter else 0.0)
                end[lane] = k + 1 + (offsets[b, k + 1] if jitter else 0.0)
                sense(
                    sensors, b, lagged, before, times, history, recorded, lane, now[lane],
                    ws[at(X, lane)], ws[at(X + 1, lane)], ws[at(X + 2, lane)],
                    ws[at(X + 3, lane)], ws[at(NOISE, lane)], ws[at(NOISE + 1, lane)],
                    ws[at(NOISE + 2, lane)], reading,
                )  # fmt: skip
                controller_input(
                    controller, reading[1, lane], reading[2, lane], reading[3, lane],
                    references[k, 0], references[k, 1], w, lane,
                )  # fmt: skip
            if scheduled:
                schedule_law(controller, reading[0], law)
        else:
            for lane in range(lanes):
                controller_input(
                    controller, ws[at(X + 1, lane)] + ws[at(NOISE, lane)],
                    ws[at(X + 2, lane)] + ws[at(NOISE + 1, lane)],
                    ws[at(X + 3, lane)] + ws[at(NOISE + 2, lane)], references[k, 0],
                    references[k, 1], w, lane,
                )  # fmt: skip
                position[lane] = ws[at(X, lane)]
            if scheduled:
                schedule_law(controller, position, law)
        if scheduled:
            controller_sample(
                law, controller.command_offset, command_limit, z, w, u, raw, z_next, lanes
            )
        else:
            _fixed_sample(controller, command_limit, z, w, u, raw, z_next, lanes)
        if on:  # queue the commands; the valves hold those due now
            for lane in range(lanes):
                b = first + lane
                send(due, queued, sent, lane, now[lane] + delays[b], u[0, lane], u[1, lane])
                stop = segment_end(due, queued, sent, applied, command, lane, now[lane], end[lane])
                held[0, lane], held[1, lane] = command[0, lane], command[1, lane]
                durations[lane] = (stop - now[lane]) * sample_time
                now[lane] = stop
        if window_start <= k < window_end:
            for lane in range(lanes):
                out.window[first + lane, k - window_start] = ws[at(X + 1, lane)]
        for lane in range(lanes):
            ws[at(U, lane)] = held[0, lane] if on else u[0, lane]
            ws[at(U + 1, lane)] = held[1, lane] if on else u[1, lane]
        for lane in range(lanes, LANES):  # padding lanes: the first lane's at the sample's start
            ws[at(U, lane)], ws[at(U + 1, lane)] = ws[at(U, 0)], ws[at(U + 1, 0)]
        for lane in range(lanes):
            ws[at(RAW, lane)], ws[at(RAW + 1, lane)] = raw[0, lane], raw[1, lane]
        _account(ws, k, references[k, 0], references[k, 1], sample_time, spool)
        if not on:
            plant_step_lanes(ws, spool, step_limit, max_substeps, durations)
            continue
        while True:  # the segments between the commands' due times, in every lane at once
            plant_step_lanes(ws, spool, step_limit, max_substeps, durations)
            going = False
            for lane in range(lanes):
                if now[lane] < end[lane]:
                    stop = segment_end(
                        due, queued, sent, applied, command, lane, now[lane], end[lane]
                    )
                    ws[at(U, lane)] = command[0, lane]
                    ws[at(U + 1, lane)] = command[1, lane]
                    durations[lane] = (stop - now[lane]) * sample_time
                    now[lane] = stop
                    going = True
                else:
                    durations[lane] = 0.0
            if not going:
                break
    for lane in range(lanes):
        b = first + lane
        for j in range(3):
            out.sums[b, j] = ws[at(TALLY + j, lane)]
        for j in range(FLOWS):
            out.sums[b, FIRST_FLOW + j] = ws[at(ENERGY + j, lane)]
        if ws[at(ALIVE, lane)] != 0.0:  # the kinetic energy gained over the run
            start = runs.initial_states[b, 1]
            mass = ws[at(TABLE + MASS_COLUMN, lane)]
            out.sums[b, KINETIC] = 0.5 * mass * (ws[at(FINAL, lane)] ** 2 - start**2)
        else:
            out.sums[b, KINETIC] = 0.0
        out.sums[b, LOWEST] = ws[at(LOW, lane)]
        out.sums[b, HIGHEST] = ws[at(HIGH, lane)]
        out.sums[b, len(SUMS) - 1] = completed[lane]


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
    if count and runs.constants.shape[1] != FIELDS:
        raise ValueError("the constants table must have one column per PlantConstants field")
    groups = (count + LANES - 1) // LANES
    for g in numba.prange(groups):
        _run_group(g * LANES, min(count, (g + 1) * LANES), runs, controller, shared, out)
