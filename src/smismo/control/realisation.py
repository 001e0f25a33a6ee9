"""One controller shape: every design becomes a discrete state-space realisation.

At each sample ``k`` the controller reads ``w = [y - y_0; r - r_0]`` (the measured
``[v, p_p, p_r]`` and the references ``[v_ref, p_r,ref]`` as deviations from the operating
point) and computes

    u_raw = u_0 + C z + D w
    u     = clip(u_raw, -1, 1)                       (the valve limits)
    z    <- A z + B w + E (u - u_raw)

``E`` feeds the saturation back: into a Kalman filter (which must see the command the
valves really got), into the states of a dynamic error-feedback controller (H-infinity,
observer-form anti-windup, see ``_error_feedback``) and, with anti-windup, into the
integrators by back-calculation,
``dx_i = -(T / T_t) K_i^-1 (u - u_raw)``, which drives the integrators towards the values at
which the unsaturated command equals the saturated one with the tracking time ``T_t``.
The default ``T_t = 0.1 s`` lies between the two time scales of saturation here: single
samples clipped by sensor noise (1 ms), which should not unwind the integrators, and the
seconds-long saturation of an unreachable velocity, which should. This shape is all the
simulator runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import NDArray

from smismo.control.synthesis import ControllerDesign
from smismo.errors import ParameterError

__all__ = [
    "COMMAND_LIMIT",
    "DEFAULT_TRACKING_TIME",
    "Realisation",
    "ScheduledRealisation",
    "realise",
    "realise_scheduled",
]

Matrices = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]
"""The realisation's ``(A, B, C, D, E)``."""
Stack = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]
"""Grid positions and the matrices stacked per grid point, as the kernels take them."""

COMMAND_LIMIT = 1.0
"""Valve commands saturate at +-1."""
DEFAULT_TRACKING_TIME = 0.1
"""Anti-windup back-calculation time constant [s] (see the module notes)."""


@dataclass(frozen=True, slots=True)
class Realisation:
    """A controller as the simulator runs it (see the module notes for the equations).

    Attributes
    ----------
    name : str
    sample_time : float
        [s].
    a, b, c, d, e : ndarray
        Shapes (n_z, n_z), (n_z, 5), (2, n_z), (2, 5), (n_z, 2).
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
    design : ControllerDesign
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

    def stack(self) -> Stack:
        """Schedule and matrices as the kernels take them: positions (G,), A (G, n_z, n_z), ...

        One grid point for a fixed controller.
        """
        a, b, c, d, e = (np.ascontiguousarray(m[None]) for m in self.at(0.0))
        return np.zeros(1), a, b, c, d, e

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
        limit: float = COMMAND_LIMIT,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """One sample in plain numpy (the reference path): ``(u, u_raw, next z)``."""
        a, b, c, d, e = self.at(position)
        w = np.concatenate(
            [measurement - self.measurement_offset, reference - self.reference_offset]
        )
        raw = self.command_offset + c @ z + d @ w
        command = np.clip(raw, -limit, limit)
        return command, raw, a @ z + b @ w + e @ (command - raw)


@dataclass(frozen=True, slots=True)
class ScheduledRealisation(Realisation):
    """A controller whose matrices follow the measured piston position (gain scheduling).

    Realisations of one design method at a grid of positions; between grid points the
    matrices are interpolated linearly in the position (clamped at the ends), which keeps
    the controller state and the commands continuous (bumpless). ``a`` ... ``e`` are those
    of the grid point nearest mid-stroke; the offsets are the same at every grid point
    (the steady state does not depend on the position).

    Attributes
    ----------
    positions : ndarray, shape (G,)
        Grid of piston positions [m], increasing.
    members : tuple of Realisation
        The realisation at each grid position.
    """

    positions: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    members: tuple[Realisation, ...] = ()

    def at(self, position: float) -> Matrices:
        """Interpolated ``(A, B, C, D, E)`` at ``position`` [m]."""
        grid = self.positions
        x = min(max(position, grid[0]), grid[-1])
        j = int(min(np.searchsorted(grid, x, side="right") - 1, grid.size - 2))
        t = (x - grid[j]) / (grid[j + 1] - grid[j])
        low, high = self.members[j], self.members[j + 1]
        return tuple(
            (1.0 - t) * m0 + t * m1 for m0, m1 in zip(_matrices(low), _matrices(high), strict=True)
        )

    def stack(self) -> Stack:
        """Positions (G,) and the stacked matrices, shapes (G, ...)."""
        a, b, c, d, e = (
            np.ascontiguousarray(np.stack(group))
            for group in zip(*map(_matrices, self.members), strict=True)
        )
        return self.positions, a, b, c, d, e


def _matrices(realisation: Realisation) -> Matrices:
    return realisation.a, realisation.b, realisation.c, realisation.d, realisation.e


def realise_scheduled(
    designs: Sequence[ControllerDesign],
    positions: Sequence[float] | NDArray[np.float64],
    *,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
) -> ScheduledRealisation:
    """Realise designs made at a grid of positions into one scheduled controller.

    Parameters
    ----------
    designs : sequence of ControllerDesign
        One design of the same method at each position.
    positions : sequence of float
        The grid [m], strictly increasing, at least two.
    anti_windup, tracking_time
        As for :func:`realise`.

    Raises
    ------
    ParameterError
        If the grid and designs do not match or the designs differ in structure.
    """
    grid = np.asarray(positions, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0.0) or len(designs) != grid.size:
        raise ParameterError("a schedule needs at least two increasing positions, one design each")
    members = tuple(
        realise(d, anti_windup=anti_windup, tracking_time=tracking_time) for d in designs
    )
    shapes = {tuple(m.shape for m in _matrices(member)) for member in members}
    if len(shapes) != 1 or len({member.name for member in members}) != 1:
        raise ParameterError("scheduled designs must all be of the same method")
    middle = members[int(np.argmin(np.abs(grid - 0.5 * (grid[0] + grid[-1]))))]
    fields = {name: getattr(middle, name) for name in _FIELDS}
    fields["name"] = f"{middle.name}-gs"
    return ScheduledRealisation(**fields, positions=grid, members=members)


_FIELDS = tuple(f.name for f in dataclasses.fields(Realisation))


def realise(
    design: ControllerDesign,
    *,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
) -> Realisation:
    """Compile a design into the discrete realisation at its sample time.

    Continuous designs are emulated: their gains are used as they are, integrators are
    summed (``x_i <- x_i + T (r - y)``) and a continuous Kalman filter is discretised with
    a zero-order hold of its inputs.

    Parameters
    ----------
    design : ControllerDesign
    anti_windup : bool
        Back-calculate the integrators when the valves saturate.
    tracking_time : float
        Back-calculation time constant T_t [s].

    Returns
    -------
    Realisation
    """
    t = design.sample_time
    tracking = float(tracking_time)
    if not tracking > 0.0:
        raise ParameterError(f"tracking_time = {tracking:g} s is out of range: allowed (0, inf)")
    if anti_windup and not design.winds_up:
        raise ParameterError(f"{design.name} has no integrator: anti-windup does not apply")
    k = design.state_gain
    tracked_rows = design.model.tracked  # (2, 3): picks v, p_r out of the measurement
    blocks: dict[str, np.ndarray]
    if design.feedback is not None:
        blocks = _error_feedback(design.feedback, tracked_rows, t, anti_windup, tracking)
    elif k is None:
        raise ParameterError(f"{design.name} has neither gains nor a feedback controller")
    elif design.observer_gain is None and not design.has_integrator:
        assert design.prefilter is not None
        blocks = _static(k, design.prefilter)
    elif design.observer_gain is None:
        assert design.integral_gain is not None
        blocks = _integral(k, design.integral_gain, tracked_rows, t)
    else:
        blocks = _observer(design, tracked_rows)
    order = blocks["a"].shape[0]
    e = blocks["e"]
    if anti_windup and design.has_integrator:
        assert design.integral_gain is not None
        e = e.copy()
        e[order - 2 :, :] += -(t / tracking) * np.linalg.pinv(design.integral_gain)
    measurement, reference, command = design.model.offsets()
    return Realisation(
        name=design.name,
        sample_time=t,
        a=blocks["a"],
        b=blocks["b"],
        c=blocks["c"],
        d=blocks["d"],
        e=e,
        measurement_offset=measurement,
        reference_offset=reference,
        command_offset=command,
        estimate=blocks["estimate"],
        anti_windup=anti_windup,
        design=design,
    )


def _measured_estimate(order: int) -> np.ndarray:
    estimate = np.zeros((3, order + 5))
    estimate[:, order : order + 3] = np.eye(3)
    return estimate


def _static(k: np.ndarray, prefilter: np.ndarray) -> dict[str, np.ndarray]:
    """u = u0 - K dy + F dr, no state."""
    return {
        "a": np.zeros((0, 0)),
        "b": np.zeros((0, 5)),
        "c": np.zeros((2, 0)),
        "d": np.hstack([-k, prefilter]),
        "e": np.zeros((0, 2)),
        "estimate": _measured_estimate(0),
    }


def _integral(
    k: np.ndarray, k_i: np.ndarray, tracked: np.ndarray, t: float
) -> dict[str, np.ndarray]:
    """z = x_i; z <- z + T (dr - C dy); u = u0 - K dy - K_i z."""
    return {
        "a": np.eye(2),
        "b": np.hstack([-t * tracked, t * np.eye(2)]),
        "c": -k_i,
        "d": np.hstack([-k, np.zeros((2, 2))]),
        "e": np.zeros((2, 2)),
        "estimate": _measured_estimate(2),
    }


def _error_feedback(
    feedback: ct.StateSpace, tracked: np.ndarray, t: float, anti_windup: bool, tracking: float
) -> dict[str, np.ndarray]:
    """u = u0 + K(z) (dr - C dy), with K(s) discretised by the bilinear transform.

    Anti-windup for a controller without explicit integrators (observer form): the state
    update is written ``z <- (A - E C) z + E u + B e + ...``, which is the same controller
    while ``u`` is its own command, and with ``u`` the applied command keeps the states
    consistent with what the valves do. ``E`` places the poles of ``A - E C`` at
    ``-(1, 1.2, 1.4, 1.6, 1.8, ...) / T_t`` rad/s (python-control ``place``).
    """
    sampled = feedback if feedback.isdtime(strict=True) else ct.c2d(feedback, t, method="bilinear")
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sampled.A, sampled.B, sampled.C, sampled.D))
    errors = np.hstack([-tracked, np.eye(2)])  # (2, 5): w -> e
    order = a.shape[0]
    e = np.zeros((order, 2))
    if anti_windup:
        poles = np.exp(-(t / tracking) * (1.0 + 0.2 * np.arange(order)))
        e = np.asarray(ct.place(a.T, c.T, poles)).T
    return {
        "a": a,
        "b": b @ errors,
        "c": c,
        "d": d @ errors,
        "e": e,
        "estimate": _measured_estimate(order),
    }


def _observer(design: ControllerDesign, tracked: np.ndarray) -> dict[str, np.ndarray]:
    """z = [x_hat; x_i]; the filter runs on the applied command, the integrators on y."""
    assert design.observer_gain is not None
    assert design.integral_gain is not None
    t = design.sample_time
    model = design.model
    select = np.array(
        [[1.0 if s == name else 0.0 for s in model.states] for name in design.measured]
    )
    observer = design.observer_gain
    if design.domain == "continuous":
        dynamics = ct.ss(model.a - observer @ select, np.hstack([model.b, observer]), np.eye(3), 0)
        sampled = ct.c2d(dynamics, t, method="zoh")
        phi, gamma = np.asarray(sampled.A), np.asarray(sampled.B)
        gamma_u, gamma_y = gamma[:, :2], gamma[:, 2:]
    else:
        a_d, b_d = model.discrete(t)
        phi, gamma_u, gamma_y = a_d - observer @ select, b_d, observer
    k, k_i = design.state_gain, design.integral_gain
    assert k is not None
    a = np.block([[phi - gamma_u @ k, -gamma_u @ k_i], [np.zeros((2, 3)), np.eye(2)]])
    b = np.block(
        [
            [gamma_y @ select, np.zeros((3, 2))],
            [-t * tracked, t * np.eye(2)],
        ]
    )
    c = np.hstack([-k, -k_i])
    estimate = np.zeros((3, 10))
    estimate[:, :3] = np.eye(3)
    return {
        "a": a,
        "b": b,
        "c": c,
        "d": np.zeros((2, 5)),
        "e": np.vstack([gamma_u, np.zeros((2, 2))]),
        "estimate": estimate,
    }
