"""Controller synthesis on python-control: FSF, FSF-I, LQR, LQI, LQG-I (thesis chapter 7).

Every design is available in continuous time (as in the thesis) and in discrete time at
the controller's sample time (zero-order-hold model; ``dlqr``, ``dlqe``, poles mapped by
``z = exp(s T)``). The control laws act on deviations from the operating point:

- FSF, LQR: ``u = -K x + F r`` with the prefilter ``F = -(C (A - B K)^-1 B)^-1`` (discrete:
  ``F = (C (I - A_d + B_d K)^-1 B_d)^-1``), so the tracked outputs [v, p_r] settle at the
  reference.
- FSF-I, LQI: ``u = -K x - K_i x_i`` with integrators ``dx_i/dt = r - C x`` (discrete:
  ``x_i[k+1] = x_i[k] + T (r - C x)``), designed on the augmented model
  ``[[A, 0], [-C, 0]], [B; 0]``.
- LQG-I: the LQI law on a steady-state Kalman filter's estimate of the states from the
  measured outputs (``lqe`` / ``dlqe``); process and measurement noise weights are tuning.

Multi-input pole placement leaves the eigenvectors free; python-control's ``place`` is
run on the model as it is and on the model with its states scaled to characteristic
magnitudes, and the placement whose velocity step response overshoots least is kept (the
thesis' design criterion: no overshoot), the smaller gain breaking ties.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo.control.model import DesignModel
from smismo.errors import ParameterError

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "RICCATI_SOLVER",
    "ControllerDesign",
    "Domain",
    "augmented_model",
    "design_fsf",
    "design_fsf_i",
    "design_lqg_i",
    "design_lqi",
    "design_lqr",
]

Domain = Literal["continuous", "discrete"]
DEFAULT_SAMPLE_TIME = 1.0e-3
"""Controller sample time [s] (1 kHz)."""
RICCATI_SOLVER = "scipy"
"""Riccati solver of python-control: scipy's, the same whether or not slycot is installed
(slycot's rejects the thesis' LQI weights, whose Q is singular)."""


@dataclass(frozen=True, slots=True)
class ControllerDesign:
    """A synthesised controller: gains on the design model.

    Attributes
    ----------
    name : str
        ``"fsf"``, ``"fsf-i"``, ``"lqr"``, ``"lqi"``, ``"lqg-i"`` or ``"hinf"``.
    model : DesignModel
    domain : {"continuous", "discrete"}
        Where the gains were computed.
    sample_time : float
        The controller's sample time [s] (the discrete design's, and where a continuous
        design is run).
    state_gain : ndarray, shape (2, 3) or None
        K, on the states ``[v, p_p, p_r]`` (SI units); None for an error-feedback design.
    integral_gain : ndarray, shape (2, 2) or None
        K_i, on the integrals of the tracking errors of ``[v, p_r]``.
    prefilter : ndarray, shape (2, 2) or None
        F, from the references ``[v_ref, p_r,ref]``.
    observer_gain : ndarray, shape (3, m) or None
        The Kalman gain L from the measured outputs.
    feedback : control.StateSpace or None
        A dynamic controller ``u = K(s) (r - [v, p_r])`` from the tracking errors (SI
        units) to the commands, in place of the gains (H-infinity).
    measured : tuple of str
        The outputs the controller uses (all states for state feedback without observer).
    closed_loop_poles : ndarray of complex
        Poles of the designed loop on the design model (s-plane for continuous designs,
        z-plane for discrete ones).
    observer_poles : ndarray of complex or None
        Poles of the estimator, in the same plane.
    tuning : dict
        The design's parameters, for reports.
    """

    name: str
    model: DesignModel
    domain: Domain
    sample_time: float
    state_gain: NDArray[np.float64] | None = None
    integral_gain: NDArray[np.float64] | None = None
    prefilter: NDArray[np.float64] | None = None
    observer_gain: NDArray[np.float64] | None = None
    feedback: ct.StateSpace | None = None
    measured: tuple[str, ...] = ("v", "p_p", "p_r")
    closed_loop_poles: NDArray[np.complex128] = field(default_factory=lambda: np.zeros(0, complex))
    observer_poles: NDArray[np.complex128] | None = None
    tuning: dict[str, object] = field(default_factory=dict)

    @property
    def has_integrator(self) -> bool:
        """Whether the design has integral action by explicit integrators."""
        return self.integral_gain is not None

    @property
    def winds_up(self) -> bool:
        """Whether saturation winds up its states: integrators or a dynamic controller."""
        return self.integral_gain is not None or self.feedback is not None


# --- helpers ----------------------------------------------------------------------------


def _check_domain(domain: str, sample_time: float) -> None:
    if domain not in ("continuous", "discrete"):
        raise ParameterError(f"domain {domain!r}: allowed continuous, discrete")
    if not sample_time > 0.0:
        raise ParameterError(f"sample_time = {sample_time:g} s is out of range: allowed (0, inf)")


def _plant(model: DesignModel, domain: Domain, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    return (model.a, model.b) if domain == "continuous" else model.discrete(sample_time)


def augmented_model(
    model: DesignModel, domain: Domain, sample_time: float
) -> tuple[np.ndarray, np.ndarray]:
    """The model with integrators of the tracking errors: ``(A_aug, B_aug)``, 5 states.

    Continuous: ``[[A, 0], [-C, 0]], [B; 0]``; discrete (zero-order hold at
    ``sample_time``): ``[[A_d, 0], [-T C, I]], [B_d; 0]``.
    """
    a, b = _plant(model, domain, sample_time)
    c = model.tracked
    if domain == "continuous":
        a_aug = np.block([[a, np.zeros((3, 2))], [-c, np.zeros((2, 2))]])
    else:
        a_aug = np.block([[a, np.zeros((3, 2))], [-sample_time * c, np.eye(2)]])
    return a_aug, np.vstack([b, np.zeros((2, 2))])


def _prefilter(
    model: DesignModel, a: np.ndarray, b: np.ndarray, k: np.ndarray, domain: Domain
) -> np.ndarray:
    closed = a - b @ k
    if domain == "continuous":
        return np.asarray(-np.linalg.inv(model.tracked @ np.linalg.solve(closed, b)))
    return np.asarray(np.linalg.inv(model.tracked @ np.linalg.solve(np.eye(3) - closed, b)))


def _mapped(poles: ArrayLike, domain: Domain, sample_time: float) -> NDArray[np.complex128]:
    values = np.asarray(poles, dtype=complex)
    if np.any(values.real >= 0.0):
        raise ParameterError("desired poles must lie in the open left half-plane [rad/s]")
    return values if domain == "continuous" else np.exp(values * sample_time)


def _velocity_overshoot(
    a_closed: np.ndarray, b_reference: np.ndarray, c: np.ndarray, domain: Domain, sample_time: float
) -> float:
    """Overshoot [-] of the velocity after a unit velocity-reference step."""
    import control as ct

    dt = 0 if domain == "continuous" else sample_time
    loop = ct.ss(a_closed, b_reference[:, [0]], c[[0], :], 0, dt)
    slowest = (
        np.min(np.abs(np.log(np.abs(np.linalg.eigvals(a_closed))) / sample_time))
        if dt
        else np.min(np.abs(np.linalg.eigvals(a_closed)))
    )
    horizon = min(10.0 / max(slowest, 1e-3), 60.0)
    times = np.arange(0.0, horizon, sample_time) if dt else np.linspace(0.0, horizon, 4000)
    response = np.asarray(ct.step_response(loop, times).outputs).ravel()
    final = response[-1]
    return float(max(response.max() / final - 1.0, 0.0)) if final > 0 else np.inf


def _place(
    a: np.ndarray,
    b: np.ndarray,
    poles: NDArray[np.complex128],
    scale: np.ndarray,
    overshoot: object,
) -> np.ndarray:
    """Pole placement choosing among the eigenvector structures of two state scalings."""
    import control as ct

    candidates: list[tuple[float, float, np.ndarray]] = []
    for factor in (np.ones_like(scale), scale):
        t = np.diag(factor)
        t_inv = np.diag(1.0 / factor)
        try:
            with warnings.catch_warnings():  # convergence is checked below, on the poles
                warnings.simplefilter("ignore", UserWarning)
                gain = np.asarray(ct.place(t_inv @ a @ t, t_inv @ b, poles)) @ t_inv
        except ValueError:
            continue
        placed = np.sort_complex(np.linalg.eigvals(a - b @ gain))
        if np.allclose(placed, np.sort_complex(poles), rtol=1e-3, atol=1e-9):
            assert callable(overshoot)
            candidates.append(
                (round(float(overshoot(gain)), 6), float(np.linalg.norm(gain @ t)), gain)
            )
    if not candidates:
        raise ParameterError("pole placement failed: the poles could not be placed")
    return min(candidates, key=lambda item: (item[0], item[1]))[2]


# --- the five designs -------------------------------------------------------------------


def design_fsf(
    model: DesignModel,
    poles: Sequence[complex],
    *,
    domain: Domain = "continuous",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Full state feedback by pole placement, with the prefilter F.

    Parameters
    ----------
    model : DesignModel
    poles : sequence of complex, length 3
        Desired closed-loop poles [rad/s] (s-plane; mapped to z for a discrete design).
    domain : {"continuous", "discrete"}
    sample_time : float
        Controller sample time [s].

    Returns
    -------
    ControllerDesign
    """
    _check_domain(domain, sample_time)
    a, b = _plant(model, domain, sample_time)
    target = _mapped(poles, domain, sample_time)
    if target.size != 3:
        raise ParameterError(f"FSF needs 3 poles, one per state; got {target.size}")

    def overshoot(gain: np.ndarray) -> float:
        return _velocity_overshoot(
            a - b @ gain,
            b @ _prefilter(model, a, b, gain, domain),
            model.tracked,
            domain,
            sample_time,
        )

    k = _place(a, b, target, model.state_scale(), overshoot)
    return ControllerDesign(
        name="fsf",
        model=model,
        domain=domain,
        sample_time=sample_time,
        state_gain=k,
        prefilter=_prefilter(model, a, b, k, domain),
        closed_loop_poles=np.linalg.eigvals(a - b @ k),
        tuning={"poles [rad/s]": [complex(p) for p in poles]},
    )


def design_fsf_i(
    model: DesignModel,
    poles: Sequence[complex],
    *,
    domain: Domain = "continuous",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Full state feedback with integral action by pole placement on the augmented model.

    Parameters
    ----------
    model : DesignModel
    poles : sequence of complex, length 5
        Desired poles of the plant and the two integrators [rad/s].
    domain : {"continuous", "discrete"}
    sample_time : float
        Controller sample time [s].
    """
    _check_domain(domain, sample_time)
    a, b = augmented_model(model, domain, sample_time)
    target = _mapped(poles, domain, sample_time)
    if target.size != 5:
        raise ParameterError(f"FSF-I needs 5 poles (3 states, 2 integrators); got {target.size}")
    reference = np.vstack(
        [np.zeros((3, 2)), np.eye(2) * (1.0 if domain == "continuous" else sample_time)]
    )
    tracked = np.hstack([model.tracked, np.zeros((2, 2))])

    def overshoot(gain: np.ndarray) -> float:
        return _velocity_overshoot(a - b @ gain, reference, tracked, domain, sample_time)

    scale = np.concatenate([model.state_scale(), model.state_scale()[[0, 2]]])
    gain = _place(a, b, target, scale, overshoot)
    return ControllerDesign(
        name="fsf-i",
        model=model,
        domain=domain,
        sample_time=sample_time,
        state_gain=gain[:, :3],
        integral_gain=gain[:, 3:],
        closed_loop_poles=np.linalg.eigvals(a - b @ gain),
        tuning={"poles [rad/s]": [complex(p) for p in poles]},
    )


def _lq(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, domain: Domain
) -> tuple[np.ndarray, np.ndarray]:
    import control as ct

    gain, _, poles = (
        ct.lqr(a, b, q, r, method=RICCATI_SOLVER)
        if domain == "continuous"
        else ct.dlqr(a, b, q, r, method=RICCATI_SOLVER)
    )
    return np.asarray(gain), np.asarray(poles)


def _weights(q: ArrayLike, r: ArrayLike, states: int) -> tuple[np.ndarray, np.ndarray]:
    q_matrix = (
        np.diag(np.asarray(q, dtype=float)) if np.ndim(q) == 1 else np.asarray(q, dtype=float)
    )
    r_matrix = (
        np.diag(np.asarray(r, dtype=float)) if np.ndim(r) == 1 else np.asarray(r, dtype=float)
    )
    if q_matrix.shape != (states, states) or r_matrix.shape != (2, 2):
        raise ParameterError(f"weights need Q of {states} x {states} and R of 2 x 2")
    if np.any(np.linalg.eigvalsh(q_matrix) < 0) or np.any(np.linalg.eigvalsh(r_matrix) <= 0):
        raise ParameterError("Q must be positive semi-definite and R positive definite")
    return q_matrix, r_matrix


def design_lqr(
    model: DesignModel,
    q: ArrayLike,
    r: ArrayLike,
    *,
    domain: Domain = "continuous",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Linear quadratic regulator with the prefilter F.

    Parameters
    ----------
    model : DesignModel
    q : array_like, shape (3,) or (3, 3)
        State weights on ``[v, p_p, p_r]`` (SI units: (m/s)^-2, Pa^-2).
    r : array_like, shape (2,) or (2, 2)
        Input weights on ``[x_vp, x_vr]``.
    domain : {"continuous", "discrete"}
    sample_time : float
        Controller sample time [s].
    """
    _check_domain(domain, sample_time)
    q_matrix, r_matrix = _weights(q, r, 3)
    a, b = _plant(model, domain, sample_time)
    k, poles = _lq(a, b, q_matrix, r_matrix, domain)
    return ControllerDesign(
        name="lqr",
        model=model,
        domain=domain,
        sample_time=sample_time,
        state_gain=k,
        prefilter=_prefilter(model, a, b, k, domain),
        closed_loop_poles=poles,
        tuning={"Q": np.diag(q_matrix).tolist(), "R": np.diag(r_matrix).tolist()},
    )


def design_lqi(
    model: DesignModel,
    q: ArrayLike,
    r: ArrayLike,
    *,
    domain: Domain = "continuous",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Linear quadratic regulator with integral action, on the augmented model.

    Parameters
    ----------
    model : DesignModel
    q : array_like, shape (5,) or (5, 5)
        Weights on ``[v, p_p, p_r, x_i,v, x_i,p]`` (SI units).
    r : array_like, shape (2,) or (2, 2)
        Input weights.
    domain : {"continuous", "discrete"}
    sample_time : float
        Controller sample time [s].
    """
    _check_domain(domain, sample_time)
    q_matrix, r_matrix = _weights(q, r, 5)
    a, b = augmented_model(model, domain, sample_time)
    gain, poles = _lq(a, b, q_matrix, r_matrix, domain)
    return ControllerDesign(
        name="lqi",
        model=model,
        domain=domain,
        sample_time=sample_time,
        state_gain=gain[:, :3],
        integral_gain=gain[:, 3:],
        closed_loop_poles=poles,
        tuning={"Q": np.diag(q_matrix).tolist(), "R": np.diag(r_matrix).tolist()},
    )


def design_lqg_i(
    model: DesignModel,
    q: ArrayLike,
    r: ArrayLike,
    *,
    process_noise: ArrayLike,
    measurement_noise: ArrayLike,
    measured: Sequence[str] = ("v", "p_r"),
    domain: Domain = "continuous",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """LQI on the estimate of a steady-state Kalman filter.

    Parameters
    ----------
    model : DesignModel
    q, r : array_like
        LQI weights (see :func:`design_lqi`).
    process_noise : array_like, shape (3,)
        Intensities of white process noise on ``[dv/dt, dp_p/dt, dp_r/dt]``
        ((m/s^2)^2 s, (Pa/s)^2 s); the discrete design uses ``Q_n T``.
    measurement_noise : array_like, shape (m,)
        Intensities of the measurement noise of ``measured`` ((m/s)^2 s, Pa^2 s); the
        discrete design uses ``R_n / T``. Small values trust the measurements.
    measured : sequence of str
        The measured outputs the filter uses (default ``v`` and ``p_r``: p_p is estimated).
    domain : {"continuous", "discrete"}
    sample_time : float
        Controller sample time [s].
    """
    import control as ct

    base = design_lqi(model, q, r, domain=domain, sample_time=sample_time)
    unknown = [name for name in measured if name not in model.states]
    if unknown or not measured:
        raise ParameterError(f"measured outputs must be among {', '.join(model.states)}")
    c = np.array([[1.0 if state == name else 0.0 for state in model.states] for name in measured])
    q_noise = np.diag(np.asarray(process_noise, dtype=float))
    r_noise = np.diag(np.asarray(measurement_noise, dtype=float))
    if q_noise.shape != (3, 3) or r_noise.shape != (len(measured), len(measured)):
        raise ParameterError(
            "process_noise needs 3 entries and measurement_noise one per measured output"
        )
    if np.any(np.diag(q_noise) < 0) or np.any(np.diag(r_noise) <= 0):
        raise ParameterError("noise intensities must be >= 0 (process) and > 0 (measurement)")
    if domain == "continuous":
        observer, _, poles = ct.lqe(model.a, np.eye(3), c, q_noise, r_noise, method=RICCATI_SOLVER)
    else:
        a_d, _ = model.discrete(sample_time)
        observer, _, poles = ct.dlqe(
            a_d, np.eye(3), c, q_noise * sample_time, r_noise / sample_time, method=RICCATI_SOLVER
        )
    return ControllerDesign(
        name="lqg-i",
        model=model,
        domain=domain,
        sample_time=sample_time,
        state_gain=base.state_gain,
        integral_gain=base.integral_gain,
        observer_gain=np.asarray(observer),
        measured=tuple(measured),
        closed_loop_poles=base.closed_loop_poles,
        observer_poles=np.asarray(poles),
        tuning={
            **base.tuning,
            "process noise": np.asarray(process_noise, dtype=float).tolist(),
            "measurement noise": np.asarray(measurement_noise, dtype=float).tolist(),
            "measured": list(measured),
        },
    )
