"""What the simulator runs: a controller, of one of three kinds.

Once per sample ``k`` every controller reads ``w = [y - y_0; r - r_0]`` (the measured
``[v, p_p, p_r]`` and the references ``[v_ref, p_r,ref]`` as deviations from its operating
point) and its state ``z``, and computes

    u_raw = its command                             (its own law)
    u     = clip(u_raw, -limit, limit)              (the valve limits)
    z    <- A z + B w + E (u - u_base)              (anti-windup: E feeds the clipping back)

where ``u_base`` is the command of its linear law ``u_0 + C z + D w``. There are three
kinds, each a final class on the abstract :class:`Controller` (which holds the linear law):

- :class:`~smismo.control.realisation.Realisation`: a linear law, ``u_raw = u_base``; its
  matrices may follow the measured position (gain scheduling). The compiled kernels run
  it from its :class:`ControllerArrays`.
- :class:`~smismo.control.mpc.PredictiveController`: ``u_raw`` is the first move of a
  programme solved where the limits bind; it runs on the compiled predictive loop, which
  solves the programme itself (or calls OSQP between its pieces).
- :class:`~smismo.control.metered.MeteredController`: a linear law per metering mode, a
  supervisor that switches them and a planner of the rod pressure's reference; it runs on
  the step-by-step path (its session keeps each valve on its mode's line).

:meth:`ControllerSession.step` is the closed-loop sample in plain numpy, for every kind:
the reference the compiled kernels (:mod:`smismo.simulation.loop`, and the predictive loop of
:mod:`smismo.simulation.predictive`) are tested against, and the sample of the step-by-step
path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo.control.bumpless import hold_state, start_weights
from smismo.plant import VALVE_LIMIT

if TYPE_CHECKING:
    from smismo.control.synthesis import ControllerDesign

__all__ = [
    "COMMAND_LIMIT",
    "DEFAULT_TRACKING_TIME",
    "Controller",
    "ControllerArrays",
    "ControllerSession",
    "Sample",
    "label",
]

COMMAND_LIMIT = VALVE_LIMIT
"""Valve commands saturate at +-1 (the valves' full opening)."""
DEFAULT_TRACKING_TIME = 0.1
"""Anti-windup time constant T_t [s] (see :mod:`smismo.control.realisation`)."""

Matrices = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]
"""A linear law's ``(A, B, C, D, E)``."""


def label(name: str, anti_windup: bool, separator: str = "+") -> str:
    """How a controller is named in tables and figures: ``lqi``, or ``lqi+aw`` with anti-windup.

    ``separator`` joins the two (``"_"`` for file names: ``lqi_aw``).
    """
    return name + (f"{separator}aw" if anti_windup else "")


class ControllerArrays(NamedTuple):
    """A linear controller as the compiled kernels take it (SI units).

    Attributes
    ----------
    schedule : ndarray, shape (G,)
        Positions [m] of the controller's grid (one entry for a fixed controller).
    a, b, c, d, e : ndarray
        The matrices at each grid point, shapes (G, n_z, n_z), (G, n_z, 5), (G, 2, n_z),
        (G, 2, 5), (G, n_z, 2); interpolated linearly on the measured position.
    measurement_offset : ndarray, shape (3,)
        y_0 = ``[v, p_p, p_r]`` at the operating point.
    reference_offset : ndarray, shape (2,)
        r_0 = ``[v, p_r]`` at the operating point.
    command_offset : ndarray, shape (2,)
        u_0 = ``[x_vp, x_vr]`` at the operating point.
    """

    schedule: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: NDArray[np.float64]
    e: NDArray[np.float64]
    measurement_offset: NDArray[np.float64]
    reference_offset: NDArray[np.float64]
    command_offset: NDArray[np.float64]


class Sample(NamedTuple):
    """One closed-loop sample of a controller (SI units).

    Attributes
    ----------
    command : ndarray, shape (2,)
        ``u``, clipped to the limit [-].
    raw : ndarray, shape (2,)
        ``u_raw``, before clipping [-].
    state : ndarray, shape (n_z,)
        The controller state for the next sample.
    input : ndarray, shape (5,)
        ``w``, the controller input of this sample.
    """

    command: NDArray[np.float64]
    raw: NDArray[np.float64]
    state: NDArray[np.float64]
    input: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Controller(ABC):
    """A controller that maps measurements and references to valve commands each sample.

    The fields are those of the controller's linear law (a predictive controller's
    unconstrained law): what its state update, its bumpless start and its small-signal
    margins need. The kinds (:class:`~smismo.control.realisation.Realisation`,
    :class:`~smismo.control.mpc.PredictiveController`,
    :class:`~smismo.control.metered.MeteredController`) are final.

    Attributes
    ----------
    name : str
        A catalogue name for the presets (:mod:`smismo.control.catalogue`).
    sample_time : float
        [s].
    a, b, c, d, e : ndarray
        The linear law's matrices, shapes (n_z, n_z), (n_z, 5), (2, n_z), (2, 5),
        (n_z, 2); of a scheduled realisation, those of the grid point nearest mid-stroke.
    measurement_offset : ndarray, shape (3,)
        y_0 = ``[v, p_p, p_r]`` at the operating point (SI units).
    reference_offset : ndarray, shape (2,)
        r_0 = ``[v, p_r]`` at the operating point.
    command_offset : ndarray, shape (2,)
        u_0 = ``[x_vp, x_vr]`` at the operating point.
    estimate : ndarray, shape (3, n_z + 5)
        The state estimate is ``y_0 + estimate @ [z; w]`` (the measurement itself for
        controllers without an observer).
    anti_windup : bool
        Whether the clipping is fed back into the integrators (back-calculation) or the
        states of a dynamic controller (observer form).
    design : ControllerDesign
        The design the linear law was realised from (at mid-stroke when scheduled).
    tracking_time : float
        Time constant of the anti-windup T_t [s].
    """

    name: str
    sample_time: float
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: NDArray[np.float64]
    e: NDArray[np.float64]
    measurement_offset: NDArray[np.float64]
    reference_offset: NDArray[np.float64]
    command_offset: NDArray[np.float64]
    estimate: NDArray[np.float64]
    anti_windup: bool
    design: ControllerDesign
    tracking_time: float = DEFAULT_TRACKING_TIME

    @abstractmethod
    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        """A fresh state of the controller's own for one run, sample by sample in numpy."""

    @property
    def label(self) -> str:
        """The name with ``+aw`` when anti-windup is on (see :func:`label`)."""
        return label(self.name, self.anti_windup)

    @property
    def estimates(self) -> bool:
        """Whether the controller runs on a state estimate (a Kalman filter)."""
        return self.design.observer_gain is not None

    @property
    def order(self) -> int:
        """Number of controller states n_z."""
        return int(self.a.shape[0])

    def initial_state(self) -> NDArray[np.float64]:
        """Controller state at the operating point (zeros), shape (n_z,)."""
        return np.zeros(self.order)

    def at(self, position: float) -> Matrices:
        """The matrices ``(A, B, C, D, E)`` in use at piston position ``position`` [m]."""
        return self.a, self.b, self.c, self.d, self.e

    def grid_laws(self) -> tuple[Matrices, ...]:
        """The law's matrices ``(A, B, C, D, E)`` at each grid point (one when fixed)."""
        return ((self.a, self.b, self.c, self.d, self.e),)

    def start_weights(self) -> NDArray[np.float64]:
        """Row weights of the fixed-point equations of the bumpless start, shape (n_z,).

        :func:`smismo.control.bumpless.start_weights` over the grid (:meth:`grid_laws`).
        """
        order = self.order
        return start_weights([(np.eye(order) - a, c) for a, _, c, _, _ in self.grid_laws()])

    def bumpless_state(
        self,
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        command: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> NDArray[np.float64]:
        """The controller state that holds ``command`` at a steady state (no initial jump).

        At a steady state the state is a fixed point, ``z = A z + B w``, and the law
        commands what holds it, ``C z + D w = u - u_0``, with ``w = [y - y_0; r - r_0]``:
        the command equations exactly, the fixed point in the least-squares sense
        (:mod:`smismo.control.bumpless`).

        Parameters
        ----------
        measurement : ndarray, shape (3,)
            ``[v, p_p, p_r]`` [m/s, Pa, Pa].
        reference : ndarray, shape (2,)
            ``[v_ref, p_r,ref]`` [m/s, Pa].
        command : ndarray, shape (2,)
            The valve openings to hold [-].
        position : float
            Piston position [m] (where a scheduled controller takes its matrices).

        Returns
        -------
        ndarray, shape (n_z,)
        """
        order = self.order
        if order == 0:
            return np.zeros(0)
        w = np.concatenate(
            [measurement - self.measurement_offset, reference - self.reference_offset]
        )
        a, b, c, d, _ = self.at(position)
        weights = self.start_weights()
        return hold_state(
            weights[:, None] * (np.eye(order) - a),
            weights * (b @ w),
            c,
            command - self.command_offset - d @ w,
        )

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
        limit: float = COMMAND_LIMIT,
    ) -> Sample:
        """One sample from a fresh session (see :meth:`ControllerSession.step`)."""
        return self.session(limit).step(z, measurement, reference, position=position)


class ControllerSession(ABC):
    """A controller during one run: call :meth:`step` once per sample, in order.

    Parameters
    ----------
    controller : Controller
    limit : float
        Valve limit [-] (``inf``: no limits).
    """

    def __init__(self, controller: Controller, limit: float) -> None:
        self._controller = controller
        self._limit = float(limit)

    @property
    def controller(self) -> Controller:
        """The controller this session runs."""
        return self._controller

    @property
    def limit(self) -> float:
        """Valve limit [-]."""
        return self._limit

    @abstractmethod
    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(u_raw, u_base)`` of the sample: the controller's command and its linear law's.

        ``c`` and ``d`` are the linear law's output matrices at the sample's position.
        """

    def law(self) -> Controller:
        """The controller whose linear law runs this sample (the session's own)."""
        return self._controller

    def programmes(self) -> tuple[int, int]:
        """``(solves, fallbacks)`` so far: programmes solved, and solvers that gave up.

        A predictive controller's (:attr:`SimulationResult.solves
        <smismo.simulation.result.SimulationResult.solves>`); none for the others.
        """
        return 0, 0

    def command_range(self) -> tuple[float | NDArray[np.float64], float | NDArray[np.float64]]:
        """The lowest and highest command [-] of this sample: the valve limit."""
        return -self._limit, self._limit

    def inputs(
        self, measurement: NDArray[np.float64], reference: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``w = [y - y_0; r - r_0]`` about the operating point of :meth:`law` (SI units)."""
        law = self.law()
        return np.concatenate(
            [measurement - law.measurement_offset, reference - law.reference_offset]
        )

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        """The closed-loop sample in numpy (module notes), at piston position ``position`` [m].

        Of :meth:`law`'s matrices, clipped to :meth:`command_range`.
        """
        a, b, c, d, e = self.law().at(position)
        w = self.inputs(measurement, reference)
        raw, base = self.command(z, w, c, d)
        command = np.clip(raw, *self.command_range())
        return Sample(command, raw, a @ z + b @ w + e @ (command - base), w)
