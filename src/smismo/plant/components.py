"""Component laws: chamber volumes, valve openings and flows, friction, end stops, force."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo._vecmath import larger, smaller
from smismo.plant.constants import PlantConstants
from smismo.plant.laws import (
    clip_unit,
    orifice_root,
    overlap,
    overlap_inverse,
    sign_law,
    signed_sqrt_inverse,
    signed_sqrt_slope,
)

__all__ = [
    "chamber_volumes",
    "clipped_openings",
    "command_for_opening",
    "end_stop_force",
    "end_stop_slopes",
    "friction_force",
    "line_flows",
    "openings_of",
    "piston_force",
    "piston_pressure_for_flow",
    "rod_pressure_for_flow",
    "supplied_valve_flow_slopes",
    "supplied_valve_flows",
    "valve_flow_slopes",
    "valve_flows",
    "valve_openings",
]


@jit
def chamber_volumes(x_p: float, c: PlantConstants) -> tuple[float, float]:
    """Chamber volumes (V_p, V_r) [m^3] at piston position ``x_p`` [m], clipped to the stroke."""
    x = smaller(larger(x_p, 0.0), c.stroke)
    return (
        c.dead_volume_piston + c.piston_area * x,
        c.dead_volume_rod + c.rod_area * (c.stroke - x),
    )


@jit
def valve_openings(
    state: NDArray[np.float64], command: NDArray[np.float64], c: PlantConstants
) -> tuple[float, float]:
    """Effective valve openings (x_vp, x_vr) [-] in [-1, 1].

    The clipped command, or with spool dynamics the clipped spool positions, through the
    spools' overlap (:func:`smismo.plant.laws.overlap`; none by default).
    """
    if c.spool_dynamics:
        return clipped_openings(state[4], state[6], c)
    return clipped_openings(command[0], command[1], c)


@jit
def clipped_openings(piston: float, rod: float, c: PlantConstants) -> tuple[float, float]:
    """Valve openings (x_vp, x_vr) [-]: commands or spool positions clipped to [-1, 1].

    The scalar form of :func:`valve_openings`: the arguments are the commands, or with
    spool dynamics the spool positions; the spools' dead band then applies.
    """
    return overlap(clip_unit(piston), c.dead_band), overlap(clip_unit(rod), c.dead_band)


@jit_entry
def openings_of(values: NDArray[np.float64], c: PlantConstants, out: NDArray[np.float64]) -> None:
    """:func:`clipped_openings` of each row of ``values`` (N, 2) into ``out`` (N, 2) [-]."""
    for k in range(values.shape[0]):
        out[k, 0], out[k, 1] = clipped_openings(values[k, 0], values[k, 1], c)


@jit
def command_for_opening(opening: float, towards_supply: bool, c: PlantConstants) -> float:
    """The command [-] that passes a nominal valve's flow at ``opening`` [-].

    The inverse of the valve effects (:attr:`PlantConstants.dead_band`, ``flow_asymmetry``)
    for a valve whose opening ``opening`` leads towards supply or towards tank: the same
    opening of an ideal valve, without effects.
    """
    factor = 1.0 + c.flow_asymmetry if towards_supply else 1.0 - c.flow_asymmetry
    return overlap_inverse(opening / factor, c.dead_band)


@jit
def _gains(x_vp: float, x_vr: float, c: PlantConstants) -> tuple[float, float]:
    """Flow gains of the two valves in their current directions [m^3/s/Pa^0.5].

    Towards supply ``1 + a``, towards tank ``1 - a`` times nominal: the piston valve
    opens to supply at positive openings, the rod valve at negative ones.
    """
    a = c.flow_asymmetry
    piston = c.piston_flow_gain * (1.0 + a if x_vp >= 0.0 else 1.0 - a)
    rod = c.rod_flow_gain * (1.0 - a if x_vr >= 0.0 else 1.0 + a)
    return piston, rod


@jit
def valve_flows(
    x_vp: float, x_vr: float, p_p: float, p_r: float, c: PlantConstants
) -> tuple[float, float]:
    """Valve flows (Q_p into the piston chamber, Q_r out of the rod chamber) [m^3/s].

    Parameters
    ----------
    x_vp, x_vr : float
        Valve openings [-] in [-1, 1]; the sign chooses the line (docs: *The model*, Valves).
    p_p, p_r : float
        Chamber gauge pressures [Pa].
    c : PlantConstants
    """
    return supplied_valve_flows(x_vp, x_vr, p_p, p_r, c.supply_pressure, c)


@jit
def supplied_valve_flows(
    x_vp: float, x_vr: float, p_p: float, p_r: float, p_s: float, c: PlantConstants
) -> tuple[float, float]:
    """:func:`valve_flows` [m^3/s] from a supply line at the gauge pressure ``p_s`` [Pa].

    A supply of its own (docs: *Supplies*) sets the line's pressure; :func:`valve_flows`
    is this at the constant supply pressure of ``c``.
    """
    k_p, k_r = _gains(x_vp, x_vr, c)
    drop_p = p_s - p_p if x_vp >= 0.0 else p_p - c.tank_pressure
    drop_r = p_r - c.tank_pressure if x_vr >= 0.0 else p_s - p_r
    width, root, inverse = c.laminar_pressure, c.root_laminar, c.inverse_laminar
    return (
        k_p * x_vp * orifice_root(drop_p, width, root, inverse),
        k_r * x_vr * orifice_root(drop_r, width, root, inverse),
    )


@jit
def line_flows(q_p: float, q_r: float, x_vp: float, x_vr: float) -> tuple[float, float]:
    """The flows [m^3/s] the valves draw from the supply line and pass into the tank line.

    From the valve flows ``q_p`` (into the piston chamber) and ``q_r`` (out of the rod
    chamber) at openings ``x_vp, x_vr`` [-], whose signs choose each valve's line;
    negative: the other way (a chamber above the supply pushing oil into its line).
    """
    piston_from_supply = x_vp >= 0.0
    rod_to_tank = x_vr >= 0.0
    supply_flow = (q_p if piston_from_supply else 0.0) + (0.0 if rod_to_tank else -q_r)
    tank_flow = (0.0 if piston_from_supply else -q_p) + (q_r if rod_to_tank else 0.0)
    return supply_flow, tank_flow


@jit
def piston_pressure_for_flow(x_vp: float, q_p: float, c: PlantConstants) -> float:
    """The piston-side pressure p_p [Pa] at which opening ``x_vp`` passes flow ``q_p`` [m^3/s].

    The inverse of :func:`valve_flows` in the pressure; ``x_vp`` must not be zero.
    """
    root = q_p / (_gains(x_vp, 0.0, c)[0] * x_vp)
    if x_vp >= 0.0:
        return c.supply_pressure - signed_sqrt_inverse(root, c.laminar_pressure)
    return c.tank_pressure + signed_sqrt_inverse(root, c.laminar_pressure)


@jit
def rod_pressure_for_flow(x_vr: float, q_r: float, c: PlantConstants) -> float:
    """The rod-side pressure p_r [Pa] at which opening ``x_vr`` passes flow ``q_r`` [m^3/s].

    The inverse of :func:`valve_flows` in the pressure; ``x_vr`` must not be zero.
    """
    root = q_r / (_gains(0.0, x_vr, c)[1] * x_vr)
    if x_vr >= 0.0:
        return c.tank_pressure + signed_sqrt_inverse(root, c.laminar_pressure)
    return c.supply_pressure - signed_sqrt_inverse(root, c.laminar_pressure)


@jit
def valve_flow_slopes(
    x_vp: float, x_vr: float, p_p: float, p_r: float, c: PlantConstants
) -> tuple[float, float, float, float]:
    """Partial derivatives (dQ_p/dx_vp, dQ_p/dp_p, dQ_r/dx_vr, dQ_r/dp_r) of the flows."""
    return supplied_valve_flow_slopes(x_vp, x_vr, p_p, p_r, c.supply_pressure, c)


@jit
def supplied_valve_flow_slopes(
    x_vp: float, x_vr: float, p_p: float, p_r: float, p_s: float, c: PlantConstants
) -> tuple[float, float, float, float]:
    """:func:`valve_flow_slopes` from a supply line at the gauge pressure ``p_s`` [Pa]."""
    width, root, inverse = c.laminar_pressure, c.root_laminar, c.inverse_laminar
    k_p, k_r = _gains(x_vp, x_vr, c)
    drop_p = p_s - p_p if x_vp >= 0.0 else p_p - c.tank_pressure
    drop_r = p_r - c.tank_pressure if x_vr >= 0.0 else p_s - p_r
    # d(drop)/dp is -1 towards supply, +1 towards tank (straight-line code: vectorised)
    toward_p = -k_p if x_vp >= 0.0 else k_p
    toward_r = k_r if x_vr >= 0.0 else -k_r
    return (
        k_p * orifice_root(drop_p, width, root, inverse),
        toward_p * x_vp * signed_sqrt_slope(drop_p, width),
        k_r * orifice_root(drop_r, width, root, inverse),
        toward_r * x_vr * signed_sqrt_slope(drop_r, width),
    )


@jit
def friction_force(v: float, c: PlantConstants) -> float:
    """Viscous and (smoothed) Coulomb friction opposing the motion, B_v v + F_c sign(v) [N]."""
    sign = sign_law(v, c.friction_velocity, c.inverse_friction_velocity)
    return c.viscous_friction * v + c.coulomb_friction * sign


@jit
def end_stop_force(x_p: float, v: float, c: PlantConstants) -> float:
    """Contact force of the end stops on the piston [N]: zero inside the stroke."""
    if x_p < 0.0:
        push = c.end_stop_stiffness * (-x_p) - c.end_stop_damping * v
        return larger(push, 0.0)
    if x_p > c.stroke:
        push = c.end_stop_stiffness * (x_p - c.stroke) + c.end_stop_damping * v
        return -larger(push, 0.0)
    return 0.0


@jit
def end_stop_slopes(x_p: float, v: float, c: PlantConstants) -> tuple[float, float]:
    """Derivatives (dF/dx_p, dF/dv) of :func:`end_stop_force`."""
    if end_stop_force(x_p, v, c) != 0.0:
        return -c.end_stop_stiffness, -c.end_stop_damping
    return 0.0, 0.0


@jit
def piston_force(
    x_p: float, v: float, p_p: float, p_r: float, f_ext: float, c: PlantConstants
) -> float:
    """Net force on the moving mass, m dv/dt [N] (docs: *The model*, Motion).

    ``A_p p_p - A_r p_r - B_v v - F_c sign(v) - F_ext - m g sin(inclination) + F_stop``.
    """
    return (
        c.piston_area * p_p
        - c.rod_area * p_r
        - friction_force(v, c)
        - f_ext
        - c.weight_force
        + end_stop_force(x_p, v, c)
    )
