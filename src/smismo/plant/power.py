"""Instantaneous power flows of the plant: where the pump's power goes, term by term.

The flows close exactly at every instant:

    pump - supply_return - tank_return + tank_supply
        = piston_valve_loss + rod_valve_loss + piston_compression + rod_compression
          + mechanical_work + friction_loss + gravity_work + end_stop_work + d(m v^2 / 2)/dt

(each valve delivers to its chamber the power its source line gives less its throttling
loss; each chamber turns it into compression of its oil and work on the piston; the piston
into work on the load, friction, height, the end stops and kinetic energy). Integrated
over a run's samples, what is left of this balance is the integration's error.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit
from smismo._vecmath import larger
from smismo.plant.components import (
    end_stop_force,
    friction_force,
    line_flows,
    supplied_valve_flows,
)
from smismo.plant.constants import PlantConstants

__all__ = [
    "POWER_FLOWS",
    "flow_power_flows",
    "power_flows",
    "power_flows_at",
    "supplied_power_flows",
]

POWER_FLOWS = (
    "pump",
    "tank_return",
    "piston_valve_loss",
    "rod_valve_loss",
    "mechanical_work",
    "friction_loss",
    "gravity_work",
    "supply_return",
    "tank_supply",
    "piston_compression",
    "rod_compression",
    "end_stop_work",
)
"""Names of the power flows [W], in the order :func:`power_flows` returns them (and of the
energies [J] integrated from them)."""

Flows = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


@jit
def power_flows(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    f_ext: float,
    c: PlantConstants,
) -> Flows:
    """Instantaneous power flows [W] of the plant (:data:`POWER_FLOWS`, module notes).

    Parameters
    ----------
    x_p, v, p_p, p_r : float
        Position [m], velocity [m/s] and chamber gauge pressures [Pa].
    x_vp, x_vr : float
        Valve openings [-].
    f_ext : float
        External force [N].
    c : PlantConstants

    Returns
    -------
    tuple of float
        The pump's ``p_s max(Q_s, 0)`` with Q_s the flow drawn from the supply line,
        ``p_t max(Q_t, 0)`` into the tank line, the throttling losses ``|Q dp|`` of each
        valve, ``F_ext v``, the friction's ``F v``, ``m g sin(inclination) v``; then what
        flows back into the supply line ``p_s max(-Q_s, 0)`` and out of the tank line
        ``p_t max(-Q_t, 0)``, the compression power ``p (Q - A v)`` of each chamber and
        the power into the end stops ``-F_stop v``.
    """
    return supplied_power_flows(x_p, v, p_p, p_r, x_vp, x_vr, f_ext, c.supply_pressure, c)


@jit
def supplied_power_flows(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    f_ext: float,
    p_s: float,
    c: PlantConstants,
) -> Flows:
    """:func:`power_flows` [W] from a supply line at the gauge pressure ``p_s`` [Pa]."""
    q_p, q_r = supplied_valve_flows(x_vp, x_vr, p_p, p_r, p_s, c)
    return flow_power_flows(x_p, v, p_p, p_r, x_vp, x_vr, q_p, q_r, f_ext, p_s, c)


@jit
def flow_power_flows(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    q_p: float,
    q_r: float,
    f_ext: float,
    p_s: float,
    c: PlantConstants,
) -> Flows:
    """:func:`supplied_power_flows` [W] at the valve flows ``q_p, q_r`` [m^3/s]."""
    supply_flow, tank_flow = line_flows(q_p, q_r, x_vp, x_vr)
    piston_from_supply = x_vp >= 0.0
    rod_to_tank = x_vr >= 0.0
    piston_drop = p_s - p_p if piston_from_supply else p_p - c.tank_pressure
    rod_drop = p_r - c.tank_pressure if rod_to_tank else p_s - p_r
    return (
        p_s * larger(supply_flow, 0.0),
        c.tank_pressure * larger(tank_flow, 0.0),
        abs(q_p * piston_drop),
        abs(q_r * rod_drop),
        f_ext * v,
        friction_force(v, c) * v,
        c.weight_force * v,
        p_s * larger(-supply_flow, 0.0),
        c.tank_pressure * larger(-tank_flow, 0.0),
        p_p * (q_p - c.piston_area * v),
        p_r * (c.rod_area * v - q_r),
        -end_stop_force(x_p, v, c) * v,
    )


@jit
def power_flows_at(
    state: NDArray[np.float64], x_vp: float, x_vr: float, f_ext: float, c: PlantConstants
) -> Flows:
    """:func:`power_flows` [W] at a plant state vector ``state`` (SI units)."""
    return power_flows(state[0], state[1], state[2], state[3], x_vp, x_vr, f_ext, c)
