"""The bumpless start: the controller state that holds a command at a steady state.

At a steady state the controller state is a fixed point, ``z = A z + B w``, and the law
commands what holds the plant there, ``C z + D w = u - u_0``. The two command equations
are what makes the start bumpless, so they are met exactly; the ``n_z`` fixed-point
equations in the least-squares sense (a controller without exact integrators, such as the
H-infinity one, cannot hold every command at a fixed point: its state then drifts from
the start as slowly as the equations allow). This is a least-squares problem with
equality constraints, solved by direct elimination (Bjorck, *Numerical Methods for Least
Squares Problems*, 5.1.2):

1. Gaussian elimination with complete pivoting on the two command rows, each column
   measured against its largest entry in the whole system, picks two pivot states;
2. the command equations give those two as affine functions of the others;
3. substituted into the fixed-point equations (each row weighted by how much its state
   moves the command, :func:`start_weights`), they leave an unconstrained least-squares
   problem in the ``n_z - 2`` other states, solved with its columns scaled to unit norm.

The generated C (:mod:`smismo.export.c_code`) takes the same steps with the same pivots,
solving the last by Gram-Schmidt; the two agree to rounding. With fewer than two states
the equations are solved together in the least-squares sense.

Examples
--------
>>> import numpy as np
>>> states, targets = np.zeros((2, 2)), np.zeros(2)   # two integrators: any z is fixed
>>> constraints, values = np.array([[2.0, 0.0], [1.0, 4.0]]), np.array([2.0, 9.0])
>>> hold_state(states, targets, constraints, values).tolist()
[1.0, 2.0]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["column_scales", "hold_state", "pivots", "start_weights"]


def start_weights(
    laws: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
) -> NDArray[np.float64]:
    """Weights of the fixed-point equations: how much each state moves the command.

    A residual of row ``i`` of ``(I - A) z = B w`` is how far state ``i`` moves in one
    sample; it moves the command by ``C[:, i]`` times that. Each row is weighted by the
    norm of its state's column of ``C`` (largest over the grid's ``(I - A, C)`` pairs
    ``laws``), rounded to a power of two (which scales exactly); the row of a state that
    does not reach the command directly is brought to about unit norm instead.
    So the start keeps the fast states, whose motion the command would show at once, at
    their fixed point, and lets a slow one (an almost-integrator) take up what cannot be
    met.
    """
    command = np.max([np.linalg.norm(c, axis=0) for _, c in laws], axis=0)
    rows = np.max([np.linalg.norm(fixed, axis=1) for fixed, _ in laws], axis=0)
    inverse_rows = 1.0 / np.where(rows > 0.0, rows, 1.0)
    size = np.where(command > 0.0, command, inverse_rows)
    return np.exp2(np.round(np.log2(size)))


def column_scales(
    states: NDArray[np.float64], constraints: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each column's largest magnitude over the weighted system (1 for a zero column)."""
    largest = np.max(np.abs(np.vstack([states, constraints])), axis=0)
    return np.where(largest > 0.0, largest, 1.0)


def pivots(
    constraints: NDArray[np.float64], scales: NDArray[np.float64]
) -> tuple[int, int, int, float, NDArray[np.float64]] | None:
    """Complete pivoting on the two constraint rows.

    Returns ``(i1, j1, j2, factor, reduced)``: the first pivot's row and column, the
    second pivot's column, the multiplier ``K[1 - i1, j1] / K[i1, j1]`` and the other
    row after elimination; None if the rows are dependent. Ties go to the first entry in
    row-major order (as the C's loops take them).
    """
    scaled = np.abs(constraints / scales)
    first = int(np.argmax(scaled))
    i1, j1 = divmod(first, constraints.shape[1])
    if not scaled[i1, j1] > 0.0:
        return None
    other = 1 - i1
    factor = float(constraints[other, j1] / constraints[i1, j1])
    reduced = constraints[other] - factor * constraints[i1]
    candidates = np.abs(reduced / scales)
    candidates[j1] = -1.0
    j2 = int(np.argmax(candidates))
    if not candidates[j2] > 0.0:
        return None
    return i1, j1, j2, factor, reduced


def hold_state(
    states: NDArray[np.float64],
    targets: NDArray[np.float64],
    constraints: NDArray[np.float64],
    values: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``z`` with ``constraints @ z = values`` exactly and ``states @ z ~ targets``.

    Parameters
    ----------
    states : ndarray, shape (n, n)
        The weighted fixed-point equations' matrix ``W (I - A)``.
    targets : ndarray, shape (n,)
        Their right-hand side ``W B w``.
    constraints : ndarray, shape (2, n)
        ``C``.
    values : ndarray, shape (2,)
        ``u - u_0 - D w``.

    Returns
    -------
    ndarray, shape (n,)
    """
    order = states.shape[1]
    chosen = None if order < 2 else pivots(constraints, column_scales(states, constraints))
    if chosen is None:
        return _least_squares(np.vstack([states, constraints]), np.concatenate([targets, values]))
    i1, j1, j2, factor, reduced = chosen
    other = 1 - i1
    free = [j for j in range(order) if j not in (j1, j2)]
    # z_j2 = a2 + A2 z_free from the reduced row, then z_j1 = a1 + A1 z_free from row i1.
    value2 = values[other] - factor * values[i1]
    a2 = value2 / reduced[j2]
    slope2 = -reduced[free] / reduced[j2]
    a1 = (values[i1] - constraints[i1, j2] * a2) / constraints[i1, j1]
    slope1 = (-constraints[i1, free] - constraints[i1, j2] * slope2) / constraints[i1, j1]
    z = np.zeros(order)
    if free:
        matrix = states[:, free] + np.outer(states[:, j1], slope1) + np.outer(states[:, j2], slope2)
        rhs = targets - states[:, j1] * a1 - states[:, j2] * a2
        z[free] = _least_squares(matrix, rhs)
    z[j1] = a1 + slope1 @ z[free]
    z[j2] = a2 + slope2 @ z[free]
    return z


def _least_squares(matrix: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """``lstsq`` with the columns scaled to unit norm (units must not decide the rank)."""
    norms = np.linalg.norm(matrix, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    solution, *_ = np.linalg.lstsq(matrix / scale, rhs, rcond=None)
    return np.asarray(solution / scale)
