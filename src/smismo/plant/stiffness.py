"""How fast the plant can move: bounds of its eigenvalues, for sizing fixed integrator steps."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._vecmath import larger
from smismo.plant.components import chamber_volumes, supplied_valve_flow_slopes, valve_openings
from smismo.plant.constants import PlantConstants
from smismo.plant.laws import smooth_sign_slope

__all__ = ["fastest_rate", "local_rate", "rate_bound", "supplied_rate_bound"]


@jit_entry
def local_rate(
    state: NDArray[np.float64], command: NDArray[np.float64], c: PlantConstants
) -> float:
    """Bound of the plant's fastest eigenvalue magnitude near ``state`` [1/s].

    The largest of the chambers' pressure rates ``beta / V * k_v |x_v| ds/d(dp)`` (the
    diagonal of the Jacobian), the hydraulic natural frequency
    ``sqrt((beta_p A_p^2 / V_p + beta_r A_r^2 / V_r) / m)``, the friction rate
    ``(B_v + F_c dsign/dv) / m``, the end stops while in contact, and the spools; with
    ``beta_0`` for both bulk moduli (``beta_e <= beta_0``: an upper bound, and cheap). A
    fixed-step integrator sizes its next steps with it.
    """
    x_vp, x_vr = valve_openings(state, command, c)
    return rate_bound(state[0], state[1], state[2], state[3], x_vp, x_vr, c)


@jit
def rate_bound(
    x_p: float, v: float, p_p: float, p_r: float, x_vp: float, x_vr: float, c: PlantConstants
) -> float:
    """:func:`local_rate` [1/s] from the state's scalars and the valve openings [-]."""
    return supplied_rate_bound(x_p, v, p_p, p_r, x_vp, x_vr, c.supply_pressure, c)


@jit
def supplied_rate_bound(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    p_s: float,
    c: PlantConstants,
) -> float:
    """:func:`rate_bound` [1/s] from a supply line at the gauge pressure ``p_s`` [Pa]."""
    v_p, v_r = chamber_volumes(x_p, c)
    beta_p = beta_r = c.bulk_modulus
    _, dq_p_dp, _, dq_r_dp = supplied_valve_flow_slopes(x_vp, x_vr, p_p, p_r, p_s, c)
    rate = larger(beta_p / v_p * abs(dq_p_dp), beta_r / v_r * abs(dq_r_dp))
    stiffness = beta_p * c.piston_area**2 / v_p + beta_r * c.rod_area**2 / v_r
    rate = larger(rate, math.sqrt(stiffness * c.inverse_mass))
    friction = c.viscous_friction + c.coulomb_friction * smooth_sign_slope(v, c.friction_velocity)
    rate = larger(rate, friction * c.inverse_mass)
    # straight-line code (each choice a selection): vectorised across lanes
    contact = math.sqrt(c.end_stop_stiffness / c.mass) + c.end_stop_damping / c.mass
    rate = larger(rate, contact) if x_p < 0.0 or x_p > c.stroke else rate
    spools = larger(
        c.piston_spool_frequency * (1.0 + c.piston_spool_damping),
        c.rod_spool_frequency * (1.0 + c.rod_spool_damping),
    )
    return larger(rate, spools) if c.spool_dynamics else rate


def fastest_rate(c: PlantConstants) -> float:
    """Upper bound of the plant's fastest eigenvalue magnitude over its domain [1/s].

    The largest of: the pressure rate of a chamber at its dead volume inside the laminar
    region of a fully open valve (``beta_0 / V_0 * k_v * 5 / (4 sqrt(dp_l))``), the
    hydraulic natural frequency at the cap end with ``beta_0``, the end-stop contact
    (``sqrt(k / m)``, ``c / m``) and, with spool dynamics, the spools. Fixed-step
    integrators size their steps with it.
    """
    laminar = 1.25 / math.sqrt(c.laminar_pressure)
    rates = [
        c.bulk_modulus / c.dead_volume_piston * c.piston_flow_gain * laminar,
        c.bulk_modulus / c.dead_volume_rod * c.rod_flow_gain * laminar,
        math.sqrt(c.bulk_modulus * c.piston_area**2 / (c.dead_volume_piston * c.mass)),
        math.sqrt(c.end_stop_stiffness / c.mass),
        c.end_stop_damping / c.mass,
    ]
    if c.spool_dynamics:
        for omega, zeta in (
            (c.piston_spool_frequency, c.piston_spool_damping),
            (c.rod_spool_frequency, c.rod_spool_damping),
        ):
            rates += [omega, 2.0 * zeta * omega]
    return max(rates)
