"""The plant step of a group of scenarios, lane by lane in one workspace (numba).

Each lane keeps its own Runge-Kutta steps, sized by its own local rate; the plant's
functions (:func:`smismo.plant.state_rates`, the one source of the physics) run on the
workspace's rows, which the compiler vectorises.
"""

from __future__ import annotations

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._vecmath import larger
from smismo.plant import (
    clipped_openings,
    rate_bound,
    spool_rates,
    state_rates,
)
from smismo.simulation.batch_layout import (
    ENERGY,
    FORCE,
    LANES,
    PREVIOUS,
    RATE,
    SIXTH,
    STEPS,
    SUM,
    TRIAL,
    H,
    U,
    X,
    at,
    lane_constants,
)
from smismo.simulation.loop import (
    step_count,
)

__all__ = [
    "advance",
    "integrate_flow",
    "lane_rates",
    "plant_step_lanes",
    "trial_row",
    "trial_state",
]


@jit
def advance(ws: NDArray[np.float64], lane: int, i: int, rate: float, stage: int, step: int) -> None:
    """Runge-Kutta stage ``stage`` (1 to 4) of state row ``i`` given its ``rate``.

    Stages 1 to 3 keep the running sum ``k1 + 2 k2 + 2 k3`` and the next trial state
    ``x + w h k``; stage 4 advances ``x`` by ``h / 6 (k1 + 2 k2 + 2 k3 + k4)`` in a lane
    that takes step ``step``. Each choice a selection: the same operations, in the same
    order, as the single-run kernel's step.
    """
    x = ws[at(X + i, lane)]
    total = ws[at(SUM + i, lane)]
    weight = 1.0 if stage == 3 else 0.5
    doubled = 2.0 * rate
    ws[at(SUM + i, lane)] = rate if stage == 1 else total + doubled
    ws[at(TRIAL + i, lane)] = x + weight * ws[at(H, lane)] * rate
    advanced = x + ws[at(SIXTH, lane)] * (total + rate)
    taken = stage == 4 and step < ws[at(STEPS, lane)]
    ws[at(X + i, lane)] = advanced if taken else x


@jit_entry
def lane_rates(ws: NDArray[np.float64], spool: bool, stage: int, step: int) -> None:
    """Runge-Kutta stage ``stage`` of every lane: the rates, then :func:`advance`.

    The rates at the trial state (the state itself at stage 1). One loop over the lanes
    without branches between them (the plant's functions are straight-line code) and with
    the workspace's rows at offsets the compiler knows, which it vectorises.
    """
    first = stage == 1
    if spool:
        for lane in range(LANES):
            c = lane_constants(ws, lane)
            y = trial_state(ws, lane, first)
            s_p, s_pv, s_r, s_rv = (
                trial_row(ws, 4, lane, first), trial_row(ws, 5, lane, first),
                trial_row(ws, 6, lane, first), trial_row(ws, 7, lane, first),
            )  # fmt: skip
            x_vp, x_vr = clipped_openings(s_p, s_r, c)
            r0, r1, r2, r3 = state_rates(y[0], y[1], y[2], y[3], x_vp, x_vr, ws[at(FORCE, lane)], c)
            r4, r5 = spool_rates(
                s_p, s_pv, ws[at(U, lane)], c.piston_spool_frequency, c.piston_spool_damping
            )
            r6, r7 = spool_rates(
                s_r, s_rv, ws[at(U + 1, lane)], c.rod_spool_frequency, c.rod_spool_damping
            )
            advance(ws, lane, 0, r0, stage, step)
            advance(ws, lane, 1, r1, stage, step)
            advance(ws, lane, 2, r2, stage, step)
            advance(ws, lane, 3, r3, stage, step)
            advance(ws, lane, 4, r4, stage, step)
            advance(ws, lane, 5, r5, stage, step)
            advance(ws, lane, 6, r6, stage, step)
            advance(ws, lane, 7, r7, stage, step)
        return
    for lane in range(LANES):
        c = lane_constants(ws, lane)
        y = trial_state(ws, lane, first)
        x_vp, x_vr = clipped_openings(ws[at(U, lane)], ws[at(U + 1, lane)], c)
        r0, r1, r2, r3 = state_rates(y[0], y[1], y[2], y[3], x_vp, x_vr, ws[at(FORCE, lane)], c)
        advance(ws, lane, 0, r0, stage, step)
        advance(ws, lane, 1, r1, stage, step)
        advance(ws, lane, 2, r2, stage, step)
        advance(ws, lane, 3, r3, stage, step)


@jit
def trial_row(ws: NDArray[np.float64], i: int, lane: int, first: bool) -> float:
    """State row ``i`` of the stage's argument: the state at stage 1, else the trial."""
    state: float = ws[at(X + i, lane)]
    trial: float = ws[at(TRIAL + i, lane)]
    return state if first else trial  # both read: a selection, not a branch


@jit
def trial_state(
    ws: NDArray[np.float64], lane: int, first: bool
) -> tuple[float, float, float, float]:
    """``[x_p, v, p_p, p_r]`` of the stage's argument (:func:`trial_row`)."""
    return (
        trial_row(ws, 0, lane, first), trial_row(ws, 1, lane, first), trial_row(ws, 2, lane, first),
        trial_row(ws, 3, lane, first),
    )  # fmt: skip


@jit_entry
def plant_step_lanes(
    ws: NDArray[np.float64], spool: bool, step_limit: float, max_substeps: int,
    durations: NDArray[np.float64],
) -> None:  # fmt: skip
    """Advance every lane over its duration [s]: classical RK4, steps sized per lane.

    Lane ``l`` takes :func:`~smismo.simulation.loop.substeps` steps over ``durations[l]``
    (shape (LANES,)), from its local rate (none where the duration is zero, as in the
    lanes that only pad the group).
    """
    for lane in range(LANES):  # the local rates: one vectorised loop
        c = lane_constants(ws, lane)
        if spool:
            x_vp, x_vr = clipped_openings(ws[at(X + 4, lane)], ws[at(X + 6, lane)], c)
        else:
            x_vp, x_vr = clipped_openings(ws[at(U, lane)], ws[at(U + 1, lane)], c)
        ws[at(RATE, lane)] = rate_bound(
            ws[at(X, lane)], ws[at(X + 1, lane)], ws[at(X + 2, lane)],
            ws[at(X + 3, lane)], x_vp, x_vr, c,
        )  # fmt: skip
    most = 1.0
    for lane in range(LANES):  # the step counts and sizes: vectorised too
        duration = durations[lane]
        count = step_count(ws[at(RATE, lane)], duration, step_limit, max_substeps)
        steps = count if duration > 0.0 else 0.0
        h = duration / count
        h = h if duration > 0.0 else 0.0
        ws[at(STEPS, lane)] = steps
        ws[at(H, lane)] = h
        ws[at(SIXTH, lane)] = h / 6.0
        most = larger(most, steps)
    for step in range(int(most)):
        for stage in range(1, 5):
            lane_rates(ws, spool, stage, step)


@jit
def integrate_flow(
    ws: NDArray[np.float64], j: int, lane: int, flow: float, on: bool, sample_time: float
) -> None:
    """Add the trapezoid of power flow ``j`` [W] over the last sample to its energy [J]."""
    trapezoid = 0.5 * (ws[at(PREVIOUS + j, lane)] + flow) * sample_time
    energy = ws[at(ENERGY + j, lane)] + trapezoid
    ws[at(ENERGY + j, lane)] = energy if on else ws[at(ENERGY + j, lane)]
    ws[at(PREVIOUS + j, lane)] = flow
