"""H-infinity mixed-sensitivity control of ``[v, p_r]`` (beyond the thesis).

The controller ``K(s)`` acts on the tracking errors ``e = r - [v, p_r]`` and commands both
valves, ``u = K e``. It is the suboptimal H-infinity controller (SLICOT ``SB10AD`` through
slycot) of the generalised plant with the exogenous inputs ``[r, d]`` and the weighted
outputs

    z_1 = W_1 S r - W_1 S G W_d d        (tracking error: performance)
    z_2 = W_2 K S r - ...                (valve effort: bandwidth, noise)

where ``d`` is a disturbance at the valve inputs. Its weights, on signals scaled so that
1 is a velocity error of the operating velocity (at least 1 mm/s), a rod-pressure error of
10 bar and a full valve opening:

- ``W_1 = diag((s / M + w_b) / (s + w_b A))``: ``|S| <= 1 / |W_1|``, i.e. both loops
  are faster than ``w_b = 10 rad/s``, their sensitivity peaks below ``M = 2`` (6 dB) and
  their steady-state error is below ``A = 1e-4`` of the reference (near-integral action).
  With the optimal ``gamma`` near 0.6 the loops come out faster than asked: the velocity's
  time constant is about 0.03 s (the thesis' LQI: 0.05 s).
- ``W_2 = 0.1 I``: ``|K S| <= 10``: a full opening for a tenth of the scaled error,
  which keeps the measurement noise from reaching the valves.
- ``W_d = 0.3 I``: a 30 % valve disturbance. Without it the mixed-sensitivity
  optimum cancels the plant's lightly damped piston-mass poles (about -3.7 +- 52 j
  rad/s) with controller zeros: the references are tracked but a load step rings for a
  second. Weighting ``S G`` makes the controller damp that mode.

The optimal ``gamma`` is found first; the controller is then computed at ``1.1 gamma``,
since controllers at the optimum have poles far beyond the 1 kHz sample rate (above
10^9 rad/s here). The design runs on the model with its states scaled to
characteristic magnitudes (pressures of 10^7 Pa otherwise break the Riccati solutions).
``realise`` discretises ``K`` with the bilinear (Tustin) transform; with
``anti_windup=True`` it drives the controller's states with the applied commands
(observer form), since ``K`` has near-integrators but no integrators to back-calculate.

slycot is the ``[robust]`` extra: ``pip install 'smismo[robust]'``.

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> from smismo.control import design_model
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> designed = design_hinf(design_model(op))
>>> designed.feedback.nstates, bool(designed.tuning["gamma"] < 1.0)
(5, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.control.model import DesignModel
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, ControllerDesign
from smismo.errors import ParameterError, SmismoError
from smismo.units import BAR

if TYPE_CHECKING:
    import control as ct

__all__ = ["MixedSensitivityWeights", "design_hinf"]

_PRESSURE_SCALE = 10.0 * BAR
"""Rod-pressure error [Pa] counted as 1 in the scaled design."""
_MIN_VELOCITY_SCALE = 1.0e-3
"""Smallest velocity error [m/s] counted as 1 (for operating points near standstill)."""


@dataclass(frozen=True, kw_only=True, slots=True)
class MixedSensitivityWeights:
    """Weights of the mixed-sensitivity problem (see the module notes).

    Attributes
    ----------
    bandwidth : tuple of float
        ``w_b`` of the velocity and rod-pressure loops [rad/s], > 0.
    sensitivity_peak : float
        ``M``, the allowed peak of ``|S|`` at high frequency [-], > 1.
    steady_state_error : float
        ``A``, the allowed ``|S(0)|`` [-], in (0, 1).
    effort : float
        ``W_2``, weight on the scaled valve commands [-], > 0.
    input_disturbance : float
        ``W_d``, size of the valve disturbance [-], >= 0.
    headroom : float
        Ratio of the ``gamma`` the controller is computed at to the optimal one [-], > 1.
    """

    bandwidth: tuple[float, float] = (10.0, 10.0)
    sensitivity_peak: float = 2.0
    steady_state_error: float = 1.0e-4
    effort: float = 0.1
    input_disturbance: float = 0.3
    headroom: float = 1.1

    def __post_init__(self) -> None:
        if len(self.bandwidth) != 2 or not all(w > 0.0 for w in self.bandwidth):
            raise ParameterError(
                f"bandwidth = {self.bandwidth} rad/s: needs two values in (0, inf)"
            )
        checks = (
            ("sensitivity_peak", self.sensitivity_peak, 1.0, math.inf, "(1, inf)"),
            ("steady_state_error", self.steady_state_error, 0.0, 1.0, "(0, 1)"),
            ("effort", self.effort, 0.0, math.inf, "(0, inf)"),
            ("headroom", self.headroom, 1.0, math.inf, "(1, inf)"),
        )
        for name, value, low, high, allowed in checks:
            if not low < value < high:
                raise ParameterError(f"{name} = {value:g} is out of range: allowed {allowed}")
        if not self.input_disturbance >= 0.0:
            raise ParameterError(
                f"input_disturbance = {self.input_disturbance:g} is out of range: allowed [0, inf)"
            )

    def performance(self) -> ct.StateSpace:
        """``W_1``, diagonal, on the scaled tracking errors."""
        import control as ct

        m, a = self.sensitivity_peak, self.steady_state_error
        channels = [ct.ss(ct.tf([1.0 / m, w], [1.0, w * a])) for w in self.bandwidth]
        return ct.append(*channels)


def _sb10ad() -> object:
    try:
        from slycot import sb10ad
    except ImportError:  # pragma: no cover - slycot is in the [robust] extra
        raise SmismoError(
            "H-infinity synthesis needs slycot: pip install 'smismo[robust]'"
        ) from None
    return sb10ad


def _generalised_plant(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    c: NDArray[np.float64],
    weights: MixedSensitivityWeights,
) -> ct.StateSpace:
    """States ``[x, x_W1]``; inputs ``[r, d, u]``; outputs ``[z_1, z_2, e]``."""
    import control as ct

    w1 = weights.performance()
    n_w = w1.nstates
    a_w, b_w, c_w, d_w = (np.asarray(m) for m in (w1.A, w1.B, w1.C, w1.D))
    zeros = np.zeros
    disturbance = weights.input_disturbance * b
    state = np.block([[a, zeros((3, n_w))], [-b_w @ c, a_w]])
    inputs = np.block([[zeros((3, 2)), disturbance, b], [b_w, zeros((n_w, 2)), zeros((n_w, 2))]])
    outputs = np.block([[-d_w @ c, c_w], [zeros((2, 3 + n_w))], [-c, zeros((2, n_w))]])
    feedthrough = np.block(
        [
            [d_w, zeros((2, 4))],
            [zeros((2, 4)), weights.effort * np.eye(2)],
            [np.eye(2), zeros((2, 4))],
        ]
    )
    return ct.ss(state, inputs, outputs, feedthrough)


def design_hinf(
    model: DesignModel,
    weights: MixedSensitivityWeights | None = None,
    *,
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """H-infinity mixed-sensitivity controller on the tracking errors of ``[v, p_r]``.

    Parameters
    ----------
    model : DesignModel
    weights : MixedSensitivityWeights, optional
        The defaults of the module notes.
    sample_time : float
        Controller sample time [s]; the controller is designed in continuous time and
        discretised by :func:`smismo.control.realise`.

    Returns
    -------
    ControllerDesign
        With ``feedback`` the continuous ``K(s)`` from the errors (SI units) to the
        commands; ``tuning`` holds the weights, the optimal and the used ``gamma``.

    Raises
    ------
    ParameterError
        If no stabilising controller meets the weights.
    """
    import control as ct

    if not sample_time > 0.0:
        raise ParameterError(f"sample_time = {sample_time:g} s is out of range: allowed (0, inf)")
    chosen = MixedSensitivityWeights() if weights is None else weights
    sb10ad = _sb10ad()
    state_scale = np.diag(model.state_scale())
    velocity_scale = max(abs(model.operating_point.velocity), _MIN_VELOCITY_SCALE)
    output_scale = np.diag([1.0 / velocity_scale, 1.0 / _PRESSURE_SCALE])
    a = np.asarray(np.linalg.solve(state_scale, model.a @ state_scale), dtype=np.float64)
    b = np.asarray(np.linalg.solve(state_scale, model.b), dtype=np.float64)
    c = output_scale @ model.tracked @ state_scale
    plant = _generalised_plant(a, b, c, chosen)
    sizes = (plant.nstates, plant.ninputs, plant.noutputs, 2, 2)
    matrices = (plant.A, plant.B, plant.C, plant.D)
    try:
        optimal = float(sb10ad(*sizes, 1e6, *matrices, job=3)[0])  # type: ignore[operator]
        gamma = chosen.headroom * optimal
        solution = sb10ad(*sizes, gamma, *matrices, job=4)  # type: ignore[operator]
    except Exception as error:  # slycot raises its own arithmetic and value errors
        raise ParameterError(f"H-infinity synthesis failed for these weights: {error}") from None
    a_k, b_k, c_k, d_k = (np.asarray(m) for m in solution[1:5])
    controller = ct.ss(a_k, b_k @ output_scale, c_k, d_k @ output_scale)
    loop = ct.feedback(ct.ss(model.a, model.b, model.tracked, 0) * controller, np.eye(2))
    poles = np.asarray(loop.poles())
    if np.any(poles.real >= 0.0):
        raise ParameterError("H-infinity synthesis returned a loop that is not stable")
    return ControllerDesign(
        name="hinf",
        model=model,
        domain="continuous",
        sample_time=sample_time,
        feedback=controller,
        measured=("v", "p_r"),
        closed_loop_poles=poles,
        tuning={
            "bandwidth [rad/s]": list(chosen.bandwidth),
            "sensitivity peak M": chosen.sensitivity_peak,
            "steady-state error A": chosen.steady_state_error,
            "effort weight": chosen.effort,
            "input disturbance weight": chosen.input_disturbance,
            "scales [m/s, Pa]": [velocity_scale, _PRESSURE_SCALE],
            "optimal gamma": optimal,
            "gamma": gamma,
        },
    )
