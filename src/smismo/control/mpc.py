"""Model predictive control with the valve limits as constraints (beyond the thesis).

The predictive controller is the thesis' discrete LQI made aware of the valve limits: at
every sample it minimises the LQI's own cost over a horizon of ``N`` samples, with the
LQI's Riccati solution ``P`` as terminal cost,

    min  sum_{j<N} (xi_j' Q xi_j + du_j' R du_j) + xi_N' P xi_N
    s.t. xi_{j+1} = Phi xi_j + Gamma du_j,   -1 <= u_0 + u_s + du_j <= 1,

on the augmented state ``xi = [x; x_i]`` (states and tracking-error integrators) as a
deviation from the steady state ``(xi_s, u_s)`` that the LQI settles in for the current
references. Without active limits the solution is the LQI law exactly (the terminal cost
makes the finite horizon infinite); with them, it plans the two openings together within
the limits instead of clipping each. The quadratic programme (``2 N`` variables, box
constraints) is solved at the samples where the free optimum (the LQI's plan,
``-H^-1 F xi``) leaves the limits; otherwise that plan is the exact solution and no solver
is needed. The solver (``qp_solver``) is by default smismo's exact dual active-set method
(:mod:`smismo.control.box_qp`), compiled into the loop and warm-started from the last
sample's working set; OSQP, warm-started from the previous solve, is the alternative.
Should the solver not reach the optimum (the active-set method within its step cap, OSQP
within its tolerance), the sample falls back to the clipped LQI command.

An MPC is not a linear realisation: it is another final kind of
:class:`~smismo.control.controller.Controller`. Its sample around the programme is
compiled (:mod:`smismo.control.predictive_sample`); the simulator runs it in a compiled loop, which
solves the programme itself or calls OSQP where the limits bind
(:mod:`smismo.simulation.predictive`), and records each step's time. Its ``a`` ... ``e``
are those of the LQI: its unconstrained equivalent, which gives the state update, the
bumpless start and the small-signal margins.

OSQP is the ``[mpc]`` extra: ``pip install 'smismo[mpc]'``; the default solver needs
nothing beyond the core install.

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> from smismo.control import design_model
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> controller = predictive_controller(design_model(op), horizon=10)
>>> session = controller.session()
>>> sample = session.step(controller.initial_state(), controller.measurement_offset,
...                       controller.reference_offset)
>>> bool(abs(sample.command - controller.command_offset).max() < 1e-6)
True
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Literal, final

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo._jit import bound_entry
from smismo._signals import interrupts_held
from smismo.control.box_qp import BoxWork, box_work, clear_box, solve_box
from smismo.control.controller import (
    COMMAND_LIMIT,
    DEFAULT_TRACKING_TIME,
    Controller,
    ControllerSession,
    Sample,
)
from smismo.control.model import DesignModel
from smismo.control.predictive_sample import (
    PlanArrays,
    PlanWork,
    plan_sample,
    plan_work,
    planned_command,
    snap_move,
)
from smismo.control.presets import LQI_WEIGHTS, thesis_lqg_i, thesis_lqi
from smismo.control.programme import BoxProgramme, osqp_module
from smismo.control.realisation import realise
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, RICCATI_SOLVER, augmented_model
from smismo.errors import ParameterError

__all__ = [
    "DEFAULT_HORIZON",
    "QP_SOLVERS",
    "SNAP",
    "PredictiveController",
    "PredictiveSession",
    "QpSolver",
    "check_solver",
    "predictive_controller",
]

DEFAULT_HORIZON = 20
"""Prediction horizon [samples]: 20 ms at 1 kHz, several times the valve-limited
transients of the thesis' scenarios; the terminal cost covers the rest."""
_TOLERANCE = 1e-7
"""OSQP's absolute and relative tolerances (on commands of order 1)."""
SNAP = 1e-5
"""A planned command this close to a limit [-] is set onto it (OSQP meets a bound to
within its tolerance, from either side)."""
_MAX_ITERATIONS = 4000
"""OSQP's iteration limit."""
STEPS_PER_MOVE = 4
"""The active-set solver's step cap per variable of the programme: ``4 * 2N`` steps."""

QpSolver = Literal["active-set", "osqp"]
QP_SOLVERS: tuple[QpSolver, ...] = ("active-set", "osqp")
"""The programme's solvers: smismo's exact dual active-set method (the default), OSQP."""


@final
@dataclass(frozen=True, slots=True)
class PredictiveController(Controller):
    """The LQI with the valve limits as constraints (see the module notes).

    The fields of :class:`~smismo.control.controller.Controller` are those of the
    unconstrained LQI (or LQG-I), and:

    Attributes
    ----------
    horizon : int
        ``N`` [samples].
    hessian : ndarray, shape (2N, 2N)
        Of the condensed programme in the input moves.
    gradient : ndarray, shape (2N, 5)
        The programme's linear term per unit of ``xi - xi_s``.
    free_plan : ndarray, shape (2N, 5)
        ``-H^-1 F``: the unconstrained plan per unit of ``xi - xi_s``.
    steady_state : ndarray, shape (5, 2)
        ``xi_s`` per unit of reference deviation ``r - r_0``.
    steady_command : ndarray, shape (2, 2)
        ``u_s`` per unit of reference deviation.
    lqi_gain : ndarray, shape (2, 5)
        The LQI gain on ``xi`` (the unconstrained law, and the fallback).
    inverse_hessian : ndarray, shape (2N, 2N)
        ``H^-1``, for the active-set solver.
    qp_solver : {"active-set", "osqp"}
        The programme's solver (module notes).
    step_cap : int
        The active-set solver's most steps per solve.
    """

    horizon: int = 0
    hessian: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    gradient: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 5)))
    free_plan: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 5)))
    steady_state: NDArray[np.float64] = field(default_factory=lambda: np.zeros((5, 2)))
    steady_command: NDArray[np.float64] = field(default_factory=lambda: np.zeros((2, 2)))
    lqi_gain: NDArray[np.float64] = field(default_factory=lambda: np.zeros((2, 5)))
    inverse_hessian: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    qp_solver: QpSolver = "active-set"
    step_cap: int = 0

    def __post_init__(self) -> None:
        """Check what the compiled loop relies on (it indexes without bounds checks)."""
        moves = self.hessian.shape[0]
        if self.inverse_hessian.shape != (moves, moves):
            raise ParameterError(
                f"inverse_hessian has shape {self.inverse_hessian.shape}: allowed "
                f"{(moves, moves)}, that of the hessian"
            )
        if self.qp_solver not in QP_SOLVERS:
            raise ParameterError(f"qp_solver {self.qp_solver!r}: allowed {', '.join(QP_SOLVERS)}")
        if moves and not (isinstance(self.step_cap, int) and self.step_cap >= 1):
            raise ParameterError(f"step_cap = {self.step_cap!r} is out of range: allowed 1 or more")

    def plan_arrays(self) -> PlanArrays:
        """The matrices of the compiled sample (:mod:`smismo.control.predictive_sample`)."""
        return PlanArrays(
            *(np.ascontiguousarray(m, dtype=np.float64) for m in (
                self.estimate, self.steady_command, self.steady_state, self.lqi_gain,
                self.free_plan, self.gradient, self.command_offset, self.inverse_hessian,
            ))
        )  # fmt: skip

    def with_solver(self, qp_solver: QpSolver) -> PredictiveController:
        """The same controller with its programme solved by ``qp_solver``.

        Raises
        ------
        ParameterError
            If ``qp_solver`` is not one of :data:`QP_SOLVERS`.
        SmismoError
            If it is ``"osqp"`` and OSQP is not installed.
        """
        check_solver(qp_solver)
        return dataclasses.replace(self, qp_solver=qp_solver)

    def session(self, limit: float = COMMAND_LIMIT) -> PredictiveSession:
        """A fresh solver for one run.

        Its warm starts make a run's steps depend on the ones before, so every run
        starts its own (and the same run gives the same result in any order).
        """
        return PredictiveSession(self, limit)


class PredictiveSession(ControllerSession):
    """The solver of one run: call :meth:`step` once per sample, in order.

    Attributes
    ----------
    step_times : list of float
        Wall time of each :meth:`step` [s] (programme update, solve, integrator update);
        the simulator's compiled loop (:mod:`smismo.simulation.predictive`) does not call
        :meth:`step` and records its own times.
    solve_times : list of float
        The solver's time [s] at each step that needed it, where the free optimum of the
        programme (the LQI plan) would leave the limits: OSQP's own solve time, or the
        wall time of the active-set solver's compiled call (which the compiled loop makes
        within its sample, and does not list here).
    iterations : list of int
        The solver's iterations at those steps (the active-set solver's steps).
    fallbacks : int
        Steps at which the solver did not reach the optimum and the clipped LQI command
        was used.
    excess : float
        Largest amount by which a plan exceeded the limits [-] (negative: never reached
        them), before it was set onto them.
    """

    def __init__(self, controller: PredictiveController, limit: float) -> None:
        super().__init__(controller, limit)
        self._predictive = controller
        moves = controller.hessian.shape[0]
        self._arrays = controller.plan_arrays()
        self._work = plan_work(moves)
        self._box = box_work(moves)
        self._programme: BoxProgramme | None = None
        if controller.qp_solver == "osqp":
            self._programme = BoxProgramme(controller.hessian, _TOLERANCE, _MAX_ITERATIONS)
        # the compiled functions loaded (or compiled) now, not within a timed step
        plan_sample(self._arrays, np.zeros(controller.order), np.zeros(5), 1.0, self._work)
        planned_command(self._arrays, self._work, False)
        # without numba's dispatch at every solve (smismo._jit.bound_entry)
        self._snap = bound_entry(snap_move, self._work, np.zeros(moves), SNAP)
        self._clear = bound_entry(clear_box, self._box)
        self._clear(self._box)
        work = self._work
        self._solve_box = bound_entry(
            solve_box, self._arrays.inverse_hessian, work.plan, work.low, work.high, self._box,
            controller.step_cap,
        )  # fmt: skip
        self.step_times: list[float] = []
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self.fallbacks = 0
        self.excess = -np.inf

    def programmes(self) -> tuple[int, int]:
        """``(solves, fallbacks)`` so far (:meth:`ControllerSession.programmes`)."""
        return len(self.iterations), self.fallbacks

    @property
    def predictive(self) -> PredictiveController:
        """The predictive controller this session runs (:attr:`controller`)."""
        return self._predictive

    @property
    def plan(self) -> PlanArrays:
        """The controller's matrices as the compiled sample takes them."""
        return self._arrays

    @property
    def work(self) -> PlanWork:
        """The present sample's plan (``predictive_sample.plan_sample`` fills it)."""
        return self._work

    @property
    def box(self) -> BoxWork:
        """The active-set solver's working set, kept from sample to sample."""
        return self._box

    def solve(self, *, held: bool = False) -> bool:
        """Solve the programme of :attr:`work`; whether the solver reached the optimum.

        If it did, ``work.move`` holds the first move (from ``u_0 + u_s``), set onto a
        limit it meets to within :data:`SNAP` (OSQP's move; the active-set solver's meets
        its bounds exactly); if not, the step counts in :attr:`fallbacks`. A Ctrl-C during
        an OSQP solve is held back until it has returned
        (:func:`smismo._signals.interrupts_held`); ``held``: the caller holds it back
        already, over many solves (the compiled loop, over each of its pieces).
        """
        work, programme = self._work, self._programme
        if programme is None:
            began = time.perf_counter()
            solved, steps = self._solve_box(
                self._arrays.inverse_hessian, work.plan, work.low, work.high, self._box,
                self._predictive.step_cap,
            )  # fmt: skip
            self.solve_times.append(time.perf_counter() - began)
            self.iterations.append(steps)
            if not solved:
                self.fallbacks += 1
                return False
            self.excess = max(self.excess, self._snap(work, self._box.solution, 0.0))
            return True
        if held:
            result = programme.solve(work.gradient, work.low, work.high)
        else:
            with interrupts_held():  # a Ctrl-C during the solve is not lost
                result = programme.solve(work.gradient, work.low, work.high)
        if result.status == programme.interrupted:  # OSQP caught a Ctrl-C: pass it on
            raise KeyboardInterrupt
        self.solve_times.append(result.solve_time)
        self.iterations.append(result.iterations)
        if result.status != programme.solved:
            self.fallbacks += 1
            return False
        x = result.x
        if not (
            x.dtype == np.float64 and x.ndim == 1 and x.flags.c_contiguous and x.flags.writeable
        ):
            x = np.array(x, dtype=np.float64)  # the type the compiled call is bound to
        self.excess = max(self.excess, self._snap(work, x, SNAP))
        return True

    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(planned u, the unconstrained LQI's u)`` of the sample.

        The plan lies within the limits (OSQP's up to its tolerance: the sample clips it).
        """
        work = self._work
        if plan_sample(self._arrays, z, w, self._limit, work):
            if self._programme is None:
                self._clear(self._box)  # the free plan is this sample's solution
        else:
            planned_command(self._arrays, work, self.solve())
        return work.raw.copy(), work.unconstrained.copy()

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        """One sample (:meth:`ControllerSession.step`), its wall time recorded."""
        start = time.perf_counter()
        sample = super().step(z, measurement, reference, position=position)
        self.step_times.append(time.perf_counter() - start)
        return sample


def predictive_controller(
    model: DesignModel,
    *,
    estimator: bool = False,
    name: str | None = None,
    horizon: int = DEFAULT_HORIZON,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
    qp_solver: QpSolver = "active-set",
) -> PredictiveController:
    """The thesis' LQI (weights of Tables 7.2-7.3) as a constrained predictive controller.

    Parameters
    ----------
    model : DesignModel
    estimator : bool
        The controller made aware of the limits: the LQI on the measured states
        (False), or the LQG-I, on its Kalman filter's estimate (True).
    name : str, optional
        The controller's name; ``"mpc"``, or ``"mpc-kf"`` with the estimator, by default
        (the catalogue's names).
    horizon : int
        ``N`` [samples], 1 to 200.
    sample_time : float
        [s].
    anti_windup : bool
        Back-calculate the integrators from the difference between the applied command
        and the unconstrained LQI's (as :func:`smismo.control.realise` does for the LQI).
    tracking_time : float
        Back-calculation time constant [s].
    qp_solver : {"active-set", "osqp"}
        The programme's solver: smismo's exact active-set method, compiled into the
        simulator's loop, or OSQP (the ``[mpc]`` extra).

    Returns
    -------
    PredictiveController

    Raises
    ------
    ParameterError
        If ``horizon`` or ``qp_solver`` is out of range, or the LQI design differs from
        the thesis' (it cannot).
    SmismoError
        If ``qp_solver`` is ``"osqp"`` and OSQP is not installed.
    """
    import control as ct

    if isinstance(horizon, bool) or not isinstance(horizon, int) or not 1 <= horizon <= 200:
        raise ParameterError(f"horizon = {horizon!r} samples is out of range: allowed 1 to 200")
    check_solver(qp_solver)
    base = thesis_lqg_i if estimator else thesis_lqi
    lqi = base(model, domain="discrete", sample_time=sample_time)
    realised = realise(lqi, anti_windup=anti_windup, tracking_time=tracking_time)
    phi, gamma = augmented_model(model, "discrete", sample_time)
    reference_input = np.vstack([np.zeros((3, 2)), sample_time * np.eye(2)])
    q = np.diag(LQI_WEIGHTS[0])
    r = np.diag(LQI_WEIGHTS[1])
    gain, riccati, _ = ct.dlqr(phi, gamma, q, r, method=RICCATI_SOLVER)
    gain = np.asarray(gain)
    assert lqi.state_gain is not None
    assert lqi.integral_gain is not None
    if not np.allclose(gain, np.hstack([lqi.state_gain, lqi.integral_gain]), rtol=1e-8):
        raise ParameterError("the predictive controller's LQI differs from the LQI design")
    # Steady state of the LQI loop for a reference deviation: xi_s = (I - Phi + Gamma K)^-1 G_r
    steady_state = np.linalg.solve(np.eye(5) - phi + gamma @ gain, reference_input)
    hessian, gradient = _condensed(phi, gamma, q, r, np.asarray(riccati), horizon)
    fields = {f.name: getattr(realised, f.name) for f in dataclasses.fields(Controller)}
    fields["name"] = name or ("mpc-kf" if estimator else "mpc")
    inverse = np.linalg.inv(hessian)
    return PredictiveController(
        **fields,
        horizon=horizon,
        hessian=hessian,
        gradient=gradient,
        free_plan=np.asarray(-np.linalg.solve(hessian, gradient), dtype=np.float64),
        steady_state=steady_state,
        steady_command=-gain @ steady_state,
        lqi_gain=gain,
        inverse_hessian=np.ascontiguousarray(0.5 * (inverse + inverse.T)),
        qp_solver=qp_solver,
        step_cap=STEPS_PER_MOVE * hessian.shape[0],
    )


def check_solver(qp_solver: str) -> None:
    """Raise unless ``qp_solver`` is one of :data:`QP_SOLVERS` and can run here.

    Raises
    ------
    ParameterError
        If it is none of them.
    SmismoError
        If it is ``"osqp"`` and OSQP is not installed.
    """
    if qp_solver not in QP_SOLVERS:
        raise ParameterError(f"qp_solver {qp_solver!r}: allowed {', '.join(QP_SOLVERS)}")
    if qp_solver == "osqp":
        osqp_module()


def _condensed(
    phi: NDArray[np.float64],
    gamma: NDArray[np.float64],
    q: NDArray[np.float64],
    r: NDArray[np.float64],
    terminal: NDArray[np.float64],
    horizon: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``H`` and ``F`` of ``min dU' H dU / 2 + (F xi_0)' dU`` over the moves dU.

    The predicted states are ``xi_j = Phi^j xi_0 + sum_{i<j} Phi^(j-1-i) Gamma du_i``; the
    programme is scaled by the largest diagonal entry of ``H`` (same minimiser).
    """
    n, m = gamma.shape
    powers = [np.eye(n)]
    for _ in range(horizon):
        powers.append(phi @ powers[-1])
    free = np.vstack(powers[1:])  # (N n, n): xi_1 .. xi_N from xi_0
    forced = np.zeros((horizon * n, horizon * m))
    for j in range(1, horizon + 1):
        for i in range(j):
            forced[(j - 1) * n : j * n, i * m : (i + 1) * m] = powers[j - 1 - i] @ gamma
    weights = np.kron(np.eye(horizon), q)
    weights[-n:, -n:] = terminal
    hessian = 2.0 * (forced.T @ weights @ forced + np.kron(np.eye(horizon), r))
    gradient = 2.0 * forced.T @ weights @ free
    scale = float(np.max(np.diag(hessian)))
    return 0.5 * (hessian + hessian.T) / scale, gradient / scale
