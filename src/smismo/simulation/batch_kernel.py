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
from typing import NamedTuple

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba
import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._noise import CHANNELS, sample_noise
from smismo._vecmath import larger, smaller
from smismo.control.controller import COMMAND_LIMIT, ControllerArrays
from smismo.plant import (
    POWER_FLOWS,
    PlantConstants,
    clipped_openings,
    power_flows,
    rate_bound,
    spool_rates,
    state_rates,
)
from smismo.simulation.axis import axis_state_lanes, segment_end, send, sense
from smismo.simulation.loop import (
    controller_input,
    controller_sample,
    lane_law,
    schedule_law,
    step_count,
)

__all__ = ["LANES", "SUMS", "BatchOutputs", "BatchRuns", "BatchShared", "run_batch"]

LANES = 32
"""Scenarios per group: the columns of the group's workspace."""
_STATE_ROWS = 8
"""Rows kept for a state (4, or 8 with spool dynamics)."""
# The group's workspace: one float array, row r of lane l at [r * LANES + l]. Every
# quantity of the plant step lives in it at a row fixed here, so that the compiler sees
# one array with offsets it knows (no aliasing checks between arrays) and vectorises the
# loops over lanes.
_X = 0
"""State rows."""
_SUM = _X + _STATE_ROWS
"""The Runge-Kutta stages' running sum ``k1 + 2 k2 + 2 k3``."""
_TRIAL = _SUM + _STATE_ROWS
"""The trial state of the next stage."""
_U = _TRIAL + _STATE_ROWS
"""The commands the valves hold (2 rows)."""
_FORCE = _U + 2
"""External force [N]."""
_H = _FORCE + 1
"""Step size [s]."""
_SIXTH = _H + 1
"""Step size / 6 [s]."""
_STEPS = _SIXTH + 1
"""Steps this sample (as a float)."""
_NOISE = _STEPS + 1
"""This sample's noise on ``[v, p_p, p_r]`` (3 rows)."""
_RATE = _NOISE + 3
"""The plant's local rate bound [1/s] (step sizing)."""
_ALIVE = _RATE + 1
"""1 while the lane's state is finite, then 0."""
_RAW = _ALIVE + 1
"""The unclipped commands (2 rows)."""
_TALLY = _RAW + 2
"""Running sums: squared velocity error, squared rod pressure error, saturated samples."""
_LOW = _TALLY + 3
"""Lowest chamber pressure so far [Pa]."""
_HIGH = _LOW + 1
"""Highest chamber pressure so far [Pa]."""
_FINAL = _HIGH + 1
"""The velocity at the last sample alive [m/s]."""
_ENERGY = _FINAL + 1
"""The energies integrated from the power flows (12 rows) [J]."""
_PREVIOUS = _ENERGY + 12
"""The power flows at the previous sample (12 rows) [W]."""
_TABLE = _PREVIOUS + 12
"""The plant constants (:func:`smismo.plant.constants_row`, one row per field)."""
_FIELDS = len(PlantConstants._fields)
"""Columns of a constants row (:func:`smismo.plant.constants_row`)."""
_WORKSPACE = _TABLE + _FIELDS
"""Rows of the workspace."""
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


@jit
def _at(row: int, lane: int) -> int:
    """Index of ``row`` of ``lane`` in a group's workspace."""
    return row * LANES + lane


@jit
def _lane_constants(ws: NDArray[np.float64], lane: int) -> PlantConstants:
    """The :class:`PlantConstants` of ``lane`` from the workspace's table rows."""
    _T = _TABLE * LANES + lane
    return PlantConstants(
        ws[_T], ws[_T + 1 * LANES], ws[_T + 2 * LANES], ws[_T + 3 * LANES], ws[_T + 4 * LANES],
        ws[_T + 5 * LANES], ws[_T + 6 * LANES], ws[_T + 7 * LANES], ws[_T + 8 * LANES],
        ws[_T + 9 * LANES], ws[_T + 10 * LANES], ws[_T + 11 * LANES], ws[_T + 12 * LANES],
        ws[_T + 13 * LANES], ws[_T + 14 * LANES], ws[_T + 15 * LANES], ws[_T + 16 * LANES],
        ws[_T + 17 * LANES], ws[_T + 18 * LANES], ws[_T + 19 * LANES], ws[_T + 20 * LANES],
        ws[_T + 21 * LANES], ws[_T + 22 * LANES] != 0.0, ws[_T + 23 * LANES],
        ws[_T + 24 * LANES], ws[_T + 25 * LANES], ws[_T + 26 * LANES], ws[_T + 27 * LANES],
        ws[_T + 28 * LANES], ws[_T + 29 * LANES], ws[_T + 30 * LANES], ws[_T + 31 * LANES],
        ws[_T + 32 * LANES], ws[_T + 33 * LANES], ws[_T + 34 * LANES], ws[_T + 35 * LANES],
        ws[_T + 36 * LANES],
    )  # fmt: skip


@jit
def _advance(
    ws: NDArray[np.float64], lane: int, i: int, rate: float, stage: int, step: int
) -> None:
    """Runge-Kutta stage ``stage`` (1 to 4) of state row ``i`` given its ``rate``.

    Stages 1 to 3 keep the running sum ``k1 + 2 k2 + 2 k3`` and the next trial state
    ``x + w h k``; stage 4 advances ``x`` by ``h / 6 (k1 + 2 k2 + 2 k3 + k4)`` in a lane
    that takes step ``step``. Each choice a selection: the same operations, in the same
    order, as the single-run kernel's step.
    """
    x = ws[_at(_X + i, lane)]
    total = ws[_at(_SUM + i, lane)]
    weight = 1.0 if stage == 3 else 0.5
    doubled = 2.0 * rate
    ws[_at(_SUM + i, lane)] = rate if stage == 1 else total + doubled
    ws[_at(_TRIAL + i, lane)] = x + weight * ws[_at(_H, lane)] * rate
    advanced = x + ws[_at(_SIXTH, lane)] * (total + rate)
    taken = stage == 4 and step < ws[_at(_STEPS, lane)]
    ws[_at(_X + i, lane)] = advanced if taken else x


@jit_entry
def _rates(ws: NDArray[np.float64], spool: bool, stage: int, step: int) -> None:
    """Runge-Kutta stage ``stage`` of every lane: the rates, then :func:`_advance`.

    The rates at the trial state (the state itself at stage 1). One loop over the lanes
    without branches between them (the plant's functions are straight-line code) and with
    the workspace's rows at offsets the compiler knows, which it vectorises.
    """
    first = stage == 1
    if spool:
        for lane in range(LANES):
            c = _lane_constants(ws, lane)
            y = _trial(ws, lane, first)
            s_p, s_pv, s_r, s_rv = (
                _row(ws, 4, lane, first), _row(ws, 5, lane, first), _row(ws, 6, lane, first),
                _row(ws, 7, lane, first),
            )  # fmt: skip
            x_vp, x_vr = clipped_openings(s_p, s_r, c)
            r0, r1, r2, r3 = state_rates(
                y[0], y[1], y[2], y[3], x_vp, x_vr, ws[_at(_FORCE, lane)], c
            )
            r4, r5 = spool_rates(
                s_p, s_pv, ws[_at(_U, lane)], c.piston_spool_frequency, c.piston_spool_damping
            )
            r6, r7 = spool_rates(
                s_r, s_rv, ws[_at(_U + 1, lane)], c.rod_spool_frequency, c.rod_spool_damping
            )
            _advance(ws, lane, 0, r0, stage, step)
            _advance(ws, lane, 1, r1, stage, step)
            _advance(ws, lane, 2, r2, stage, step)
            _advance(ws, lane, 3, r3, stage, step)
            _advance(ws, lane, 4, r4, stage, step)
            _advance(ws, lane, 5, r5, stage, step)
            _advance(ws, lane, 6, r6, stage, step)
            _advance(ws, lane, 7, r7, stage, step)
        return
    for lane in range(LANES):
        c = _lane_constants(ws, lane)
        y = _trial(ws, lane, first)
        x_vp, x_vr = clipped_openings(ws[_at(_U, lane)], ws[_at(_U + 1, lane)], c)
        r0, r1, r2, r3 = state_rates(y[0], y[1], y[2], y[3], x_vp, x_vr, ws[_at(_FORCE, lane)], c)
        _advance(ws, lane, 0, r0, stage, step)
        _advance(ws, lane, 1, r1, stage, step)
        _advance(ws, lane, 2, r2, stage, step)
        _advance(ws, lane, 3, r3, stage, step)


@jit
def _row(ws: NDArray[np.float64], i: int, lane: int, first: bool) -> float:
    """State row ``i`` of the stage's argument: the state at stage 1, else the trial."""
    state: float = ws[_at(_X + i, lane)]
    trial: float = ws[_at(_TRIAL + i, lane)]
    return state if first else trial  # both read: a selection, not a branch


@jit
def _trial(ws: NDArray[np.float64], lane: int, first: bool) -> tuple[float, float, float, float]:
    """``[x_p, v, p_p, p_r]`` of the stage's argument (:func:`_row`)."""
    return (
        _row(ws, 0, lane, first), _row(ws, 1, lane, first), _row(ws, 2, lane, first),
        _row(ws, 3, lane, first),
    )  # fmt: skip


@jit_entry
def _plant_step(
    ws: NDArray[np.float64], spool: bool, step_limit: float, max_substeps: int,
    durations: NDArray[np.float64],
) -> None:  # fmt: skip
    """Advance every lane over its duration [s]: classical RK4, steps sized per lane.

    Lane ``l`` takes :func:`~smismo.simulation.loop.substeps` steps over ``durations[l]``
    (shape (LANES,)), from its local rate (none where the duration is zero, as in the
    lanes that only pad the group).
    """
    for lane in range(LANES):  # the local rates: one vectorised loop
        c = _lane_constants(ws, lane)
        if spool:
            x_vp, x_vr = clipped_openings(ws[_at(_X + 4, lane)], ws[_at(_X + 6, lane)], c)
        else:
            x_vp, x_vr = clipped_openings(ws[_at(_U, lane)], ws[_at(_U + 1, lane)], c)
        ws[_at(_RATE, lane)] = rate_bound(
            ws[_at(_X, lane)], ws[_at(_X + 1, lane)], ws[_at(_X + 2, lane)],
            ws[_at(_X + 3, lane)], x_vp, x_vr, c,
        )  # fmt: skip
    most = 1.0
    for lane in range(LANES):  # the step counts and sizes: vectorised too
        duration = durations[lane]
        count = step_count(ws[_at(_RATE, lane)], duration, step_limit, max_substeps)
        steps = count if duration > 0.0 else 0.0
        h = duration / count
        h = h if duration > 0.0 else 0.0
        ws[_at(_STEPS, lane)] = steps
        ws[_at(_H, lane)] = h
        ws[_at(_SIXTH, lane)] = h / 6.0
        most = larger(most, steps)
    for step in range(int(most)):
        for stage in range(1, 5):
            _rates(ws, spool, stage, step)


class BatchRuns(NamedTuple):
    """The scenarios of a batch, one row each (SI units).

    Attributes
    ----------
    initial_states : ndarray, shape (B, n)
        Plant states at t = 0.
    constants : ndarray, shape (B, 37)
        Plant constants (:func:`smismo.plant.constants_row`).
    initial_controllers : ndarray, shape (B, n_z)
        Controller states at t = 0 (bumpless).
    load_levels : ndarray, shape (B,)
        Factors on the shared load profile [-].
    noise_keys : ndarray of uint64, shape (B,)
        Each scenario's noise key (:func:`smismo._noise.noise_key`): its noise on
        ``[v, p_p, p_r]`` at sample ``k`` is drawn in the kernel,
        ``noise_factors[b, j] sample_noise(key, k)[j]``.
    noise_factors : ndarray, shape (B, 3)
        Each scenario's noise standard deviations (SI units).
    initial_commands : ndarray, shape (B, 2)
        The commands the valves hold at the start [-].
    sensors : ndarray, shape (B, 4, 7)
        Each scenario's :func:`smismo.simulation.axis.sensor_table` (axis effects).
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
    noise_keys: NDArray[np.uint64]
    noise_factors: NDArray[np.float64]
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
        As in :func:`smismo.simulation.kernel.run_closed_loop`.
    window_start, window_end : int
        Samples whose velocity is kept (the measured step).
    axis : bool
        Whether any scenario has axis effects (:mod:`smismo.simulation.axis`): then every
        scenario reads its sensors and runs its command path (an ideal one exactly as
        without).
    ring : int
        Ring length of the axis histories (:func:`smismo.simulation.axis.ring_size`).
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


@jit
def _integrate(
    ws: NDArray[np.float64], j: int, lane: int, flow: float, on: bool, sample_time: float
) -> None:
    """Add the trapezoid of power flow ``j`` [W] over the last sample to its energy [J]."""
    trapezoid = 0.5 * (ws[_at(_PREVIOUS + j, lane)] + flow) * sample_time
    energy = ws[_at(_ENERGY + j, lane)] + trapezoid
    ws[_at(_ENERGY + j, lane)] = energy if on else ws[_at(_ENERGY + j, lane)]
    ws[_at(_PREVIOUS + j, lane)] = flow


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
        c = _lane_constants(ws, lane)
        live = ws[_at(_ALIVE, lane)] != 0.0
        x_p, v = ws[_at(_X, lane)], ws[_at(_X + 1, lane)]
        p_p, p_r = ws[_at(_X + 2, lane)], ws[_at(_X + 3, lane)]
        tally = ws[_at(_TALLY, lane)] + (v - v_ref) ** 2
        ws[_at(_TALLY, lane)] = tally if live else ws[_at(_TALLY, lane)]
        tally = ws[_at(_TALLY + 1, lane)] + (p_r - p_ref) ** 2
        ws[_at(_TALLY + 1, lane)] = tally if live else ws[_at(_TALLY + 1, lane)]
        saturated = (
            abs(ws[_at(_RAW, lane)]) >= COMMAND_LIMIT
            or abs(ws[_at(_RAW + 1, lane)]) >= COMMAND_LIMIT
        )
        tally = ws[_at(_TALLY + 2, lane)] + 1.0
        ws[_at(_TALLY + 2, lane)] = tally if live and saturated else ws[_at(_TALLY + 2, lane)]
        low = smaller(ws[_at(_LOW, lane)], smaller(p_p, p_r))
        ws[_at(_LOW, lane)] = low if live else ws[_at(_LOW, lane)]
        high = larger(ws[_at(_HIGH, lane)], larger(p_p, p_r))
        ws[_at(_HIGH, lane)] = high if live else ws[_at(_HIGH, lane)]
        ws[_at(_FINAL, lane)] = v if live else ws[_at(_FINAL, lane)]
        if spool:  # the openings of the single-run metrics (result.openings)
            x_vp, x_vr = clipped_openings(ws[_at(_X + 4, lane)], ws[_at(_X + 6, lane)], c)
        else:  # the commands the valves hold (clipped, with limits off too)
            x_vp, x_vr = clipped_openings(ws[_at(_U, lane)], ws[_at(_U + 1, lane)], c)
        f = power_flows(x_p, v, p_p, p_r, x_vp, x_vr, ws[_at(_FORCE, lane)], c)
        on = live and k > 0
        # one call per flow: a tuple indexed in a loop compiles to a switch (not vectorised)
        _integrate(ws, 0, lane, f[0], on, sample_time)
        _integrate(ws, 1, lane, f[1], on, sample_time)
        _integrate(ws, 2, lane, f[2], on, sample_time)
        _integrate(ws, 3, lane, f[3], on, sample_time)
        _integrate(ws, 4, lane, f[4], on, sample_time)
        _integrate(ws, 5, lane, f[5], on, sample_time)
        _integrate(ws, 6, lane, f[6], on, sample_time)
        _integrate(ws, 7, lane, f[7], on, sample_time)
        _integrate(ws, 8, lane, f[8], on, sample_time)
        _integrate(ws, 9, lane, f[9], on, sample_time)
        _integrate(ws, 10, lane, f[10], on, sample_time)
        _integrate(ws, 11, lane, f[11], on, sample_time)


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
        ws[_at(_NOISE, lane)] = factors[0, lane] * first
        ws[_at(_NOISE + 1, lane)] = factors[1, lane] * second
        ws[_at(_NOISE + 2, lane)] = factors[2, lane] * third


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
    ws = np.zeros(_WORKSPACE * LANES)
    keys = np.empty(LANES, np.uint64)
    factors = np.empty((CHANNELS, LANES))
    z = np.empty((order, lanes))
    level = np.empty(lanes)
    for lane in range(LANES):
        b = first + (lane if lane < lanes else 0)
        for j in range(_FIELDS):
            ws[_at(_TABLE + j, lane)] = constants[b, j]
        for i in range(n):
            ws[_at(_X + i, lane)] = runs.initial_states[b, i]
        keys[lane] = runs.noise_keys[b]
        for j in range(CHANNELS):
            factors[j, lane] = runs.noise_factors[b, j]
    for lane in range(lanes):
        for i in range(order):
            z[i, lane] = runs.initial_controllers[first + lane, i]
        level[lane] = runs.load_levels[first + lane]
    spool = constants[first, _SPOOL_COLUMN] != 0.0
    on = shared.axis
    signals = np.empty((4, lanes))
    held = np.empty((2, lanes))
    for lane in range(lanes):
        for i in range(4):
            signals[i, lane] = ws[_at(_X + i, lane)]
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
        ws[_at(_LOW, lane)] = np.inf
        ws[_at(_HIGH, lane)] = -np.inf
        ws[_at(_ALIVE, lane)] = 1.0 if lane < lanes else 0.0
    completed = np.full(lanes, samples, np.int64)
    for k in range(samples):
        running = False
        for lane in range(lanes):
            if ws[_at(_ALIVE, lane)] != 0.0:
                for i in range(n):
                    if not math.isfinite(ws[_at(_X + i, lane)]):
                        ws[_at(_ALIVE, lane)] = 0.0
                if ws[_at(_ALIVE, lane)] != 0.0:
                    running = True
                else:
                    completed[lane] = k
        if not running:
            break
        for lane in range(LANES):
            ws[_at(_FORCE, lane)] = base_forces[k] * level[lane if lane < lanes else 0]
        _draw_noise(ws, keys, factors, k)
        if on:
            for lane in range(lanes):
                b = first + lane
                now[lane] = k + (offsets[b, k] if jitter else 0.0)
                end[lane] = k + 1 + (offsets[b, k + 1] if jitter else 0.0)
                sense(
                    sensors, b, lagged, before, times, history, recorded, lane, now[lane],
                    ws[_at(_X, lane)], ws[_at(_X + 1, lane)], ws[_at(_X + 2, lane)],
                    ws[_at(_X + 3, lane)], ws[_at(_NOISE, lane)], ws[_at(_NOISE + 1, lane)],
                    ws[_at(_NOISE + 2, lane)], reading,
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
                    controller, ws[_at(_X + 1, lane)] + ws[_at(_NOISE, lane)],
                    ws[_at(_X + 2, lane)] + ws[_at(_NOISE + 1, lane)],
                    ws[_at(_X + 3, lane)] + ws[_at(_NOISE + 2, lane)], references[k, 0],
                    references[k, 1], w, lane,
                )  # fmt: skip
                position[lane] = ws[_at(_X, lane)]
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
                out.window[first + lane, k - window_start] = ws[_at(_X + 1, lane)]
        for lane in range(lanes):
            ws[_at(_U, lane)] = held[0, lane] if on else u[0, lane]
            ws[_at(_U + 1, lane)] = held[1, lane] if on else u[1, lane]
        for lane in range(lanes, LANES):  # padding lanes: the first lane's at the sample's start
            ws[_at(_U, lane)], ws[_at(_U + 1, lane)] = ws[_at(_U, 0)], ws[_at(_U + 1, 0)]
        for lane in range(lanes):
            ws[_at(_RAW, lane)], ws[_at(_RAW + 1, lane)] = raw[0, lane], raw[1, lane]
        _account(ws, k, references[k, 0], references[k, 1], sample_time, spool)
        if not on:
            _plant_step(ws, spool, step_limit, max_substeps, durations)
            continue
        while True:  # the segments between the commands' due times, in every lane at once
            _plant_step(ws, spool, step_limit, max_substeps, durations)
            going = False
            for lane in range(lanes):
                if now[lane] < end[lane]:
                    stop = segment_end(
                        due, queued, sent, applied, command, lane, now[lane], end[lane]
                    )
                    ws[_at(_U, lane)] = command[0, lane]
                    ws[_at(_U + 1, lane)] = command[1, lane]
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
            out.sums[b, j] = ws[_at(_TALLY + j, lane)]
        for j in range(_FLOWS):
            out.sums[b, _FIRST_FLOW + j] = ws[_at(_ENERGY + j, lane)]
        if ws[_at(_ALIVE, lane)] != 0.0:  # the kinetic energy gained over the run
            start = runs.initial_states[b, 1]
            mass = ws[_at(_TABLE + _MASS_COLUMN, lane)]
            out.sums[b, _KINETIC] = 0.5 * mass * (ws[_at(_FINAL, lane)] ** 2 - start**2)
        else:
            out.sums[b, _KINETIC] = 0.0
        out.sums[b, _LOWEST] = ws[_at(_LOW, lane)]
        out.sums[b, _HIGHEST] = ws[_at(_HIGH, lane)]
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
    if count and runs.constants.shape[1] != _FIELDS:
        raise ValueError("the constants table must have one column per PlantConstants field")
    groups = (count + LANES - 1) // LANES
    for g in numba.prange(groups):
        _run_group(g * LANES, min(count, (g + 1) * LANES), runs, controller, shared, out)
