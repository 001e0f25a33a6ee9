"""The plant's state equations (docs: *The model*), end stops and spools included, and Jacobian."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo.plant.components import (
    chamber_volumes,
    end_stop_slopes,
    piston_force,
    supplied_valve_flows,
    valve_flow_slopes,
    valve_flows,
    valve_openings,
)
from smismo.plant.constants import PlantConstants
from smismo.plant.fluid import bulk_modulus, bulk_modulus_parts, bulk_modulus_slope
from smismo.plant.laws import clip_unit, clip_unit_slope, overlap_slope, smooth_sign_slope

__all__ = [
    "derivatives",
    "flow_state_rates",
    "jacobian",
    "opening_slope",
    "spool_rates",
    "state_derivative",
    "state_jacobian",
    "state_rates",
    "supplied_state_rates",
]


@jit
def state_rates(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    f_ext: float,
    c: PlantConstants,
) -> tuple[float, float, float, float]:
    """Time derivatives of ``[x_p, v, p_p, p_r]`` at valve openings ``x_vp, x_vr``.

    The state equations of the docs' *The model* (with end stops): ``dx_p/dt = v``, ``m dv/dt``
    from :func:`piston_force`, ``dp/dt = beta_e / V (Q - A v)`` per chamber. Every path
    evaluates the plant through this function (:func:`derivatives` for one state
    vector, the batch kernel for many scenarios side by side).

    Both chambers' ``beta_e / V`` come from one division: with
    ``beta_e = N / D`` (:func:`~smismo.plant.fluid.bulk_modulus_parts`),
    ``1 / (D_p V_p D_r V_r)`` times the other chamber's ``D V``. The code is straight
    (selections between values, no library calls), the form a compiler vectorises.

    Parameters
    ----------
    x_p, v, p_p, p_r : float
        Position [m], velocity [m/s], chamber gauge pressures [Pa].
    x_vp, x_vr : float
        Effective valve openings [-] in [-1, 1] (:func:`valve_openings`).
    f_ext : float
        External force opposing positive motion [N].
    c : PlantConstants

    Returns
    -------
    tuple of float
        ``(dx_p/dt [m/s], dv/dt [m/s^2], dp_p/dt [Pa/s], dp_r/dt [Pa/s])``.
    """
    return supplied_state_rates(x_p, v, p_p, p_r, x_vp, x_vr, f_ext, c.supply_pressure, c)


@jit
def supplied_state_rates(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    f_ext: float,
    p_s: float,
    c: PlantConstants,
) -> tuple[float, float, float, float]:
    """:func:`state_rates` from a supply line at the gauge pressure ``p_s`` [Pa].

    A supply of its own (docs: *Supplies*) sets the line's pressure; :func:`state_rates`
    is this at the constant supply pressure of ``c``.
    """
    q_p, q_r = supplied_valve_flows(x_vp, x_vr, p_p, p_r, p_s, c)
    return flow_state_rates(x_p, v, p_p, p_r, q_p, q_r, f_ext, c)


@jit
def flow_state_rates(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    q_p: float,
    q_r: float,
    f_ext: float,
    c: PlantConstants,
) -> tuple[float, float, float, float]:
    """:func:`state_rates` at the valve flows ``q_p`` (in) and ``q_r`` (out) [m^3/s].

    For a caller that needs the flows besides (the machine's draw and power flows).
    """
    v_p, v_r = chamber_volumes(x_p, c)
    numerator_p, denominator_p = bulk_modulus_parts(p_p, c)
    numerator_r, denominator_r = bulk_modulus_parts(p_r, c)
    compliance_p = denominator_p * v_p
    compliance_r = denominator_r * v_r
    shared = 1.0 / (compliance_p * compliance_r)
    return (
        v,
        piston_force(x_p, v, p_p, p_r, f_ext, c) * c.inverse_mass,
        numerator_p * (q_p - c.piston_area * v) * (compliance_r * shared),
        numerator_r * (c.rod_area * v - q_r) * (compliance_p * shared),
    )


@jit
def spool_rates(
    position: float, speed: float, command: float, frequency: float, damping: float
) -> tuple[float, float]:
    """Derivatives of a spool's ``(position [-], speed [1/s])``: second order to the command.

    ``command`` [-] is clipped to [-1, 1]; ``frequency`` [rad/s], ``damping`` [-].
    """
    return (
        speed,
        frequency * frequency * (clip_unit(command) - position) - 2.0 * damping * frequency * speed,
    )


@jit_entry
def derivatives(
    state: NDArray[np.float64],
    command: NDArray[np.float64],
    f_ext: float,
    c: PlantConstants,
    out: NDArray[np.float64],
) -> None:
    """Write the time derivative of the plant state into ``out``.

    Parameters
    ----------
    state : ndarray, shape (4,) or (8,)
        ``[x_p, v, p_p, p_r]`` (+ spool states) in SI units.
    command : ndarray, shape (2,)
        Valve commands ``[x_vp, x_vr]`` [-], clipped to [-1, 1].
    f_ext : float
        External force opposing positive motion [N].
    c : PlantConstants
    out : ndarray, shape like ``state``
        Receives ``dx/dt``.
    """
    x_vp, x_vr = valve_openings(state, command, c)
    out[0], out[1], out[2], out[3] = state_rates(
        state[0], state[1], state[2], state[3], x_vp, x_vr, f_ext, c
    )
    if c.spool_dynamics:
        out[4], out[5] = spool_rates(
            state[4], state[5], command[0], c.piston_spool_frequency, c.piston_spool_damping
        )
        out[6], out[7] = spool_rates(
            state[6], state[7], command[1], c.rod_spool_frequency, c.rod_spool_damping
        )


@jit
def opening_slope(value: float, c: PlantConstants) -> float:
    """d(opening)/d(value) of a command or spool position: the clipping and the overlap."""
    return clip_unit_slope(value) * overlap_slope(clip_unit(value), c.dead_band)


@jit_entry
def jacobian(
    state: NDArray[np.float64],
    command: NDArray[np.float64],
    f_ext: float,
    c: PlantConstants,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    e: NDArray[np.float64],
) -> None:
    """Write the analytic Jacobians of :func:`derivatives` into ``a``, ``b`` and ``e``.

    Parameters
    ----------
    state : ndarray, shape (n,)
    command : ndarray, shape (2,)
    f_ext : float
    c : PlantConstants
    a : ndarray, shape (n, n)
        Receives d(dx/dt)/dx.
    b : ndarray, shape (n, 2)
        Receives d(dx/dt)/du.
    e : ndarray, shape (n,)
        Receives d(dx/dt)/dF_ext.

    Notes
    -----
    At a steady state the terms proportional to ``Q - A v`` (bulk-modulus slope and
    volume change) vanish, and this reduces to the A and B of the docs' *The linear model*.
    """
    a[:, :] = 0.0
    b[:, :] = 0.0
    e[:] = 0.0
    x_p, v, p_p, p_r = state[0], state[1], state[2], state[3]
    x_vp, x_vr = valve_openings(state, command, c)
    q_p, q_r = valve_flows(x_vp, x_vr, p_p, p_r, c)
    dq_p_dx, dq_p_dp, dq_r_dx, dq_r_dp = valve_flow_slopes(x_vp, x_vr, p_p, p_r, c)
    v_p, v_r = chamber_volumes(x_p, c)
    inside = 1.0 if 0.0 < x_p < c.stroke else 0.0
    stop_dx, stop_dv = end_stop_slopes(x_p, v, c)
    beta_p, beta_r = bulk_modulus(p_p, c), bulk_modulus(p_r, c)
    net_p = q_p - c.piston_area * v
    net_r = c.rod_area * v - q_r

    a[0, 1] = 1.0
    a[1, 0] = stop_dx / c.mass
    friction_dv = c.viscous_friction + c.coulomb_friction * smooth_sign_slope(
        v, c.friction_velocity
    )
    a[1, 1] = (stop_dv - friction_dv) / c.mass
    a[1, 2] = c.piston_area / c.mass
    a[1, 3] = -c.rod_area / c.mass
    e[1] = -1.0 / c.mass

    a[2, 0] = -beta_p * net_p * c.piston_area * inside / (v_p * v_p)
    a[2, 1] = -beta_p * c.piston_area / v_p
    a[2, 2] = (bulk_modulus_slope(p_p, c) * net_p + beta_p * dq_p_dp) / v_p
    a[3, 0] = beta_r * net_r * c.rod_area * inside / (v_r * v_r)
    a[3, 1] = beta_r * c.rod_area / v_r
    a[3, 3] = (bulk_modulus_slope(p_r, c) * net_r - beta_r * dq_r_dp) / v_r

    gain_p = beta_p / v_p * dq_p_dx
    gain_r = -beta_r / v_r * dq_r_dx
    if c.spool_dynamics:
        a[2, 4] = gain_p * opening_slope(state[4], c)
        a[3, 6] = gain_r * opening_slope(state[6], c)
        w_p, z_p = c.piston_spool_frequency, c.piston_spool_damping
        w_r, z_r = c.rod_spool_frequency, c.rod_spool_damping
        a[4, 5] = 1.0
        a[5, 4] = -w_p * w_p
        a[5, 5] = -2.0 * z_p * w_p
        a[6, 7] = 1.0
        a[7, 6] = -w_r * w_r
        a[7, 7] = -2.0 * z_r * w_r
        b[5, 0] = w_p * w_p * clip_unit_slope(command[0])
        b[7, 1] = w_r * w_r * clip_unit_slope(command[1])
    else:
        b[2, 0] = gain_p * opening_slope(command[0], c)
        b[3, 1] = gain_r * opening_slope(command[1], c)


def state_derivative(
    state: NDArray[np.float64], command: NDArray[np.float64], f_ext: float, c: PlantConstants
) -> NDArray[np.float64]:
    """Return ``dx/dt`` of the plant (allocating wrapper of :func:`derivatives`).

    Parameters
    ----------
    state : ndarray, shape (n,)
        Plant state in SI units.
    command : ndarray, shape (2,)
        Valve commands [-].
    f_ext : float
        External force [N].
    c : PlantConstants

    Returns
    -------
    ndarray, shape (n,)
        Time derivative of the state (SI units per second).
    """
    state = np.ascontiguousarray(state, dtype=np.float64)
    out = np.empty_like(state)
    derivatives(state, np.ascontiguousarray(command, dtype=np.float64), float(f_ext), c, out)
    return out


def state_jacobian(
    state: NDArray[np.float64], command: NDArray[np.float64], f_ext: float, c: PlantConstants
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Return the analytic Jacobians ``(A, B, E)`` of the plant (wrapper of :func:`jacobian`).

    Returns
    -------
    A : ndarray, shape (n, n)
        d(dx/dt)/dx.
    B : ndarray, shape (n, 2)
        d(dx/dt)/du.
    E : ndarray, shape (n,)
        d(dx/dt)/dF_ext.
    """
    state = np.ascontiguousarray(state, dtype=np.float64)
    n = state.shape[0]
    a, b, e = np.empty((n, n)), np.empty((n, 2)), np.empty(n)
    jacobian(state, np.ascontiguousarray(command, dtype=np.float64), float(f_ext), c, a, b, e)
    return a, b, e
