"""The supply pressure a machine needs: the lowest at which every axis holds its motion.

A SMISMO axis that holds its rod pressure at a reference ``p_r,ref`` needs from the line
(docs: *Supplies*, the planned supply):

- extending, the piston chamber fed: ``p_s >= (F + F_0(v) + A_r p_r) / A_p + dp_p(v)``;
- retracting, the rod chamber fed: ``p_s >= p_r + dp_r(v)``, the rod pressure at least
  what keeps the piston chamber emptying, ``(A_p (p_t + dp_p(v) + dp_0) - F - F_0) / A_r``;
- at rest, the chamber that holds the load: ``p_s >= max(p_p, p_r)`` (the controller's
  corrections open either valve to supply),

with ``p_r`` the reference (at least the tank pressure plus the rod valve's drop and the
planner's least drop ``dp_0`` where the rod chamber empties), ``F_0`` the friction and weight at
``v``, and ``dp(v) = (A v / (k_v x_plan))^2`` the drop of a valve at the planner's opening
``x_plan`` (:class:`~smismo.control.metering_modes.PressurePlanner`). The machine's plan is
the highest of its axes' needs plus a margin, taken ahead by a lead (the pump's time to
follow: three of its time constants), within the supply's range.
"""

from __future__ import annotations

from collections.abc import Sequence

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter1d

from smismo.control.metering_modes import ModeSupervisor, PressurePlanner
from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.units import BAR

__all__ = ["PLAN_LEAD", "PLAN_MARGIN", "required_supply_pressure", "supply_plan"]

PLAN_MARGIN = 10.0 * BAR
"""Added to the highest need [Pa]: the controllers' room to correct."""
PLAN_LEAD = 3.0
"""How far ahead the plan looks, in the variable pump's displacement time constants."""


def required_supply_pressure(
    system: SystemParameters,
    velocity: NDArray[np.float64],
    force: NDArray[np.float64],
    rod_pressure: NDArray[np.float64],
    planner: PressurePlanner | None = None,
    hold_velocity: float | None = None,
) -> NDArray[np.float64]:
    """The lowest supply pressure [Pa] at which an axis holds each sample's motion.

    Parameters
    ----------
    system : SystemParameters
        The axis, mounted as it runs.
    velocity, force, rod_pressure : ndarray, shape (K,)
        Its velocity reference [m/s], external force [N] and rod-pressure reference [Pa].
    planner : PressurePlanner, optional
        Its opening and least drop (module notes).
    hold_velocity : float, optional
        Below this speed [m/s] the axis holds; the metering supervisor's by default.
    """
    chosen = PressurePlanner() if planner is None else planner
    holding = ModeSupervisor().hold_velocity if hold_velocity is None else hold_velocity
    cylinder, load, supply = system.cylinder, system.load, system.supply
    v = np.asarray(velocity, dtype=float)
    sign = np.where(np.abs(v) > holding, np.sign(v), 0.0)
    friction = load.viscous_friction * v + load.coulomb_friction * sign
    other = friction + load.weight_force
    drop_p = (cylinder.piston_area * v / (system.piston_valve.flow_gain * chosen.opening)) ** 2
    drop_r = (cylinder.rod_area * v / (system.rod_valve.flow_gain * chosen.opening)) ** 2
    f = np.asarray(force, dtype=float)
    p_r = np.asarray(rod_pressure, dtype=float)
    # extending, the rod chamber empties: at least the tank, its drop and the least drop
    p_r = np.where(
        sign > 0, np.maximum(p_r, supply.tank_pressure + drop_r + chosen.least_drop), p_r
    )
    # retracting, the piston chamber empties: the rod pressure that keeps it so high
    emptying = supply.tank_pressure + drop_p + chosen.least_drop
    pushing = (cylinder.piston_area * emptying - f - other) / cylinder.rod_area
    p_r = np.where(sign < 0, np.maximum(p_r, pushing), p_r)
    p_p = (f + other + cylinder.rod_area * p_r) / cylinder.piston_area
    need: NDArray[np.float64] = np.where(
        sign > 0, p_p + drop_p, np.where(sign < 0, p_r + drop_r, np.maximum(p_p, p_r))
    )
    return need


def supply_plan(
    systems: Sequence[SystemParameters],
    velocities: NDArray[np.float64],
    forces: NDArray[np.float64],
    rod_pressures: NDArray[np.float64],
    sample_time: float,
    *,
    planner: PressurePlanner | None = None,
    margin: float = PLAN_MARGIN,
    lead: float | None = None,
) -> NDArray[np.float64]:
    """The machine's supply pressure [Pa] at each sample (module notes).

    ``velocities``, ``forces`` and ``rod_pressures`` have one row per axis of
    ``systems`` (shape (N, K)). The plan lies between the tank pressure plus ``margin``
    and the supply pressure of the first system (the pump's cut-off). ``lead`` [s]:
    :data:`PLAN_LEAD` times the pump's displacement time constant by default.
    """
    supply = systems[0].supply
    if lead is None:
        lead = PLAN_LEAD * supply.displacement_time_constant
    if not (margin >= 0.0 and lead >= 0.0 and sample_time > 0.0):
        raise ParameterError(
            f"margin = {margin:g} Pa, lead = {lead:g} s and sample time {sample_time:g} s: "
            "allowed margin and lead >= 0, sample time > 0"
        )
    needs = np.stack([
        required_supply_pressure(system, v, f, p, planner)
        for system, v, f, p in zip(systems, velocities, forces, rod_pressures, strict=True)
    ])  # fmt: skip
    highest = needs.max(axis=0) + margin
    ahead = round(lead / sample_time)
    if ahead > 0:  # the largest need of the coming ``lead``: a window on the future
        size = ahead + 1
        highest = maximum_filter1d(highest, size=size, origin=-(size // 2), mode="nearest")
    plan: NDArray[np.float64] = np.clip(
        highest, supply.tank_pressure + margin, supply.supply_pressure
    )
    return plan
