"""The supply line's equations (docs: *Supplies*): pumps, relief valve, accumulator.

The line's state is ``[p_s, eps, p_ls, charging]``: its gauge pressure [Pa], the variable
pump's relative displacement [-], the load-sensing signal pressure [Pa] and whether the
accumulator's charging pump runs (0 or 1, switched between samples). The line is one
capacitance, the oil and hose ``V / beta`` and the accumulator's gas, fed by the pump and
emptied by the relief valve and the axes' valves:

    C(p_s) dp_s/dt = eta_v Q_g - Q_relief - Q_axes
    tau_eps deps/dt = eps* - eps,   eps* = clip(1 - (p_s - p_set) / dp_band, 0, 1)
    tau_ls dp_ls/dt = p_load - p_ls

with the geometric flow ``Q_g`` of :func:`geometric_flow` and the set point ``p_set`` of
:func:`set_point`. The shaft takes ``Q_g p_s / eta_hm``. Every function is compiled
(:func:`smismo._jit.jit`) and takes the :class:`SupplyConstants` tuple.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from smismo._jit import jit
from smismo.supply import SUPPLY_KINDS, Supply

__all__ = [
    "ACCUMULATOR",
    "CONSTANT",
    "FIXED_RELIEF",
    "LOAD_SENSING",
    "PRESSURE_COMPENSATED",
    "SUPPLY_STATE_NAMES",
    "SupplyConstants",
    "geometric_flow",
    "line_capacitance",
    "relief_flow",
    "set_point",
    "steady_line",
    "stored_energy",
    "supply_constants",
    "supply_rates",
]

CONSTANT, PRESSURE_COMPENSATED, LOAD_SENSING, FIXED_RELIEF, ACCUMULATOR = range(5)
"""The codes of :data:`smismo.supply.SUPPLY_KINDS` in compiled code."""
SUPPLY_STATE_NAMES = ("p_s", "displacement", "p_ls", "charging")
"""The supply line's state, SI units: [Pa], [-], [Pa], [-]."""


class SupplyConstants(NamedTuple):
    """The supply's constants as plain floats in SI units (:func:`supply_constants`)."""

    kind: int
    """A code of :data:`CONSTANT` ... :data:`ACCUMULATOR`."""
    supply_pressure: float
    """p_s [Pa]: the set point, the load-sensing cut-off."""
    tank_pressure: float
    """p_t [Pa]."""
    pump_flow: float
    """Q_max [m^3/s]."""
    volumetric_efficiency: float
    """eta_v [-]."""
    hydromechanical_efficiency: float
    """eta_hm [-]."""
    displacement_time_constant: float
    """tau_eps [s]."""
    regulation_band: float
    """dp_band [Pa]."""
    margin: float
    """The load-sensing margin [Pa]."""
    signal_time_constant: float
    """tau_ls [s]."""
    line_capacitance: float
    """V_line / beta_line [m^3/Pa]."""
    relief_pressure: float
    """Where the relief valve cracks [Pa]."""
    relief_gain: float
    """Q_max / relief override [m^3/s/Pa]."""
    accumulator_volume: float
    """V_0, the gas volume at precharge [m^3] (0: no accumulator)."""
    precharge_absolute: float
    """The precharge, absolute [Pa]."""
    cut_in_pressure: float
    """[Pa]."""
    cut_out_pressure: float
    """[Pa]."""
    gas_index: float
    """n [-]."""
    atmospheric_pressure: float
    """p_atm [Pa] (gauge pressures are relative to it)."""


def supply_constants(supply: Supply, atmospheric_pressure: float) -> SupplyConstants:
    """:class:`SupplyConstants` of ``supply``; ``atmospheric_pressure`` [Pa] of the fluid."""
    kind = SUPPLY_KINDS.index(supply.kind)
    relief = supply.supply_pressure if kind == FIXED_RELIEF else supply.relief_pressure
    return SupplyConstants(
        kind=kind,
        supply_pressure=supply.supply_pressure,
        tank_pressure=supply.tank_pressure,
        pump_flow=supply.pump_flow,
        volumetric_efficiency=supply.volumetric_efficiency,
        hydromechanical_efficiency=supply.hydromechanical_efficiency,
        displacement_time_constant=supply.displacement_time_constant,
        regulation_band=supply.regulation_band,
        margin=supply.margin,
        signal_time_constant=supply.signal_time_constant,
        line_capacitance=supply.line_volume / supply.line_bulk_modulus,
        relief_pressure=relief,
        relief_gain=supply.pump_flow / supply.relief_override,
        accumulator_volume=supply.accumulator_volume if kind == ACCUMULATOR else 0.0,
        precharge_absolute=supply.precharge_pressure + atmospheric_pressure,
        cut_in_pressure=supply.cut_in_pressure,
        cut_out_pressure=supply.cut_out_pressure,
        gas_index=supply.gas_index,
        atmospheric_pressure=atmospheric_pressure,
    )


@jit
def set_point(p_ls: float, planned: float, s: SupplyConstants) -> float:
    """The variable pump's pressure set point [Pa].

    Load sensing: the signal pressure ``p_ls`` [Pa] plus the margin, at most the cut-off
    ``p_s``; the pressure-compensated pump: ``planned`` [Pa] (a planner's), or ``p_s``
    where it is NaN.
    """
    if s.kind == LOAD_SENSING:
        return min(p_ls + s.margin, s.supply_pressure)
    return s.supply_pressure if math.isnan(planned) else planned


@jit
def geometric_flow(displacement: float, charging: float, s: SupplyConstants) -> float:
    """The pump's geometric flow Q_g [m^3/s]: ``eps Q_max``, ``Q_max`` or the charging pump's."""
    if s.kind == PRESSURE_COMPENSATED or s.kind == LOAD_SENSING:
        return min(max(displacement, 0.0), 1.0) * s.pump_flow
    if s.kind == ACCUMULATOR:
        return charging * s.pump_flow
    return s.pump_flow


@jit
def relief_flow(p_s: float, s: SupplyConstants) -> float:
    """The relief valve's flow to tank [m^3/s]: ``Q_max (p_s - p_crack) / override`` above it."""
    return s.relief_gain * max(p_s - s.relief_pressure, 0.0)


@jit
def line_capacitance(p_s: float, s: SupplyConstants) -> float:
    """``dV/dp`` of the line [m^3/Pa]: the oil and hose, and the gas once above its precharge.

    The gas follows ``p V^n = p_0 V_0^n`` (absolute pressures), so
    ``dV_oil/dp = V_gas / (n p)``; below the precharge the accumulator holds no oil.
    """
    absolute = p_s + s.atmospheric_pressure
    capacitance = s.line_capacitance
    if s.accumulator_volume > 0.0 and absolute > s.precharge_absolute:
        gas = s.accumulator_volume * (s.precharge_absolute / absolute) ** (1.0 / s.gas_index)
        capacitance += gas / (s.gas_index * absolute)
    return capacitance


@jit
def stored_energy(p_s: float, s: SupplyConstants) -> float:
    """The energy [J] stored in the line at ``p_s``, gauge: ``int p dV`` from zero pressure.

    The oil and hose ``C p_s^2 / 2``; the accumulator's oil volume
    ``V_0 (1 - (p_0 / p)^(1/n))`` (absolute) pushed in against the gauge pressure.
    """
    energy = 0.5 * s.line_capacitance * p_s * p_s
    absolute = p_s + s.atmospheric_pressure
    if s.accumulator_volume > 0.0 and absolute > s.precharge_absolute:
        n, p0, v0 = s.gas_index, s.precharge_absolute, s.accumulator_volume
        oil = v0 * (1.0 - (p0 / absolute) ** (1.0 / n))
        if n == 1.0:
            absolute_work = v0 * p0 * math.log(absolute / p0)
        else:
            exponent = (n - 1.0) / n
            absolute_work = v0 * p0 ** (1.0 / n) / (n - 1.0) * (absolute**exponent - p0**exponent)
        energy += absolute_work - s.atmospheric_pressure * oil
    return energy


@jit
def supply_rates(
    p_s: float,
    displacement: float,
    p_ls: float,
    charging: float,
    demand: float,
    load_pressure: float,
    planned: float,
    s: SupplyConstants,
) -> tuple[float, float, float]:
    """``(dp_s/dt [Pa/s], deps/dt [1/s], dp_ls/dt [Pa/s])`` of the line (module notes).

    ``demand`` [m^3/s] is the flow the axes' valves draw from the line (negative: pushed
    back into it), ``load_pressure`` [Pa] the highest pressure of a chamber open to the
    line (the tank pressure where none is), ``planned`` the set point [Pa] of
    :func:`set_point`.
    """
    if s.kind == CONSTANT:
        return 0.0, 0.0, 0.0
    delivered = s.volumetric_efficiency * geometric_flow(displacement, charging, s)
    pressure_rate = (delivered - relief_flow(p_s, s) - demand) / line_capacitance(p_s, s)
    displacement_rate = 0.0
    signal_rate = 0.0
    if s.kind == PRESSURE_COMPENSATED or s.kind == LOAD_SENSING:
        wanted = min(max(1.0 - (p_s - set_point(p_ls, planned, s)) / s.regulation_band, 0.0), 1.0)
        displacement_rate = (wanted - displacement) / s.displacement_time_constant
    if s.kind == LOAD_SENSING:
        signal_rate = (load_pressure - p_ls) / s.signal_time_constant
    return pressure_rate, displacement_rate, signal_rate


@jit
def steady_line(draw: float, load: float, s: SupplyConstants) -> tuple[float, float, float, int]:
    """The line's steady state where the axes draw ``draw`` [m^3/s] at load ``load`` [Pa].

    ``(p_s [Pa], eps [-], Q_relief [m^3/s], code)``: a variable pump's displacement
    delivers the draw, ``eps = draw / (eta_v Q_max)``, and its regulator droops to
    ``p_s = p_set + dp_band (1 - eps)``; a fixed pump's relief valve passes the rest,
    ``p_s = p_crack + (eta_v Q_max - draw) / g_relief``; the accumulator's charging pump
    delivers the draw on average (``eps`` its duty; ``p_s`` is NaN, the caller's choice).
    ``code`` is 0, or 1 where the pump cannot deliver the draw, 2 where the draw is
    negative (only the relief valve could take it); ``p_s`` is then NaN.
    """
    delivered = s.volumetric_efficiency * s.pump_flow
    if draw < 0.0:
        return math.nan, math.nan, 0.0, 2
    if draw > delivered:
        return math.nan, math.nan, 0.0, 1
    if s.kind == FIXED_RELIEF:
        spill = delivered - draw
        return s.relief_pressure + spill / s.relief_gain, 1.0, spill, 0
    duty = draw / delivered
    if s.kind == ACCUMULATOR:
        return math.nan, duty, 0.0, 0
    return set_point(load, math.nan, s) + s.regulation_band * (1.0 - duty), duty, 0.0, 0
