"""Several axes on one supply line: their coupled state equations and power flows.

Each axis is the plant of :func:`~smismo.plant.equations.supplied_state_rates` at the
line's pressure ``p_s``; the line (:mod:`smismo.plant.supply`) is fed by the pump and
emptied by the relief valve and the flow every axis draws. A load-sensing pump sees the
highest pressure of a chamber open to the line, as a shuttle-valve chain gives it.

Besides the states, :func:`machine_derivatives` gives the power flows the energy
balance integrates: per axis those of :func:`~smismo.plant.power.supplied_power_flows`,
and for the machine :data:`MACHINE_FLOWS`. Each axis' valve flows are evaluated once per
stage and shared by its state rates, its draw and its power flows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo.plant.components import clipped_openings, line_flows, supplied_valve_flows
from smismo.plant.constants import PlantConstants
from smismo.plant.equations import flow_state_rates, spool_rates
from smismo.plant.laws import signed_sqrt_slope
from smismo.plant.power import flow_power_flows
from smismo.plant.stiffness import supplied_rate_bound
from smismo.plant.supply import (
    CONSTANT,
    LOAD_SENSING,
    PRESSURE_COMPENSATED,
    SupplyConstants,
    geometric_flow,
    line_capacitance,
    relief_flow,
    supply_rates,
)

__all__ = [
    "MACHINE_FLOWS",
    "axis_draw",
    "flow_draw",
    "line_fastest_rate",
    "line_pressure",
    "machine_derivatives",
    "machine_rate",
]

MACHINE_FLOWS = ("shaft", "hydraulic", "relief")
"""The machine's power flows [W]: into the pump's shaft ``Q_g p_s / eta_hm``, out of the
pump into the line ``eta_v Q_g p_s``, and through the relief valve ``Q_relief p_s``. The
constant source's shaft and hydraulic power are what the axes draw, ``p_s Q_axes``."""


@jit
def line_pressure(line: NDArray[np.float64], s: SupplyConstants) -> float:
    """The supply line's gauge pressure [Pa]: its state's, or the constant source's."""
    return s.supply_pressure if s.kind == CONSTANT else line[0]


@jit
def axis_draw(
    x_vp: float, x_vr: float, p_p: float, p_r: float, p_s: float, c: PlantConstants
) -> tuple[float, float]:
    """The flow [m^3/s] an axis draws from the line at ``p_s``, and its load pressure [Pa].

    The load pressure is the highest pressure of a chamber whose valve is open to the
    line (the tank pressure where neither is).
    """
    q_p, q_r = supplied_valve_flows(x_vp, x_vr, p_p, p_r, p_s, c)
    return flow_draw(x_vp, x_vr, p_p, p_r, q_p, q_r, c)


@jit
def flow_draw(
    x_vp: float, x_vr: float, p_p: float, p_r: float, q_p: float, q_r: float, c: PlantConstants
) -> tuple[float, float]:
    """:func:`axis_draw` at the valve flows ``q_p, q_r`` [m^3/s]."""
    drawn, _ = line_flows(q_p, q_r, x_vp, x_vr)
    load = c.tank_pressure
    if x_vp > 0.0:
        load = max(load, p_p)
    if x_vr < 0.0:
        load = max(load, p_r)
    return drawn, load


@jit_entry
def machine_derivatives(
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    charging: float,
    commands: NDArray[np.float64],
    forces: NDArray[np.float64],
    sample: int,
    constants: tuple[PlantConstants, ...],
    s: SupplyConstants,
    planned: float,
    stage: int,
    d_axes: NDArray[np.float64],
    d_line: NDArray[np.float64],
    axis_power: NDArray[np.float64],
    machine_power: NDArray[np.float64],
) -> None:
    """Write the machine's time derivatives and power flows at Runge-Kutta stage ``stage``.

    Parameters
    ----------
    axes : ndarray, shape (N, n)
        Each axis' plant state (SI units).
    line : ndarray, shape (3,)
        ``[p_s, eps, p_ls]`` of the line (:data:`~smismo.plant.supply.SUPPLY_STATE_NAMES`).
    charging : float
        Whether the accumulator's charging pump runs (0 or 1).
    commands : ndarray, shape (N, 2)
        Each axis' valve commands [-].
    forces : ndarray, shape (N, K)
        Each axis' external force [N] at each sample; ``sample`` is the one in use.
    constants : tuple of PlantConstants
        Each axis' constants.
    s : SupplyConstants
    planned : float
        The pressure-compensated pump's set point [Pa] (NaN: the supply pressure).
    stage : int
        Where the results go in the arrays below (their first index).
    d_axes, d_line : ndarray, shapes (S, N, n) and (S, 3)
        Receive the derivatives.
    axis_power : ndarray, shape (S, N, 12)
        Receives each axis' :data:`~smismo.plant.POWER_FLOWS` [W].
    machine_power : ndarray, shape (S, 3)
        Receives :data:`MACHINE_FLOWS` [W].
    """
    p_s = line_pressure(line, s)
    demand = 0.0
    load_pressure = s.tank_pressure
    for a in range(axes.shape[0]):
        c = constants[a]
        x_p, v, p_p, p_r = axes[a, 0], axes[a, 1], axes[a, 2], axes[a, 3]
        if c.spool_dynamics:
            x_vp, x_vr = clipped_openings(axes[a, 4], axes[a, 6], c)
        else:
            x_vp, x_vr = clipped_openings(commands[a, 0], commands[a, 1], c)
        force = forces[a, sample]
        q_p, q_r = supplied_valve_flows(x_vp, x_vr, p_p, p_r, p_s, c)
        rates = flow_state_rates(x_p, v, p_p, p_r, q_p, q_r, force, c)
        for i in range(4):
            d_axes[stage, a, i] = rates[i]
        if c.spool_dynamics:
            d_axes[stage, a, 4], d_axes[stage, a, 5] = spool_rates(
                axes[a, 4], axes[a, 5], commands[a, 0], c.piston_spool_frequency,
                c.piston_spool_damping,
            )  # fmt: skip
            d_axes[stage, a, 6], d_axes[stage, a, 7] = spool_rates(
                axes[a, 6], axes[a, 7], commands[a, 1], c.rod_spool_frequency,
                c.rod_spool_damping,
            )  # fmt: skip
        drawn, load = flow_draw(x_vp, x_vr, p_p, p_r, q_p, q_r, c)
        demand += drawn
        load_pressure = max(load_pressure, load)
        flows = flow_power_flows(x_p, v, p_p, p_r, x_vp, x_vr, q_p, q_r, force, p_s, c)
        for i in range(12):
            axis_power[stage, a, i] = flows[i]
    d_line[stage, 0], d_line[stage, 1], d_line[stage, 2] = supply_rates(
        line[0], line[1], line[2], charging, demand, load_pressure, planned, s
    )
    if s.kind == CONSTANT:  # an ideal source: what the axes draw, without losses
        machine_power[stage, 0] = machine_power[stage, 1] = p_s * demand
        machine_power[stage, 2] = 0.0
        return
    geometric = geometric_flow(line[1], charging, s)
    machine_power[stage, 0] = geometric * p_s / s.hydromechanical_efficiency
    machine_power[stage, 1] = s.volumetric_efficiency * geometric * p_s
    machine_power[stage, 2] = relief_flow(p_s, s) * p_s


@jit
def machine_rate(
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    commands: NDArray[np.float64],
    constants: tuple[PlantConstants, ...],
    s: SupplyConstants,
) -> float:
    """Bound of the machine's fastest eigenvalue magnitude near its state [1/s].

    Each axis' :func:`~smismo.plant.supplied_rate_bound` at the line's pressure, and the
    line's: its pressure rate ``(g_relief + sum k_v |x_v| ds/d(dp)) / C`` (over the
    valves open to it), the pump regulator's ``1 / tau_eps`` and
    ``sqrt(eta_v Q_max / (C dp_band tau_eps))``, and the signal line's ``1 / tau_ls``.
    """
    p_s = line_pressure(line, s)
    rate = 0.0
    slope = s.relief_gain if p_s > s.relief_pressure else 0.0
    for a in range(axes.shape[0]):
        c = constants[a]
        if c.spool_dynamics:
            x_vp, x_vr = clipped_openings(axes[a, 4], axes[a, 6], c)
        else:
            x_vp, x_vr = clipped_openings(commands[a, 0], commands[a, 1], c)
        p_p, p_r = axes[a, 2], axes[a, 3]
        rate = max(rate, supplied_rate_bound(axes[a, 0], axes[a, 1], p_p, p_r, x_vp, x_vr,
                                             p_s, c))  # fmt: skip
        gain = 1.0 + abs(c.flow_asymmetry)
        if x_vp > 0.0:
            slope += (
                c.piston_flow_gain * gain * x_vp * signed_sqrt_slope(p_s - p_p, c.laminar_pressure)
            )
        if x_vr < 0.0:
            slope += (
                c.rod_flow_gain * gain * -x_vr * signed_sqrt_slope(p_s - p_r, c.laminar_pressure)
            )
    if s.kind == CONSTANT:
        return rate
    capacitance = line_capacitance(p_s, s)
    rate = max(rate, slope / capacitance)
    if s.kind == PRESSURE_COMPENSATED or s.kind == LOAD_SENSING:
        tau = s.displacement_time_constant
        gain = s.volumetric_efficiency * s.pump_flow / s.regulation_band
        rate = max(rate, 1.0 / tau, np.sqrt(gain / (capacitance * tau)))
    if s.kind == LOAD_SENSING:
        rate = max(rate, 1.0 / s.signal_time_constant)
    return rate


def line_fastest_rate(s: SupplyConstants, constants: Sequence[PlantConstants]) -> float:
    """Upper bound of the line's fastest eigenvalue magnitude over its domain [1/s].

    The largest of: the line's pressure rate with the relief valve open and every valve
    on it fully open inside its laminar region, ``(g_relief + sum k_v 5 / (4 sqrt(dp_l)))
    / C_line``; the pump regulator's ``1 / tau_eps`` and
    ``sqrt(eta_v Q_max / (C_line dp_band tau_eps))``; the signal line's ``1 / tau_ls``;
    with the oil and hose alone (the accumulator only slows it). Zero for the constant
    source. The machine sizes its steps' bound with it, as a single run with
    :func:`~smismo.plant.fastest_rate`.
    """
    if s.kind == CONSTANT:
        return 0.0
    slope = s.relief_gain
    for c in constants:
        gain = 1.0 + abs(c.flow_asymmetry)
        slope += (
            (c.piston_flow_gain + c.rod_flow_gain) * gain * 1.25 / math.sqrt(c.laminar_pressure)
        )
    rates = [slope / s.line_capacitance]
    if s.kind in (PRESSURE_COMPENSATED, LOAD_SENSING):
        tau = s.displacement_time_constant
        loop = s.volumetric_efficiency * s.pump_flow / (s.line_capacitance * s.regulation_band)
        rates += [1.0 / tau, math.sqrt(loop / tau)]
    if s.kind == LOAD_SENSING:
        rates.append(1.0 / s.signal_time_constant)
    return max(rates)
