"""One controller shape: every design becomes a discrete state-space realisation.

At each sample ``k`` the controller reads ``w = [y - y_0; r - r_0]`` (the measured
``[v, p_p, p_r]`` and the references ``[v_ref, p_r,ref]`` as deviations from the operating
point) and computes

    u_raw = u_0 + C z + D w
    u     = clip(u_raw, -1, 1)                       (the valve limits)
    z    <- A z + B w + E (u - u_raw)

``E`` feeds the saturation back: into a Kalman filter (which must see the command the
valves really got) and, with anti-windup, into the integrators by back-calculation,
``dx_i = -(T / T_t) K_i^-1 (u - u_raw)``, which drives the integrators towards the values at
which the unsaturated command equals the saturated one with the tracking time ``T_t``.
The default ``T_t = 0.1 s`` lies between the two time scales of saturation here: single
samples clipped by sensor noise (1 ms), which should not unwind the integrators, and the
seconds-long saturation of an unreachable velocity, which should. This shape is all the
simulator runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import NDArray

from smismo.control.synthesis import ControllerDesign
from smismo.errors import ParameterError

__all__ = ["COMMAND_LIMIT", "DEFAULT_TRACKING_TIME", "Realisation", "realise"]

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

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        limit: float = COMMAND_LIMIT,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """One sample in plain numpy (the reference path): ``(u, u_raw, next z)``."""
        w = np.concatenate(
            [measurement - self.measurement_offset, reference - self.reference_offset]
        )
        raw = self.command_offset + self.c @ z + self.d @ w
        command = np.clip(raw, -limit, limit)
        return command, raw, self.a @ z + self.b @ w + self.e @ (command - raw)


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
    if anti_windup and not design.has_integrator:
        raise ParameterError(f"{design.name} has no integrator: anti-windup does not apply")
    k = design.state_gain
    tracked_rows = design.model.tracked  # (2, 3): picks v, p_r out of the measurement
    blocks: dict[str, np.ndarray]
    if design.observer_gain is None and not design.has_integrator:
        assert design.prefilter is not None
        blocks = _static(k, design.prefilter)
    elif design.observer_gain is None:
        assert design.integral_gain is not None
        blocks = _integral(k, design.integral_gain, tracked_rows, t)
    else:
        blocks = _observer(design, tracked_rows)
    order = blocks["a"].shape[0]
    e = blocks["e"]
    if anti_windup:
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
