"""The closed-loop sample and the step rule, compiled once for every kernel (numba).

Both kernels (:mod:`smismo.simulation.kernel` for one run, :mod:`smismo.simulation.batch_kernel`
for many side by side) hold a run's controller quantities as arrays with one column per
run (lane): the single-run kernel has one lane. Per sample they call, in this order,

- :func:`controller_input`: ``w = [y - y_0; r - r_0]`` from the noisy measurement;
- :func:`schedule_law`: the matrices at each lane's measured position (scheduled
  controllers; once at the start for fixed ones);
- :func:`controller_sample`: ``u_raw = u_0 + C z + D w``, ``u = clip(u_raw)``,
  ``z <- A z + B w + E (u - u_raw)`` (:mod:`smismo.control.controller`);
- :func:`substeps`: how many Runge-Kutta steps the plant takes over the sample.

Every loop over lanes is innermost, so that the compiler evaluates several runs in one
vector instruction; a lane's operations are those of a scalar loop in a fixed order, so
its result does not depend on the lanes beside it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._vecmath import larger, smaller
from smismo.control.controller import ControllerArrays

__all__ = [
    "LaneLaw",
    "controller_input",
    "controller_sample",
    "lane_law",
    "schedule_law",
    "schedule_point",
    "step_count",
    "substeps",
]


class LaneLaw(NamedTuple):
    """The controller matrices in use in each lane: shapes (n_z, n_z, L) ... (n_z, 2, L)."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: NDArray[np.float64]
    e: NDArray[np.float64]


@jit
def lane_law(order: int, lanes: int) -> LaneLaw:
    """Uninitialised :class:`LaneLaw` arrays for ``lanes`` runs of an order-``order`` law."""
    return LaneLaw(
        np.empty((order, order, lanes)),
        np.empty((order, 5, lanes)),
        np.empty((2, order, lanes)),
        np.empty((2, 5, lanes)),
        np.empty((order, 2, lanes)),
    )


@jit
def step_count(rate: float, sample_time: float, step_limit: float, max_substeps: int) -> float:
    """:func:`substeps` as a float (straight-line code: a loop over lanes vectorises it)."""
    wanted = np.ceil(sample_time * rate / step_limit)
    wanted = wanted if math.isfinite(rate) else 1.0
    return smaller(larger(wanted, 1.0), float(max_substeps))


@jit
def substeps(rate: float, sample_time: float, step_limit: float, max_substeps: int) -> int:
    """Runge-Kutta steps over one sample: ``ceil(T rate / step_limit)``, 1 to ``max_substeps``.

    ``rate`` [1/s] is the plant's local rate bound at the sample's start
    (:func:`smismo.plant.rate_bound`); a rate that is not finite takes one step (the
    state is checked for finite values at the next sample).
    """
    steps: int = int(step_count(rate, sample_time, step_limit, max_substeps))
    return steps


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
def _blend(
    stack: NDArray[np.float64], j: int, upper: int, t: float, out: NDArray[np.float64], lane: int
) -> None:
    for r in range(out.shape[0]):
        for q in range(out.shape[1]):
            out[r, q, lane] = (1.0 - t) * stack[j, r, q] + t * stack[upper, r, q]


@jit_entry
def schedule_law(
    controller: ControllerArrays, positions: NDArray[np.float64], law: LaneLaw
) -> None:
    """Each lane's controller matrices at its piston position ``positions[l]`` [m]."""
    for lane in range(positions.shape[0]):
        j, upper, t = schedule_point(controller.schedule, positions[lane])
        _blend(controller.a, j, upper, t, law.a, lane)
        _blend(controller.b, j, upper, t, law.b, lane)
        _blend(controller.c, j, upper, t, law.c, lane)
        _blend(controller.d, j, upper, t, law.d, lane)
        _blend(controller.e, j, upper, t, law.e, lane)


@jit
def controller_input(
    controller: ControllerArrays,
    v: float,
    p_p: float,
    p_r: float,
    v_ref: float,
    p_r_ref: float,
    w: NDArray[np.float64],
    lane: int,
) -> None:
    """``w[:, lane] = [y - y_0; r - r_0]`` from the measured ``v, p_p, p_r`` and references."""
    w[0, lane] = v - controller.measurement_offset[0]
    w[1, lane] = p_p - controller.measurement_offset[1]
    w[2, lane] = p_r - controller.measurement_offset[2]
    w[3, lane] = v_ref - controller.reference_offset[0]
    w[4, lane] = p_r_ref - controller.reference_offset[1]


@jit
def controller_sample(
    law: LaneLaw,
    command_offset: NDArray[np.float64],
    limit: float,
    z: NDArray[np.float64],
    w: NDArray[np.float64],
    u: NDArray[np.float64],
    raw: NDArray[np.float64],
    z_next: NDArray[np.float64],
    lanes: int,
) -> None:
    """One closed-loop sample in each of the ``lanes`` lanes; ``z`` (n_z, L) is advanced.

    ``raw`` and ``u`` (2, L) receive ``u_0 + C z + D w`` and its clipping to ``+-limit``;
    ``z_next`` (n_z, L) is scratch space. Inlined into its caller: a caller passing a
    constant ``lanes`` (the single-run kernel, 1) gets the loops over lanes removed.
    """
    order = z.shape[0]
    for j in range(2):
        for lane in range(lanes):
            raw[j, lane] = command_offset[j]
        for i in range(order):
            for lane in range(lanes):
                raw[j, lane] += law.c[j, i, lane] * z[i, lane]
        for i in range(5):
            for lane in range(lanes):
                raw[j, lane] += law.d[j, i, lane] * w[i, lane]
        for lane in range(lanes):
            u[j, lane] = smaller(limit, larger(-limit, raw[j, lane]))
    for i in range(order):
        for lane in range(lanes):
            z_next[i, lane] = 0.0
        for m in range(order):
            for lane in range(lanes):
                z_next[i, lane] += law.a[i, m, lane] * z[m, lane]
        for m in range(5):
            for lane in range(lanes):
                z_next[i, lane] += law.b[i, m, lane] * w[m, lane]
        for j in range(2):
            for lane in range(lanes):
                z_next[i, lane] += law.e[i, j, lane] * (u[j, lane] - raw[j, lane])
    for i in range(order):
        for lane in range(lanes):
            z[i, lane] = z_next[i, lane]
