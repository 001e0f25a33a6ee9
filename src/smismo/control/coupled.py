"""Coupled metering: one spool per axis, its meter-in and meter-out edges tied (a 4/3 valve).

The standard valve of a load-sensing machine meters both chambers with one spool: the
piston side opens to supply as the rod side opens to tank, by the same amount. Here that
is both valves of the SMISMO axis taking one command, ``x_vp = x_vr = u``, so the rod
pressure is no longer the controller's: it follows from the flows. The baseline
controller is an LQI on the velocity alone: a discrete LQR of the design model with the
tied input ``b_u = B [1, 1]^T`` and the integral of the velocity error, weighted as the
thesis' LQI weights the velocity's integral. It is designed at the coupled valve's own
steady state, where both openings are equal (:func:`coupled_operating_point`).
"""

from __future__ import annotations

import dataclasses
import math

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from smismo.control.controller import DEFAULT_TRACKING_TIME
from smismo.control.model import design_model
from smismo.control.presets import LQI_WEIGHTS
from smismo.control.realisation import Realisation
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, RICCATI_SOLVER, ControllerDesign
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import OperatingPoint, steady_state

__all__ = ["COUPLED_SUFFIX", "coupled_lqi", "coupled_operating_point"]

COUPLED_SUFFIX = "-coupled"
"""Added to the law's name: ``lqi-coupled``."""


def coupled_operating_point(
    system: SystemParameters, condition: OperatingCondition
) -> OperatingPoint:
    """The steady state at the condition's velocity with both openings equal.

    The opening ``u`` with ``steady_state(openings=(u, u))`` moving at the condition's
    velocity against its load, at its position (the rod pressure follows).

    Raises
    ------
    UnreachableOperatingPoint
        If no opening in (0, 1] holds the velocity against the load.
    """
    velocity = condition.velocity
    if velocity == 0.0:
        raise ParameterError("a coupled valve is designed at a motion: velocity = 0 m/s")
    sign = 1.0 if velocity > 0.0 else -1.0

    def state(opening: float) -> OperatingPoint:
        return steady_state(
            system, openings=(sign * opening, sign * opening),
            external_force=condition.external_force, position=condition.position,
        )  # fmt: skip

    def missing(opening: float) -> float:
        try:
            return abs(state(opening).velocity) - abs(velocity)
        except UnreachableOperatingPoint:
            return -abs(velocity)  # the load holds the valve: too little opening

    if missing(1.0) < 0.0:
        raise UnreachableOperatingPoint(
            f"a coupled valve does not hold v = {velocity:g} m/s against "
            f"{condition.external_force:g} N: its full opening is too little",
            quantity="x_v", value=math.inf, limit=1.0,
        )  # fmt: skip
    opening = brentq(missing, 1e-6, 1.0, xtol=1e-12, rtol=1e-12)
    return state(opening)


def coupled_lqi(
    system: SystemParameters,
    condition: OperatingCondition,
    *,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
    integral_weight: float = LQI_WEIGHTS[0][3],
    input_weight: float = LQI_WEIGHTS[1][0],
) -> Realisation:
    """The coupled valve's LQI (module notes) as a realisation the kernels run.

    Parameters
    ----------
    system : SystemParameters
        Mounted as the axis will run.
    condition : OperatingCondition
        The design speed, load and position (its rod pressure is not used: the coupled
        valve's own follows).
    sample_time : float
        [s].
    anti_windup, tracking_time
        Back-calculation of the integrator, as for :func:`smismo.control.realise`.
    integral_weight, input_weight : float
        Q on the velocity error's integral [(m)^-2] and R on the tied command [-].
    """
    import control as ct

    op = coupled_operating_point(system, condition)
    model = design_model(op)
    a_d, b_d = model.discrete(sample_time)
    tied = b_d @ np.ones(2)
    a_aug = np.block([[a_d, np.zeros((3, 1))], [-sample_time * model.tracked[:1], np.eye(1)]])
    b_aug = np.concatenate([tied, [0.0]])[:, None]
    q = np.diag([0.0, 0.0, 0.0, integral_weight])
    gain, _, poles = ct.dlqr(a_aug, b_aug, q, np.array([[input_weight]]), method=RICCATI_SOLVER)
    k, k_i = np.asarray(gain)[0, :3], float(np.asarray(gain)[0, 3])
    design = ControllerDesign(
        name="lqi",
        model=model,
        domain="discrete",
        sample_time=sample_time,
        state_gain=np.vstack([k, k]),
        integral_gain=np.array([[k_i, 0.0], [k_i, 0.0]]),
        closed_loop_poles=np.asarray(poles),
        tuning={"Q": [0.0, 0.0, 0.0, integral_weight], "R": [input_weight], "valve": "4/3"},
    )
    return _realised(design, k, k_i, anti_windup, float(tracking_time))


def _realised(
    design: ControllerDesign,
    k: NDArray[np.float64],
    k_i: float,
    anti_windup: bool,
    tracking_time: float,
) -> Realisation:
    """``z <- z + T (v_ref - v)``, ``u = u_0 - [k; k] dy - [k_i; k_i] z`` (one state)."""
    if not tracking_time > 0.0:
        raise ParameterError(
            f"tracking_time = {tracking_time:g} s is out of range: allowed (0, inf)"
        )
    t = design.sample_time
    e = np.zeros((1, 2))
    if anti_windup:  # back-calculation onto the one integrator, each valve's half
        e[0, :] = -(t / tracking_time) / (2.0 * k_i)
    estimate = np.zeros((3, 6))
    estimate[:, 1:4] = np.eye(3)
    measurement, reference, command = design.model.offsets()
    realised = Realisation(
        name="lqi",
        sample_time=t,
        a=np.eye(1),
        b=np.array([[-t, 0.0, 0.0, t, 0.0]]),
        c=np.array([[-k_i], [-k_i]]),
        d=np.hstack([-np.vstack([k, k]), np.zeros((2, 2))]),
        e=e,
        measurement_offset=measurement,
        reference_offset=reference,
        command_offset=command,
        estimate=estimate,
        anti_windup=anti_windup,
        design=design,
        tracking_time=tracking_time,
    )
    return dataclasses.replace(realised, name="lqi" + COUPLED_SUFFIX)
