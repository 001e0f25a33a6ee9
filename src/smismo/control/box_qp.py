"""An exact solver of the predictive controller's box-constrained programme, compiled.

``min 1/2 u' H u + g' u  s.t.  low <= u <= high``, with ``H`` fixed at design (and with it
``M = H^-1``), and ``g``, ``low``, ``high`` new at every sample. :func:`solve_box` is
Goldfarb and Idnani's dual active-set method, written for a box: it starts from the
unconstrained optimum ``-M g`` (which the sample has computed already, as the free plan),
adds the most violated bound, and, where a bound already held would need a negative
multiplier on the way, drops that bound first (a partial step). Every step keeps the
multipliers of the bounds held non-negative and raises the dual objective, so the method
ends, in exact arithmetic, at the exact optimum in finitely many steps.

The working set of the last sample starts the next one (its multipliers recomputed and
any negative ones dropped): from one sample to the next the set changes in few bounds, if
any, and the solve takes that many steps. The Cholesky factor of the working set's
``S = C' M C`` (``C`` the held bounds' normals) grows by a row at each added bound and
loses one, by Givens rotations, at each dropped bound; it is kept with the set from one
solve to the next. At the end the solution is
recomputed from the final set, the bounds held are set exactly, and the free moves are
clipped into the box (they lie within :data:`TOLERANCE` of it).

Each step costs ``O(n m + m^2)`` for ``n`` variables and ``m`` bounds held, and a solve
takes at most ``cap`` steps, the warm start's drops included: a solve that reaches the cap,
whose unconstrained optimum is not finite, or whose step is not, returns False, and the
caller falls back to the clipped unconstrained law.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry

__all__ = ["TOLERANCE", "BoxWork", "box_work", "clear_box", "solve_box"]

TOLERANCE = 1e-12
"""A move beyond a bound by more than this [-] is a violated bound (moves are of order 1)."""


class BoxWork(NamedTuple):
    """The solver's working set and buffers: one per run, kept between its samples.

    Attributes
    ----------
    active : ndarray of int64, shape (n,)
        The working set's variables, in the order of the factor (the first ``size[0]``).
    side : ndarray of int64, shape (n,)
        Per variable: +1 held at its lower bound, -1 at its upper bound, 0 free.
    size : ndarray of int64, shape (1,)
        The number of bounds in the working set.
    multipliers : ndarray, shape (n,)
        The held bounds' multipliers (non-negative), in the order of ``active``.
    factor : ndarray, shape (n, n)
        Lower Cholesky factor of the working set's ``S``.
    scratch : ndarray, shape (3, n)
        A step's working vectors (the factor's new row, the dual and primal directions).
    solution : ndarray, shape (n,)
        The last solve's moves.
    """

    active: NDArray[np.int64]
    side: NDArray[np.int64]
    size: NDArray[np.int64]
    multipliers: NDArray[np.float64]
    factor: NDArray[np.float64]
    scratch: NDArray[np.float64]
    solution: NDArray[np.float64]


def box_work(size: int) -> BoxWork:
    """An empty working set for a programme of ``size`` variables."""
    return BoxWork(
        np.zeros(size, np.int64), np.zeros(size, np.int64), np.zeros(1, np.int64),
        np.zeros(size), np.zeros((size, size)), np.zeros((3, size)), np.zeros(size),
    )  # fmt: skip


@jit
def clear_box(work: BoxWork) -> None:
    """Empty the working set (the unconstrained optimum was the solution)."""
    for i in range(work.side.shape[0]):
        work.side[i] = 0
    work.size[0] = 0


@jit
def _forward(work: BoxWork, held: int, vector: NDArray[np.float64]) -> None:
    """``vector = L^-1 vector`` over its first ``held`` entries."""
    factor = work.factor
    for r in range(held):
        value = vector[r]
        for k in range(r):
            value -= factor[r, k] * vector[k]
        vector[r] = value / factor[r, r]


@jit
def _backward(
    work: BoxWork, held: int, vector: NDArray[np.float64], out: NDArray[np.float64]
) -> None:
    """``out = L'^-1 vector`` over the first ``held`` entries."""
    factor = work.factor
    for r in range(held - 1, -1, -1):
        value = vector[r]
        for k in range(r + 1, held):
            value -= factor[k, r] * out[k]
        out[r] = value / factor[r, r]


@jit
def _bound(low: NDArray[np.float64], high: NDArray[np.float64], i: int, side: int) -> float:
    """The right-hand side ``b`` of the bound ``side * u_i >= b``."""
    return float(low[i]) if side > 0 else -float(high[i])


@jit
def _settle(
    inverse: NDArray[np.float64],
    free: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    work: BoxWork,
    held: int,
) -> None:
    """The multipliers and the solution of the first ``held`` bounds held as equalities.

    ``S lambda = b - C' u_free`` and ``u = u_free + M C lambda``; ``work.factor`` must be
    that of these bounds.
    """
    active, side, rhs, x = work.active, work.side, work.scratch[0], work.solution
    for k in range(held):
        i = active[k]
        rhs[k] = _bound(low, high, i, side[i]) - side[i] * free[i]
    _forward(work, held, rhs)
    _backward(work, held, rhs, work.multipliers)
    for i in range(x.shape[0]):
        value = free[i]
        for k in range(held):
            j = active[k]
            value += work.multipliers[k] * side[j] * inverse[i, j]
        x[i] = value


@jit
def _remove(work: BoxWork, held: int, k: int) -> None:
    """Drop the working set's ``k``-th bound, its multiplier and its row of the factor.

    The factor's rows below ``k`` move up one, and Givens rotations of their columns take
    out the entries this leaves above the diagonal: the factor of the smaller set in
    ``O(held (held - k))``, with a positive diagonal.
    """
    active, factor = work.active, work.factor
    work.side[active[k]] = 0
    for r in range(k, held - 1):
        active[r] = active[r + 1]
        work.multipliers[r] = work.multipliers[r + 1]
        for c in range(r + 2):
            factor[r, c] = factor[r + 1, c]
    for j in range(k, held - 1):
        a, b = factor[j, j], factor[j, j + 1]
        radius = math.sqrt(a * a + b * b)  # as C computes it (hypot's rounding varies)
        cosine, sine = a / radius, b / radius
        for r in range(j, held - 1):
            first, second = factor[r, j], factor[r, j + 1]
            factor[r, j] = cosine * first + sine * second
            factor[r, j + 1] = cosine * second - sine * first
        factor[j, j + 1] = 0.0


@jit
def _warm_start(
    inverse: NDArray[np.float64],
    free: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    work: BoxWork,
) -> tuple[int, int]:
    """Keep the last working set's bounds whose multipliers stay non-negative.

    The factor is that of the last set (every solve leaves it so). Returns
    ``(held, steps)``: the bounds kept and the drops it took.
    """
    held, steps = work.size[0], 0
    while True:
        _settle(inverse, free, low, high, work, held)
        worst, where = 0.0, -1
        for k in range(held):
            if work.multipliers[k] < worst:
                worst, where = work.multipliers[k], k
        if where < 0:
            return held, steps
        _remove(work, held, where)
        held -= 1
        steps += 1


@jit
def _violated(
    low: NDArray[np.float64], high: NDArray[np.float64], work: BoxWork
) -> tuple[int, int]:
    """The free variable whose bound is violated most, and the bound's side (-1 if none)."""
    x, side = work.solution, work.side
    worst, chosen, chosen_side = TOLERANCE, -1, 0
    for i in range(x.shape[0]):
        if side[i] == 0:
            if low[i] - x[i] > worst:
                worst, chosen, chosen_side = low[i] - x[i], i, 1
            elif x[i] - high[i] > worst:
                worst, chosen, chosen_side = x[i] - high[i], i, -1
    return chosen, chosen_side


@jit_entry
def solve_box(
    inverse: NDArray[np.float64],
    free: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    work: BoxWork,
    cap: int,
) -> tuple[bool, int]:
    """Solve the box programme into ``work.solution``: ``(solved, steps)``.

    Parameters
    ----------
    inverse : ndarray, shape (n, n)
        ``M = H^-1``.
    free : ndarray, shape (n,)
        The unconstrained optimum ``-M g``.
    low, high : ndarray, shape (n,)
        The bounds, ``low < high``.
    work : BoxWork
        The working set of the last solve (the warm start), replaced by this one's.
    cap : int
        Most steps (drops and additions).

    Returns
    -------
    tuple of (bool, int)
        Whether the optimum was reached within ``cap`` steps, and the steps taken. If not,
        ``work.solution`` is not a solution and the working set is emptied.
    """
    n = free.shape[0]
    for i in range(n):
        if not math.isfinite(free[i]):
            clear_box(work)
            return False, 0
    side, active, multipliers, factor = work.side, work.active, work.multipliers, work.factor
    row, dual, primal = work.scratch[0], work.scratch[1], work.scratch[2]
    x = work.solution
    held, steps = _warm_start(inverse, free, low, high, work)
    while True:
        chosen, chosen_side = _violated(low, high, work)
        if chosen < 0:
            break
        added = 0.0  # the chosen bound's multiplier so far
        while True:
            if steps >= cap:
                clear_box(work)
                return False, steps
            steps += 1
            # dual direction u = S^-1 C' M c_p (row keeps L^-1 C' M c_p, the factor's new row)
            for k in range(held):
                j = active[k]
                row[k] = side[j] * chosen_side * inverse[j, chosen]
            _forward(work, held, row)
            _backward(work, held, row, dual)
            # primal direction z = M c_p - M C u
            for i in range(n):
                value = chosen_side * inverse[i, chosen]
                for k in range(held):
                    j = active[k]
                    value -= side[j] * dual[k] * inverse[i, j]
                primal[i] = value
            curvature = chosen_side * primal[chosen]
            gap = _bound(low, high, chosen, chosen_side) - chosen_side * x[chosen]
            full = gap / curvature if curvature > 0.0 else np.inf
            partial, dropped = np.inf, -1
            for k in range(held):
                # a multiplier round-off left below zero is zero: no step backwards
                if dual[k] > 0.0 and max(multipliers[k], 0.0) / dual[k] < partial:
                    partial, dropped = max(multipliers[k], 0.0) / dual[k], k
            step = min(full, partial)
            if not math.isfinite(step):
                clear_box(work)
                return False, steps
            for i in range(n):
                x[i] += step * primal[i]
            for k in range(held):
                multipliers[k] -= step * dual[k]
            added += step
            if full <= partial:  # the chosen bound is met: held from now on
                square = 0.0
                for k in range(held):
                    factor[held, k] = row[k]
                    square += row[k] * row[k]
                pivot = inverse[chosen, chosen] - square
                factor[held, held] = math.sqrt(pivot if pivot > 0.0 else curvature)
                active[held], multipliers[held] = chosen, added
                side[chosen] = chosen_side
                held += 1
                break
            _remove(work, held, dropped)  # its multiplier reached zero first
            held -= 1
    work.size[0] = held
    _settle(inverse, free, low, high, work, held)  # the solution of the final set
    for k in range(held):
        i = active[k]
        x[i] = low[i] if side[i] > 0 else high[i]
    for i in range(n):
        x[i] = min(max(x[i], low[i]), high[i])
    return True, steps
