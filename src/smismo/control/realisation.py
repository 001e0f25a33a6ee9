"""The linear kind of controller: every linear design becomes a discrete realisation.

At each sample ``k`` the realisation reads ``w = [y - y_0; r - r_0]`` and computes

    u_raw = u_0 + C z + D w
    u     = clip(u_raw, -1, 1)                       (the valve limits)
    z    <- A z + B w + E (u - u_raw)

(:mod:`smismo.control.controller`). ``E`` feeds the saturation back: into a Kalman filter
(which must see the command the valves really got), into the states of a dynamic
error-feedback controller (H-infinity, observer-form anti-windup, see ``_error_feedback``)
and, with anti-windup, into the integrators by back-calculation,
``dx_i = -(T / T_t) K_i^-1 (u - u_raw)``, which drives the integrators towards the values at
which the unsaturated command equals the saturated one with the tracking time ``T_t``.
The default ``T_t = 0.1 s`` lies between the two time scales of saturation here: single
samples clipped by sensor noise (1 ms), which should not unwind the integrators, and the
seconds-long saturation of an unreachable velocity, which should.

A gain-scheduled realisation holds the realisations of one design method at a grid of
positions and interpolates their matrices on the measured piston position.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, final

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.control.controller import (
    COMMAND_LIMIT,
    DEFAULT_TRACKING_TIME,
    Controller,
    ControllerArrays,
    ControllerSession,
    Matrices,
)
from smismo.control.synthesis import ControllerDesign
from smismo.errors import ParameterError

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "COMMAND_LIMIT",
    "DEFAULT_TRACKING_TIME",
    "Realisation",
    "realise",
    "realise_scheduled",
]


@final
@dataclass(frozen=True, slots=True)
class Realisation(Controller):
    """A linear controller as the simulator runs it (see the module notes for the equations).

    The fields of :class:`~smismo.control.controller.Controller`, and a schedule:

    Attributes
    ----------
    positions : ndarray, shape (G,)
        Grid of piston positions [m] of a scheduled realisation, increasing; empty for a
        fixed one. Between grid points the matrices are interpolated linearly in the
        position (clamped at the ends), which keeps the controller state and the commands
        continuous (bumpless); the offsets are the same at every grid point (the steady
        state does not depend on the position).
    members : tuple of Realisation
        The fixed realisation at each grid position (empty for a fixed one).
    """

    positions: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    members: tuple[Realisation, ...] = ()

    @property
    def scheduled(self) -> bool:
        """Whether the matrices follow the measured position."""
        return bool(self.members)

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        """A run of the realisation in numpy (the reference path)."""
        return _LinearSession(self, limit)

    def at(self, position: float) -> Matrices:
        """The matrices ``(A, B, C, D, E)`` in use at piston position ``position`` [m]."""
        if not self.members:
            return self.a, self.b, self.c, self.d, self.e
        grid = self.positions
        x = min(max(position, grid[0]), grid[-1])
        j = int(min(np.searchsorted(grid, x, side="right") - 1, grid.size - 2))
        t = (x - grid[j]) / (grid[j + 1] - grid[j])
        low, high = self.members[j], self.members[j + 1]
        return tuple(
            (1.0 - t) * m0 + t * m1 for m0, m1 in zip(_matrices(low), _matrices(high), strict=True)
        )

    def grid_laws(self) -> tuple[Matrices, ...]:
        """The matrices at each grid point (the law itself when fixed)."""
        if not self.members:
            return (_matrices(self),)
        return tuple(_matrices(member) for member in self.members)

    def arrays(self) -> ControllerArrays:
        """The realisation as the compiled kernels take it (one grid point when fixed)."""
        if self.members:
            schedule = self.positions
            a, b, c, d, e = (
                np.ascontiguousarray(np.stack(group))
                for group in zip(*map(_matrices, self.members), strict=True)
            )
        else:
            schedule = np.zeros(1)
            a, b, c, d, e = (np.ascontiguousarray(m[None]) for m in _matrices(self))
        return ControllerArrays(
            schedule, a, b, c, d, e,
            self.measurement_offset, self.reference_offset, self.command_offset,
        )  # fmt: skip


class _LinearSession(ControllerSession):
    """A realisation during one run: its command is its linear law's."""

    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``u_0 + C z + D w``, twice: the command is the linear law's."""
        raw = self.controller.command_offset + c @ z + d @ w
        return raw, raw


def _matrices(realisation: Realisation) -> Matrices:
    return realisation.a, realisation.b, realisation.c, realisation.d, realisation.e


def realise_scheduled(
    designs: Sequence[ControllerDesign],
    positions: Sequence[float] | NDArray[np.float64],
    *,
    name: str,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
) -> Realisation:
    """Realise designs made at a grid of positions into one scheduled controller.

    Parameters
    ----------
    designs : sequence of ControllerDesign
        One design of the same method at each position.
    positions : sequence of float
        The grid [m], strictly increasing, at least two.
    name : str
        The scheduled controller's name.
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
    fields = {key: getattr(middle, key) for key in _FIELDS}
    fields["name"] = name
    fields["positions"] = grid
    fields["members"] = members
    return Realisation(**fields)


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
        tracking_time=tracking,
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
    import control as ct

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
    import control as ct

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
