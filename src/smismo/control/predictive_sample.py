"""The predictive controller's sample around its programme, compiled (numba).

A sample of :class:`~smismo.control.mpc.PredictiveController` is, with ``xi`` the
augmented state and ``dr = r - r_0`` the reference deviation (:mod:`smismo.control.mpc`):

- :func:`plan_sample`: the steady state and command of the references, the deviation
  ``xi - xi_s``, the unconstrained LQI command, the free plan ``-H^-1 F (xi - xi_s)`` and
  whether it lies within the limits; where it does not, the programme's linear term and
  bounds for the solver;
- :func:`snap_move`: the solver's first move, set onto a bound it meets (OSQP's), or
  taken as it is (the exact active-set solver's, :mod:`smismo.control.box_qp`);
- :func:`planned_command`: the command of the plan (the free one, the solver's first
  move, or the clipped LQI where the solver failed).

The numpy session (:class:`~smismo.control.mpc.PredictiveSession`) and the simulator's
compiled predictive loop (:mod:`smismo.simulation.predictive`) both call them: the law is
written once.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit

__all__ = [
    "PlanArrays",
    "PlanWork",
    "plan_sample",
    "plan_work",
    "planned_command",
    "snap_move",
]


class PlanArrays(NamedTuple):
    """A predictive controller's matrices as the compiled sample takes them (C order).

    Attributes
    ----------
    estimate : ndarray, shape (3, n_z + 5)
        The state estimate ``estimate @ [z; w]`` (deviation from y_0).
    steady_command : ndarray, shape (2, 2)
        ``u_s`` per unit of ``dr``.
    steady_state : ndarray, shape (5, 2)
        ``xi_s`` per unit of ``dr``.
    gain : ndarray, shape (2, 5)
        The LQI gain on ``xi``.
    free_plan : ndarray, shape (2N, 5)
        ``-H^-1 F``.
    gradient : ndarray, shape (2N, 5)
        ``F``: the programme's linear term per unit of ``xi - xi_s``.
    command_offset : ndarray, shape (2,)
        u_0 [-].
    inverse_hessian : ndarray, shape (2N, 2N)
        ``H^-1`` of the programme (for the active-set solver).
    """

    estimate: NDArray[np.float64]
    steady_command: NDArray[np.float64]
    steady_state: NDArray[np.float64]
    gain: NDArray[np.float64]
    free_plan: NDArray[np.float64]
    gradient: NDArray[np.float64]
    command_offset: NDArray[np.float64]
    inverse_hessian: NDArray[np.float64]


class PlanWork(NamedTuple):
    """What :func:`plan_sample` computes, for :func:`planned_command` and the solver.

    Attributes
    ----------
    steady : ndarray, shape (2,)
        ``u_s`` of the sample's references [-].
    deviation : ndarray, shape (5,)
        ``xi - xi_s``.
    unconstrained : ndarray, shape (2,)
        The LQI's command ``u_0 + u_s - K (xi - xi_s)`` [-].
    raw : ndarray, shape (2,)
        The free plan's command, where it lies within the limits [-].
    plan : ndarray, shape (2N,)
        The free plan's moves.
    gradient, low, high : ndarray, shape (2N,)
        The programme's linear term and the moves' bounds (where the free plan leaves
        them).
    move : ndarray, shape (2,)
        The solver's first move (:func:`snap_move`).
    """

    steady: NDArray[np.float64]
    deviation: NDArray[np.float64]
    unconstrained: NDArray[np.float64]
    raw: NDArray[np.float64]
    plan: NDArray[np.float64]
    gradient: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    move: NDArray[np.float64]


def plan_work(moves: int) -> PlanWork:
    """Uninitialised :class:`PlanWork` for a programme of ``moves`` (2N) variables."""
    return PlanWork(
        np.empty(2), np.empty(5), np.empty(2), np.empty(2), np.empty(moves), np.empty(moves),
        np.empty(moves), np.empty(moves), np.zeros(2),
    )  # fmt: skip


@jit
def plan_sample(
    p: PlanArrays,
    z: NDArray[np.float64],
    w: NDArray[np.float64],
    limit: float,
    work: PlanWork,
) -> bool:
    """The sample's plan into ``work``; True where the free plan lies within ``+-limit``.

    ``z`` (n_z,) is the controller state, ``w`` (5,) its input ``[y - y_0; r - r_0]``.
    Where the free plan leaves the limits (or is not finite), ``work.gradient``,
    ``work.low`` and ``work.high`` receive the programme for the solver.
    """
    order = z.shape[0]
    dr0, dr1 = w[3], w[4]
    xi = np.empty(5)
    for i in range(3):
        value = 0.0
        for j in range(order):
            value += p.estimate[i, j] * z[j]
        for j in range(5):
            value += p.estimate[i, order + j] * w[j]
        xi[i] = value
    xi[3], xi[4] = z[order - 2], z[order - 1]
    for j in range(2):
        work.steady[j] = p.steady_command[j, 0] * dr0 + p.steady_command[j, 1] * dr1
    for i in range(5):
        work.deviation[i] = xi[i] - (p.steady_state[i, 0] * dr0 + p.steady_state[i, 1] * dr1)
    for j in range(2):
        feedback = 0.0
        for i in range(5):
            feedback += p.gain[j, i] * work.deviation[i]
        work.unconstrained[j] = p.command_offset[j] + work.steady[j] - feedback
    moves = p.free_plan.shape[0]
    feasible = True
    for r in range(moves):
        value = 0.0
        for i in range(5):
            value += p.free_plan[r, i] * work.deviation[i]
        work.plan[r] = value
        j = r % 2
        low = -limit - p.command_offset[j] - work.steady[j]
        high = limit - p.command_offset[j] - work.steady[j]
        work.low[r], work.high[r] = low, high
        if not (low <= value <= high):
            feasible = False
    if feasible:
        for j in range(2):
            work.raw[j] = p.command_offset[j] + work.steady[j] + work.plan[j]
    else:
        for r in range(moves):
            value = 0.0
            for i in range(5):
                value += p.gradient[r, i] * work.deviation[i]
            work.gradient[r] = value
    return feasible


@jit
def snap_move(work: PlanWork, solution: NDArray[np.float64], snap: float) -> float:
    """``work.move``: the solver's first move, set onto a bound it meets within ``snap``.

    ``solution`` (2N,) is the solver's plan of moves. Returns how far the move lay beyond
    its bounds before (negative: within them).
    """
    excess = -np.inf
    for j in range(2):
        move, low, high = solution[j], work.low[j], work.high[j]
        excess = max(excess, move - high, low - move)
        if abs(move - high) < snap:
            move = high
        elif abs(move - low) < snap:
            move = low
        work.move[j] = move
    return excess


@jit
def planned_command(p: PlanArrays, work: PlanWork, solved: bool) -> None:
    """``work.raw``: the command of the solver's first move ``work.move``, if ``solved``.

    Else (the solver did not converge) the unconstrained LQI's command, which the sample
    then clips.
    """
    for j in range(2):
        if solved:
            work.raw[j] = p.command_offset[j] + work.steady[j] + work.move[j]
        else:
            work.raw[j] = work.unconstrained[j]
