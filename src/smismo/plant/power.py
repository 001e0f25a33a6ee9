"""Instantaneous power flows of the plant: pump, tank return, throttling, load, friction."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit
from smismo.plant.components import friction_force, valve_flows
from smismo.plant.constants import PlantConstants

__all__ = ["POWER_FLOWS", "power_flows", "power_flows_at"]

POWER_FLOWS = (
    "pump",
    "tank_return",
    "piston_valve_loss",
    "rod_valve_loss",
    "mechanical_work",
    "friction_loss",
    "gravity_work",
)
"""Names of the power flows [W], in the order :func:`power_flows` returns them (and of the
energies [J] integrated from them)."""


@jit
def power_flows(
    v: float, p_p: float, p_r: float, x_vp: float, x_vr: float, f_ext: float, c: PlantConstants
) -> tuple[float, float, float, float, float, float, float]:
    """Instantaneous power flows [W] at velocity ``v`` [m/s], pressures ``p_p, p_r`` [Pa].

    Parameters
    ----------
    v, p_p, p_r : float
        Velocity [m/s] and chamber gauge pressures [Pa].
    x_vp, x_vr : float
        Valve openings [-].
    f_ext : float
        External force [N].
    c : PlantConstants

    Returns
    -------
    tuple of float
        ``(pump, tank_return, piston_valve_loss, rod_valve_loss, work_on_load,
        friction_loss, gravity_work)``: the pump's ``p_s max(Q_s, 0)`` with Q_s the flow
        drawn from the supply line, ``p_t max(Q_t, 0)`` into the tank line, the throttling
        losses ``|Q dp|`` of each valve, ``F_ext v``, the friction's ``F v`` and
        ``m g sin(inclination) v``.
    """
    q_p, q_r = valve_flows(x_vp, x_vr, p_p, p_r, c)
    piston_from_supply = x_vp >= 0.0
    rod_to_tank = x_vr >= 0.0
    supply_flow = (q_p if piston_from_supply else 0.0) + (0.0 if rod_to_tank else -q_r)
    tank_flow = (0.0 if piston_from_supply else -q_p) + (q_r if rod_to_tank else 0.0)
    piston_drop = c.supply_pressure - p_p if piston_from_supply else p_p - c.tank_pressure
    rod_drop = p_r - c.tank_pressure if rod_to_tank else c.supply_pressure - p_r
    return (
        c.supply_pressure * max(supply_flow, 0.0),
        c.tank_pressure * max(tank_flow, 0.0),
        abs(q_p * piston_drop),
        abs(q_r * rod_drop),
        f_ext * v,
        friction_force(v, c) * v,
        c.weight_force * v,
    )


@jit
def power_flows_at(
    state: NDArray[np.float64], x_vp: float, x_vr: float, f_ext: float, c: PlantConstants
) -> tuple[float, float, float, float, float, float, float]:
    """:func:`power_flows` [W] at a plant state vector ``state`` (SI units)."""
    return power_flows(state[1], state[2], state[3], x_vp, x_vr, f_ext, c)
