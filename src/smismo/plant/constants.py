"""The plant's constants: one flat tuple of floats (SI units) for compiled code."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo.params import SystemParameters

__all__ = [
    "DERIVED",
    "PRIMARY",
    "PlantConstants",
    "constants_row",
    "constants_with",
    "derived",
    "plant_constants",
    "with_valve_effects",
]


class PlantConstants(NamedTuple):
    """Every constant the plant equations need, as plain floats in SI units.

    Built from :class:`smismo.params.SystemParameters` by :func:`plant_constants`; a flat
    tuple so that compiled code reads it without any lookup. The last fields
    (:data:`DERIVED`) are computed from the others: change primary fields with
    :func:`constants_with`, not ``_replace`` (which would leave them stale).
    """

    piston_area: float
    """A_p [m^2]."""
    rod_area: float
    """A_r [m^2]."""
    stroke: float
    """L [m]."""
    dead_volume_piston: float
    """V_p0 [m^3]."""
    dead_volume_rod: float
    """V_r0 [m^3]."""
    mass: float
    """m [kg]."""
    viscous_friction: float
    """B_v [N s/m]."""
    coulomb_friction: float
    """F_c [N]."""
    weight_force: float
    """m g sin(inclination) [N]."""
    supply_pressure: float
    """p_s [Pa]."""
    tank_pressure: float
    """p_t [Pa]."""
    piston_flow_gain: float
    """k_v of the piston-side valve [m^3/s/Pa^0.5]."""
    rod_flow_gain: float
    """k_v of the rod-side valve [m^3/s/Pa^0.5]."""
    bulk_modulus: float
    """beta_0 [Pa]."""
    air_content: float
    """eps_a [-]."""
    polytropic_index: float
    """Polytropic index of air [-]."""
    atmospheric_pressure: float
    """p_atm [Pa]."""
    laminar_pressure: float
    """Width of the regularised orifice law [Pa]."""
    friction_velocity: float
    """Width of the smoothed sign(v) [m/s]."""
    cavitation_pressure: float
    """Absolute pressure below which beta_e tapers to zero [Pa]."""
    end_stop_stiffness: float
    """[N/m]."""
    end_stop_damping: float
    """[N s/m]."""
    spool_dynamics: bool
    """Whether the spool states are present."""
    piston_spool_frequency: float
    """[rad/s]."""
    piston_spool_damping: float
    """[-]."""
    rod_spool_frequency: float
    """[rad/s]."""
    rod_spool_damping: float
    """[-]."""
    dead_band: float
    """Spool overlap of both valves as a fraction of the full opening [-]
    (:func:`smismo.plant.laws.overlap`)."""
    flow_asymmetry: float
    """Both valves' flow gain is ``1 + a`` times nominal towards supply, ``1 - a`` towards
    tank [-]."""
    # Derived from the fields above by plant_constants (DERIVED): reciprocals and roots
    # the state equations would otherwise divide by or take at every evaluation.
    inverse_mass: float
    """1 / m [1/kg]."""
    inverse_laminar: float
    """1 / laminar_pressure [1/Pa]."""
    root_laminar: float
    """sqrt(laminar_pressure) [Pa^0.5]."""
    inverse_friction_velocity: float
    """1 / friction_velocity [s/m]."""
    air_ratio: float
    """(1 - eps_a) / eps_a [-] (0 without air)."""
    inverse_atmospheric: float
    """1 / p_atm [1/Pa]."""
    inverse_index: float
    """1 / polytropic_index [-]."""
    inverse_cavitation: float
    """1 / cavitation_pressure [1/Pa]."""


DERIVED = (
    "inverse_mass",
    "inverse_laminar",
    "root_laminar",
    "inverse_friction_velocity",
    "air_ratio",
    "inverse_atmospheric",
    "inverse_index",
    "inverse_cavitation",
)
"""The fields of :class:`PlantConstants` computed from the others (:func:`derived`): a
table of constants (:func:`constants_row`) whose primary columns are changed must have
them recomputed (:func:`constants_with`)."""
PRIMARY = len(PlantConstants._fields) - len(DERIVED)
"""The number of primary fields (the derived ones follow them)."""


def plant_constants(system: SystemParameters) -> PlantConstants:
    """Flatten a parameter set into the constants of the plant equations.

    Parameters
    ----------
    system : SystemParameters
        The system to simulate.

    Returns
    -------
    PlantConstants
        Plain floats in SI units.
    """
    cylinder, load, fluid, model = system.cylinder, system.load, system.fluid, system.model
    return _completed(
        piston_area=cylinder.piston_area,
        rod_area=cylinder.rod_area,
        stroke=cylinder.stroke,
        dead_volume_piston=cylinder.dead_volume_piston,
        dead_volume_rod=cylinder.dead_volume_rod,
        mass=load.mass,
        viscous_friction=load.viscous_friction,
        coulomb_friction=load.coulomb_friction,
        weight_force=load.weight_force,
        supply_pressure=system.supply.supply_pressure,
        tank_pressure=system.supply.tank_pressure,
        piston_flow_gain=system.piston_valve.flow_gain,
        rod_flow_gain=system.rod_valve.flow_gain,
        bulk_modulus=fluid.bulk_modulus,
        air_content=fluid.air_content,
        polytropic_index=fluid.polytropic_index,
        atmospheric_pressure=fluid.atmospheric_pressure,
        laminar_pressure=model.laminar_pressure,
        friction_velocity=model.friction_velocity,
        cavitation_pressure=model.cavitation_pressure,
        end_stop_stiffness=model.end_stop_stiffness,
        end_stop_damping=model.end_stop_damping,
        spool_dynamics=model.spool_dynamics,
        piston_spool_frequency=system.piston_valve.spool_natural_frequency,
        piston_spool_damping=system.piston_valve.spool_damping_ratio,
        rod_spool_frequency=system.rod_valve.spool_natural_frequency,
        rod_spool_damping=system.rod_valve.spool_damping_ratio,
        dead_band=0.0,
        flow_asymmetry=0.0,
    )


def derived(primary: tuple[float, ...]) -> tuple[float, ...]:
    """The :data:`DERIVED` fields [SI] of the primary fields ``primary`` (in field order)."""
    c = dict(zip(PlantConstants._fields[:PRIMARY], primary, strict=True))
    air = c["air_content"]
    return (
        1.0 / c["mass"],
        1.0 / c["laminar_pressure"],
        math.sqrt(c["laminar_pressure"]),
        1.0 / c["friction_velocity"],
        (1.0 - air) / air if air > 0.0 else 0.0,
        1.0 / c["atmospheric_pressure"],
        1.0 / c["polytropic_index"],
        1.0 / c["cavitation_pressure"],
    )


def _completed(**primary: float) -> PlantConstants:
    values = tuple(primary[name] for name in PlantConstants._fields[:PRIMARY])
    return PlantConstants(*values, *derived(values))  # type: ignore[arg-type]


def constants_with(c: PlantConstants, **changes: float) -> PlantConstants:
    """``c`` with primary fields changed and its derived fields recomputed."""
    unknown = set(changes) - set(PlantConstants._fields[:PRIMARY])
    if unknown:
        raise ValueError(f"not primary plant constants: {sorted(unknown)}")
    primary = c._asdict()
    primary.update(changes)
    return _completed(**{name: primary[name] for name in PlantConstants._fields[:PRIMARY]})


def constants_row(c: PlantConstants) -> NDArray[np.float64]:
    """The constants as one float array (the spool flag as 0 or 1), for batches of plants."""
    return np.array([float(value) for value in c])


def with_valve_effects(
    c: PlantConstants, dead_band: float, flow_asymmetry: float
) -> PlantConstants:
    """The constants with both valves' dead band and flow asymmetry [-] set.

    (:class:`smismo.scenario.ValveEffects`; a system's own valves have neither.)
    """
    return constants_with(c, dead_band=float(dead_band), flow_asymmetry=float(flow_asymmetry))
