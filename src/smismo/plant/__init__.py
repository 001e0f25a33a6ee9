"""The nonlinear SMISMO plant: the one source of truth for the physics (docs: *The model*).

State ``x = [x_p, v, p_p, p_r]`` (position [m], velocity [m/s], piston- and rod-side gauge
pressures [Pa]); with spool dynamics four more states follow,
``[s_p, ds_p/dt, s_r, ds_r/dt]`` (spool positions [-] and their rates [1/s]).
Input ``u = [x_vp, x_vr]``, the normalised valve commands in [-1, 1]; the external force
``F_ext`` [N] is a separate disturbance input.

Every function here is compiled with numba (:func:`smismo._jit.jit`) and takes plain floats,
arrays and the :class:`PlantConstants` tuple, so the same code serves scipy's ``solve_ivp``,
the trim and linearisation code and the compiled simulation kernels. The package's modules
each hold one kind of law, in the order they build on each other: :mod:`~smismo.plant.layout`
(state indices and names), :mod:`~smismo.plant.constants`, :mod:`~smismo.plant.laws`
(regularised elementary functions), :mod:`~smismo.plant.fluid` (bulk modulus),
:mod:`~smismo.plant.components` (volumes, valves, friction, end stops),
:mod:`~smismo.plant.equations` (state equations and Jacobian), :mod:`~smismo.plant.power`
(power flows), :mod:`~smismo.plant.supply` (the supply line) and
:mod:`~smismo.plant.stiffness` (eigenvalue bounds for step sizing).

What the thesis leaves out, and how it is modelled here (widths in
:class:`smismo.params.ModelOptions`):

- **Orifice law at zero pressure difference.** ``sqrt(|dp|) sign(dp)`` has an infinite
  slope at ``dp = 0``. Below the laminar width ``dp_l`` it is replaced by
  ``sqrt(dp_l) (5/4 z - 1/4 z^3)`` with ``z = dp / dp_l``: the same value and slope at
  ``|dp| = dp_l``, finite slope ``5 / (4 sqrt(dp_l))`` at zero, exact outside.
- **Coulomb friction at v = 0.** ``sign(v)`` is replaced by ``3/2 z - 1/2 z^3`` with
  ``z = v / v_f`` for ``|v| < v_f``: continuous with a continuous slope, exact outside.
- **Cavitation.** Below the absolute pressure ``p_cav`` the effective bulk modulus is
  multiplied by ``y (2 - y)``, ``y = p_abs / p_cav``, so it falls to zero at absolute vacuum
  and a chamber pressure cannot cross it. Gauge pressures >= 0 are unaffected.
- **End stops.** At ``x_p < 0`` and ``x_p > L`` a stiff spring-damper contact pushes the
  piston back (it only pushes, never pulls); chamber volumes use the position clipped to
  the stroke, so they never fall below the dead volumes.
- **Valve spools.** Optionally the valves' second-order spool response; the spool position
  is clipped to [-1, 1] where it sets the flow. Commands are always clipped to [-1, 1].
- **Valve effects.** Both valves' spool overlap (dead band) and flow gain asymmetry
  between the two directions (:func:`~smismo.plant.laws.overlap`,
  :func:`valve_flows`): none for a system's own valves; a scenario's axis effects set
  them (:func:`with_valve_effects`).
"""

from __future__ import annotations

from smismo.plant.components import (
    chamber_volumes,
    clipped_openings,
    command_for_opening,
    end_stop_force,
    end_stop_slopes,
    friction_force,
    line_flows,
    openings_of,
    piston_force,
    piston_pressure_for_flow,
    rod_pressure_for_flow,
    supplied_valve_flow_slopes,
    supplied_valve_flows,
    valve_flow_slopes,
    valve_flows,
    valve_openings,
)
from smismo.plant.constants import (
    DERIVED,
    PlantConstants,
    constants_row,
    constants_with,
    plant_constants,
    with_valve_effects,
)
from smismo.plant.equations import (
    derivatives,
    jacobian,
    opening_slope,
    spool_rates,
    state_derivative,
    state_jacobian,
    state_rates,
    supplied_state_rates,
)
from smismo.plant.fluid import (
    bulk_modulus,
    bulk_modulus_parts,
    bulk_modulus_slope,
)
from smismo.plant.laws import (
    clip_unit,
    clip_unit_slope,
    signed_sqrt,
    signed_sqrt_inverse,
    signed_sqrt_slope,
    smooth_sign,
    smooth_sign_slope,
)
from smismo.plant.layout import (
    INPUT_NAMES,
    POSITION,
    PRESSURE_PISTON,
    PRESSURE_ROD,
    SPOOL_STATE_NAMES,
    STATE_NAMES,
    VALVE_LIMIT,
    VELOCITY,
    StateSignals,
    state_size,
)
from smismo.plant.power import (
    POWER_FLOWS,
    power_flows,
    power_flows_at,
    supplied_power_flows,
)
from smismo.plant.stiffness import (
    fastest_rate,
    local_rate,
    rate_bound,
    supplied_rate_bound,
)

__all__ = [
    "DERIVED",
    "INPUT_NAMES",
    "POSITION",
    "POWER_FLOWS",
    "PRESSURE_PISTON",
    "PRESSURE_ROD",
    "SPOOL_STATE_NAMES",
    "STATE_NAMES",
    "VALVE_LIMIT",
    "VELOCITY",
    "PlantConstants",
    "StateSignals",
    "bulk_modulus",
    "bulk_modulus_parts",
    "bulk_modulus_slope",
    "chamber_volumes",
    "clip_unit",
    "clip_unit_slope",
    "clipped_openings",
    "command_for_opening",
    "constants_row",
    "constants_with",
    "derivatives",
    "end_stop_force",
    "end_stop_slopes",
    "fastest_rate",
    "friction_force",
    "jacobian",
    "line_flows",
    "local_rate",
    "opening_slope",
    "openings_of",
    "piston_force",
    "piston_pressure_for_flow",
    "plant_constants",
    "power_flows",
    "power_flows_at",
    "rate_bound",
    "rod_pressure_for_flow",
    "signed_sqrt",
    "signed_sqrt_inverse",
    "signed_sqrt_slope",
    "smooth_sign",
    "smooth_sign_slope",
    "spool_rates",
    "state_derivative",
    "state_jacobian",
    "state_rates",
    "state_size",
    "supplied_power_flows",
    "supplied_rate_bound",
    "supplied_state_rates",
    "supplied_valve_flow_slopes",
    "supplied_valve_flows",
    "valve_flow_slopes",
    "valve_flows",
    "valve_openings",
    "with_valve_effects",
]
