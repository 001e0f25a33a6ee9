"""The predictive controller's quadratic programme in OSQP: set up once, solved per sample.

``min 1/2 u' H u + q' u  s.t.  l <= u <= h``, with ``H`` fixed and ``q``, ``l``, ``h``
new at each solve, warm-started from the solve before. :class:`BoxProgramme` sets it up
through OSQP's Python interface (:class:`osqp.OSQP`) and solves it through the solver
object that interface wraps: the interface's ``update`` and ``solve`` clamp the bounds,
fetch the dual solution and the certificates and gather every info field into a
namespace at each call, which on programmes this small costs more than the solve
(``benchmarks/bench_predictive.py``); the solver object's calls are the same computation
(the same data reach the same C solver) without them. A 1.x release whose
interface has no such object is solved through the interface's own calls.

OSQP is the ``[mpc]`` extra: ``pip install 'smismo[mpc]'``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.errors import SmismoError

__all__ = ["BoxProgramme", "Solution", "osqp_module"]

_INFINITY = 1e30
"""OSQP's infinity (``OSQP_INFTY``): bounds beyond it are clamped onto it, as its
interface does."""
_SOLVER_CALLS = ("update_data_vec", "solve", "info", "solution")
"""What the solver object of OSQP 1.x's interface offers and :class:`BoxProgramme` calls."""


class Solution(NamedTuple):
    """One solve: OSQP's status code, iterations, own solve time [s] and solution."""

    status: int
    iterations: int
    solve_time: float
    x: NDArray[np.float64]


def osqp_module() -> Any:
    """The ``osqp`` package, or a clear error where the ``[mpc]`` extra is missing."""
    try:
        import osqp
    except ImportError:  # pragma: no cover - osqp is in the [mpc] extra
        raise SmismoError(
            "qp_solver 'osqp' needs OSQP: pip install 'smismo[mpc]' (the default solver, "
            "active-set, needs nothing)"
        ) from None
    return osqp


class BoxProgramme:
    """OSQP set up for ``min 1/2 u' H u + q' u`` within box bounds (see the module notes).

    Parameters
    ----------
    hessian : ndarray, shape (n, n)
        ``H``, symmetric positive definite.
    tolerance : float
        OSQP's absolute and relative tolerances.
    iterations : int
        OSQP's iteration limit.
    """

    def __init__(self, hessian: NDArray[np.float64], tolerance: float, iterations: int) -> None:
        import scipy.sparse as sparse

        osqp = osqp_module()
        size = hessian.shape[0]
        self.solved = int(osqp.SolverStatus.OSQP_SOLVED)
        """The status of a converged solve."""
        self.interrupted = int(osqp.SolverStatus.OSQP_SIGINT)
        """The status of a solve OSQP's own SIGINT handler ended."""
        self.interface = osqp.OSQP()
        bounds = np.full(size, np.inf)
        self.interface.setup(
            sparse.csc_matrix(np.triu(hessian)),
            np.zeros(size),
            sparse.identity(size, format="csc"),
            -bounds,
            bounds,
            verbose=False,
            polishing=False,  # OSQP 1.x prints a line per polished solve
            warm_starting=True,
            eps_abs=tolerance,
            eps_rel=tolerance,
            max_iter=iterations,
        )
        solver = getattr(self.interface, "_solver", None)
        self._direct = solver if all(hasattr(solver, n) for n in _SOLVER_CALLS) else None
        self._low = np.empty(size)
        self._high = np.empty(size)

    @property
    def direct(self) -> bool:
        """Whether solves go to OSQP's solver object rather than its Python interface."""
        return self._direct is not None

    def solve(
        self, gradient: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
    ) -> Solution:
        """Solve with ``q = gradient`` and ``low <= u <= high``, warm-started.

        The solution may be OSQP's own array: use it before the next solve.
        """
        solver = self._direct
        if solver is None:
            self.interface.update(q=gradient, l=low, u=high)
            result = self.interface.solve(raise_error=False)
            info = result.info
            return Solution(int(info.status_val), int(info.iter), float(info.solve_time), result.x)
        np.maximum(low, -_INFINITY, out=self._low)
        np.minimum(high, _INFINITY, out=self._high)
        solver.update_data_vec(q=gradient, l=self._low, u=self._high)
        solver.solve()
        info = solver.info
        return Solution(
            int(info.status_val), int(info.iter), float(info.solve_time), solver.solution.x
        )
