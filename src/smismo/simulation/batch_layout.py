"""The batch kernel's workspace layout, and its inputs and outputs (SI units).

A group of :data:`LANES` scenarios keeps every quantity of the plant step in one
workspace array, row ``r`` of lane ``l`` at ``r * LANES + l`` (:func:`at`), with the rows at
the offsets fixed here.
"""

from __future__ import annotations

from typing import NamedTuple

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit
from smismo.plant import (
    POWER_FLOWS,
    PlantConstants,
)

__all__ = [
    "ALIVE",
    "ENERGY",
    "FIELDS",
    "FINAL",
    "FIRST_FLOW",
    "FLOWS",
    "FORCE",
    "HIGH",
    "HIGHEST",
    "KINETIC",
    "LANES",
    "LOW",
    "LOWEST",
    "MASS_COLUMN",
    "NOISE",
    "PREVIOUS",
    "RATE",
    "RAW",
    "SIXTH",
    "SPOOL_COLUMN",
    "STATE_ROWS",
    "STEPS",
    "SUM",
    "SUMS",
    "TABLE",
    "TALLY",
    "TRIAL",
    "WORKSPACE",
    "BatchOutputs",
    "BatchRuns",
    "BatchShared",
    "H",
    "U",
    "X",
    "at",
    "lane_constants",
]

LANES = 32
"""Scenarios per group: the columns of the group's workspace."""
STATE_ROWS = 8
"""Rows kept for a state (4, or 8 with spool dynamics)."""
# The group's workspace: one float array, row r of lane l at [r * LANES + l]. Every
# quantity of the plant step lives in it at a row fixed here, so that the compiler sees
# one array with offsets it knows (no aliasing checks between arrays) and vectorises the
# loops over lanes.
X = 0
"""State rows."""
SUM = X + STATE_ROWS
"""The Runge-Kutta stages' running sum ``k1 + 2 k2 + 2 k3``."""
TRIAL = SUM + STATE_ROWS
"""The trial state of the next stage."""
U = TRIAL + STATE_ROWS
"""The commands the valves hold (2 rows)."""
FORCE = U + 2
"""External force [N]."""
H = FORCE + 1
"""Step size [s]."""
SIXTH = H + 1
"""Step size / 6 [s]."""
STEPS = SIXTH + 1
"""Steps this sample (as a float)."""
NOISE = STEPS + 1
"""This sample's noise on ``[v, p_p, p_r]`` (3 rows)."""
RATE = NOISE + 3
"""The plant's local rate bound [1/s] (step sizing)."""
ALIVE = RATE + 1
"""1 while the lane's state is finite, then 0."""
RAW = ALIVE + 1
"""The unclipped commands (2 rows)."""
TALLY = RAW + 2
"""Running sums: squared velocity error, squared rod pressure error, saturated samples."""
LOW = TALLY + 3
"""Lowest chamber pressure so far [Pa]."""
HIGH = LOW + 1
"""Highest chamber pressure so far [Pa]."""
FINAL = HIGH + 1
"""The velocity at the last sample alive [m/s]."""
ENERGY = FINAL + 1
"""The energies integrated from the power flows (12 rows) [J]."""
PREVIOUS = ENERGY + 12
"""The power flows at the previous sample (12 rows) [W]."""
TABLE = PREVIOUS + 12
"""The plant constants (:func:`smismo.plant.constants_row`, one row per field)."""
FIELDS = len(PlantConstants._fields)
"""Columns of a constants row (:func:`smismo.plant.constants_row`)."""
WORKSPACE = TABLE + FIELDS
"""Rows of the workspace."""
SPOOL_COLUMN = PlantConstants._fields.index("spool_dynamics")
"""Column of the spool-dynamics flag in :func:`smismo.plant.constants_row`."""
MASS_COLUMN = PlantConstants._fields.index("mass")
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
KINETIC = SUMS.index("kinetic_energy")
LOWEST = SUMS.index("lowest_pressure")
HIGHEST = SUMS.index("highest_pressure")
FLOWS = len(POWER_FLOWS)
FIRST_FLOW = SUMS.index(POWER_FLOWS[0])


@jit
def at(row: int, lane: int) -> int:
    """Index of ``row`` of ``lane`` in a group's workspace."""
    return row * LANES + lane


@jit
def lane_constants(ws: NDArray[np.float64], lane: int) -> PlantConstants:
    """The :class:`PlantConstants` of ``lane`` from the workspace's table rows."""
    _T = TABLE * LANES + lane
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
