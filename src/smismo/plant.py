"""The nonlinear SMISMO plant: the one source of truth for the physics (SPEC 1.2).

State ``x = [x_p, v, p_p, p_r]`` (position [m], velocity [m/s], piston- and rod-side gauge
pressures [Pa]); with spool dynamics four more states follow,
``[s_p, ds_p/dt, s_r, ds_r/dt]`` (spool positions [-] and their rates [1/s]).
Input ``u = [x_vp, x_vr]``, the normalised valve commands in [-1, 1]; the external force
``F_ext`` [N] is a separate disturbance input.

Every function here is compiled with numba (:func:`smismo._jit.jit`) and takes plain floats,
arrays and the :class:`PlantConstants` tuple, so the same code serves scipy's ``solve_ivp``,
the trim and linearisation code and the compiled simulation kernel.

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
- **Valve spools.** Optionally the second-order spool model of SPEC 1.1; the spool position
  is clipped to [-1, 1] where it sets the flow. Commands are always clipped to [-1, 1].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo.params import SystemParameters

__all__ = [
    "INPUT_NAMES",
    "POSITION",
    "PRESSURE_PISTON",
    "PRESSURE_ROD",
    "SPOOL_STATE_NAMES",
    "STATE_NAMES",
    "VELOCITY",
    "PlantConstants",
    "StateSignals",
    "air_expansion",
    "bulk_modulus",
    "bulk_modulus_slope",
    "bulk_modulus_with",
    "chamber_volumes",
    "clipped_openings",
    "constants_at",
    "constants_from_row",
    "constants_row",
    "derivatives",
    "end_stop_force",
    "fastest_rate",
    "friction_force",
    "jacobian",
    "local_rate",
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
    "spool_rates",
    "state_derivative",
    "state_jacobian",
    "state_rates",
    "state_size",
    "valve_flows",
    "valve_openings",
]

POSITION = 0
"""Index of the piston position x_p [m] in the state vector."""
VELOCITY = 1
"""Index of the piston velocity v [m/s] in the state vector."""
PRESSURE_PISTON = 2
"""Index of the piston-side gauge pressure p_p [Pa] in the state vector."""
PRESSURE_ROD = 3
"""Index of the rod-side gauge pressure p_r [Pa] in the state vector."""
STATE_NAMES = ("x_p", "v", "p_p", "p_r")
"""Names of the mechanical and hydraulic states."""
SPOOL_STATE_NAMES = ("s_p", "ds_p", "s_r", "ds_r")
"""Names of the spool states (present with spool dynamics)."""
INPUT_NAMES = ("x_vp", "x_vr")
"""Names of the valve command inputs."""


class StateSignals:
    """Named views of a ``state`` array of shape (N, n): mixin for sampled results."""

    __slots__ = ()
    state: NDArray[np.float64]

    @property
    def position(self) -> NDArray[np.float64]:
        """Piston position x_p [m], shape (N,)."""
        return self.state[:, POSITION]

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Piston velocity v [m/s], shape (N,)."""
        return self.state[:, VELOCITY]

    @property
    def piston_pressure(self) -> NDArray[np.float64]:
        """Piston-side gauge pressure p_p [Pa], shape (N,)."""
        return self.state[:, PRESSURE_PISTON]

    @property
    def rod_pressure(self) -> NDArray[np.float64]:
        """Rod-side gauge pressure p_r [Pa], shape (N,)."""
        return self.state[:, PRESSURE_ROD]


class PlantConstants(NamedTuple):
    """Every constant the plant equations need, as plain floats in SI units.

    Built from :class:`smismo.params.SystemParameters` by :func:`plant_constants`; a flat
    tuple so that compiled code reads it without any lookup.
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
    return PlantConstants(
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
    )


@jit
def constants_from_row(row: NDArray[np.float64]) -> PlantConstants:
    """Rebuild :class:`PlantConstants` from :func:`constants_row` inside compiled code."""
    return PlantConstants(
        row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], row[9],
        row[10], row[11], row[12], row[13], row[14], row[15], row[16], row[17], row[18],
        row[19], row[20], row[21], row[22] != 0.0, row[23], row[24], row[25], row[26],
    )  # fmt: skip


@jit
def constants_at(table: NDArray[np.float64], lane: int) -> PlantConstants:
    """Rebuild :class:`PlantConstants` from column ``lane`` of a (27, L) table in compiled code.

    The table holds one plant per column (:func:`constants_row` as columns), the layout
    of the batch kernel, whose loops run over the columns.
    """
    t, j = table, lane
    return PlantConstants(
        t[0, j], t[1, j], t[2, j], t[3, j], t[4, j], t[5, j], t[6, j], t[7, j], t[8, j],
        t[9, j], t[10, j], t[11, j], t[12, j], t[13, j], t[14, j], t[15, j], t[16, j],
        t[17, j], t[18, j], t[19, j], t[20, j], t[21, j], t[22, j] != 0.0, t[23, j],
        t[24, j], t[25, j], t[26, j],
    )  # fmt: skip


def constants_row(c: PlantConstants) -> NDArray[np.float64]:
    """The constants as one float array (the spool flag as 0 or 1), for batches of plants."""
    return np.array([float(value) for value in c])


def state_size(system: SystemParameters) -> int:
    """Length of the plant state vector: 4, or 8 with spool dynamics."""
    return 8 if system.model.spool_dynamics else 4


# --- regularised elementary functions -------------------------------------------------


@jit
def signed_sqrt(dp: float, width: float) -> float:
    """Regularised ``sqrt(|dp|) sign(dp)`` of the orifice law [Pa^0.5].

    Parameters
    ----------
    dp : float
        Pressure difference [Pa].
    width : float
        Laminar width [Pa], > 0; exact outside ``|dp| < width``.
    """
    magnitude = abs(dp)
    if magnitude >= width:
        return math.copysign(math.sqrt(magnitude), dp)
    z = dp / width
    return math.sqrt(width) * z * (1.25 - 0.25 * z * z)


@jit
def signed_sqrt_slope(dp: float, width: float) -> float:
    """Derivative of :func:`signed_sqrt` with respect to ``dp`` [Pa^-0.5]."""
    magnitude = abs(dp)
    if magnitude >= width:
        return 0.5 / math.sqrt(magnitude)
    z = dp / width
    return (1.25 - 0.75 * z * z) / math.sqrt(width)


@jit
def signed_sqrt_inverse(y: float, width: float) -> float:
    """The pressure difference dp [Pa] with ``signed_sqrt(dp, width) == y``.

    Parameters
    ----------
    y : float
        Regularised root of a pressure difference [Pa^0.5].
    width : float
        Laminar width [Pa], > 0.
    """
    root_width = math.sqrt(width)
    if abs(y) >= root_width:
        return y * abs(y)
    # Solve z^3 - 5 z + 4 y / sqrt(width) = 0 for the root in (-1, 1) (trigonometric form).
    w = y / root_width
    amplitude = 2.0 * math.sqrt(5.0 / 3.0)
    angle = math.acos(-1.2 * w * math.sqrt(0.6)) / 3.0
    z = amplitude * math.cos(angle - 2.0 * math.pi / 3.0)
    return z * width


@jit
def smooth_sign(v: float, width: float) -> float:
    """Regularised ``sign(v)`` of Coulomb friction [-], exact outside ``|v| < width``."""
    if v >= width:
        return 1.0
    if v <= -width:
        return -1.0
    z = v / width
    return z * (1.5 - 0.5 * z * z)


@jit
def smooth_sign_slope(v: float, width: float) -> float:
    """Derivative of :func:`smooth_sign` with respect to ``v`` [s/m]."""
    if abs(v) >= width:
        return 0.0
    z = v / width
    return 1.5 * (1.0 - z * z) / width


@jit
def _clip_unit(value: float) -> float:
    return min(1.0, max(-1.0, value))


@jit
def _clip_unit_slope(value: float) -> float:
    return 1.0 if abs(value) <= 1.0 else 0.0


# --- fluid ---------------------------------------------------------------------------


@jit
def air_expansion(p: float, c: PlantConstants) -> float:
    """``(p_abs / p_atm)^(1/n)`` [-] of the air in a chamber at gauge pressure ``p`` [Pa].

    The power function of eq. 4.9 (1 without air, and at or below absolute vacuum); see
    :func:`bulk_modulus_with`.
    """
    absolute = p + c.atmospheric_pressure
    if c.air_content > 0.0 and absolute > 0.0:
        expansion: float = (absolute / c.atmospheric_pressure) ** (1.0 / c.polytropic_index)
        return expansion
    return 1.0


@jit
def bulk_modulus_with(p: float, expansion: float, c: PlantConstants) -> float:
    """:func:`bulk_modulus` [Pa] given the chamber's :func:`air_expansion` ``expansion``.

    The arithmetic of eq. 4.9 without its power function: a caller evaluating many
    chambers computes the powers in a loop of their own and vectorises the rest.
    """
    absolute = p + c.atmospheric_pressure
    # Straight-line code (each choice a selection between values): the form a compiler
    # vectorises across chambers. The guards keep the unused branch free of 1/0.
    positive = absolute if absolute > 0.0 else 1.0
    ratio = (1.0 - c.air_content) / c.air_content if c.air_content > 0.0 else 0.0
    air = 1.0 / (ratio * expansion + 1.0)
    aerated = 1.0 / (1.0 / c.bulk_modulus + air / (c.polytropic_index * positive))
    beta = aerated if c.air_content > 0.0 else c.bulk_modulus
    y = absolute / c.cavitation_pressure
    beta = beta * (y * (2.0 - y)) if y < 1.0 else beta
    return beta if absolute > 0.0 else 0.0


@jit
def bulk_modulus(p: float, c: PlantConstants) -> float:
    """Effective bulk modulus beta_e of a chamber at gauge pressure ``p`` [Pa] (eq. 4.9).

    With air content 0 this is the constant beta_0 (the limit of eq. 4.9). Below the
    cavitation pressure (absolute) it tapers to zero at absolute vacuum.
    """
    return bulk_modulus_with(p, air_expansion(p, c), c)


@jit
def bulk_modulus_slope(p: float, c: PlantConstants) -> float:
    """Derivative of :func:`bulk_modulus` with respect to the pressure [-]."""
    absolute = p + c.atmospheric_pressure
    if absolute <= 0.0:
        return 0.0
    beta = c.bulk_modulus
    slope = 0.0
    if c.air_content > 0.0:
        index = c.polytropic_index
        ratio = (1.0 - c.air_content) / c.air_content
        power = (absolute / c.atmospheric_pressure) ** (1.0 / index)
        air = 1.0 / (ratio * power + 1.0)
        air_slope = -air * air * ratio * power / (index * absolute)
        compliance = air / (index * absolute)
        compliance_slope = (air_slope * absolute - air) / (index * absolute * absolute)
        beta = 1.0 / (1.0 / c.bulk_modulus + compliance)
        slope = -beta * beta * compliance_slope
    y = absolute / c.cavitation_pressure
    if y < 1.0:
        taper = y * (2.0 - y)
        taper_slope = (2.0 - 2.0 * y) / c.cavitation_pressure
        slope = slope * taper + beta * taper_slope
    return slope


# --- geometry, valves, forces --------------------------------------------------------


@jit
def chamber_volumes(x_p: float, c: PlantConstants) -> tuple[float, float]:
    """Chamber volumes (V_p, V_r) [m^3] at piston position ``x_p`` [m], clipped to the stroke."""
    x = min(max(x_p, 0.0), c.stroke)
    return (
        c.dead_volume_piston + c.piston_area * x,
        c.dead_volume_rod + c.rod_area * (c.stroke - x),
    )


@jit
def valve_openings(
    state: NDArray[np.float64], command: NDArray[np.float64], c: PlantConstants
) -> tuple[float, float]:
    """Effective valve openings (x_vp, x_vr) [-] in [-1, 1].

    The clipped command, or with spool dynamics the clipped spool positions.
    """
    if c.spool_dynamics:
        return clipped_openings(state[4], state[6])
    return clipped_openings(command[0], command[1])


@jit
def clipped_openings(piston: float, rod: float) -> tuple[float, float]:
    """Valve openings (x_vp, x_vr) [-]: commands or spool positions clipped to [-1, 1].

    The scalar form of :func:`valve_openings`: the arguments are the commands, or with
    spool dynamics the spool positions.
    """
    return _clip_unit(piston), _clip_unit(rod)


@jit
def valve_flows(
    x_vp: float, x_vr: float, p_p: float, p_r: float, c: PlantConstants
) -> tuple[float, float]:
    """Valve flows (Q_p into the piston chamber, Q_r out of the rod chamber) [m^3/s].

    Parameters
    ----------
    x_vp, x_vr : float
        Valve openings [-] in [-1, 1]; the sign chooses the line (SPEC 1.2).
    p_p, p_r : float
        Chamber gauge pressures [Pa].
    c : PlantConstants
    """
    width = c.laminar_pressure
    if x_vp >= 0.0:
        q_p = c.piston_flow_gain * x_vp * signed_sqrt(c.supply_pressure - p_p, width)
    else:
        q_p = c.piston_flow_gain * x_vp * signed_sqrt(p_p - c.tank_pressure, width)
    if x_vr >= 0.0:
        q_r = c.rod_flow_gain * x_vr * signed_sqrt(p_r - c.tank_pressure, width)
    else:
        q_r = c.rod_flow_gain * x_vr * signed_sqrt(c.supply_pressure - p_r, width)
    return q_p, q_r


@jit
def piston_pressure_for_flow(x_vp: float, q_p: float, c: PlantConstants) -> float:
    """The piston-side pressure p_p [Pa] at which opening ``x_vp`` passes flow ``q_p`` [m^3/s].

    The inverse of :func:`valve_flows` in the pressure; ``x_vp`` must not be zero.
    """
    root = q_p / (c.piston_flow_gain * x_vp)
    if x_vp >= 0.0:
        return c.supply_pressure - signed_sqrt_inverse(root, c.laminar_pressure)
    return c.tank_pressure + signed_sqrt_inverse(root, c.laminar_pressure)


@jit
def rod_pressure_for_flow(x_vr: float, q_r: float, c: PlantConstants) -> float:
    """The rod-side pressure p_r [Pa] at which opening ``x_vr`` passes flow ``q_r`` [m^3/s].

    The inverse of :func:`valve_flows` in the pressure; ``x_vr`` must not be zero.
    """
    root = q_r / (c.rod_flow_gain * x_vr)
    if x_vr >= 0.0:
        return c.tank_pressure + signed_sqrt_inverse(root, c.laminar_pressure)
    return c.supply_pressure - signed_sqrt_inverse(root, c.laminar_pressure)


@jit
def _valve_flow_slopes(
    x_vp: float, x_vr: float, p_p: float, p_r: float, c: PlantConstants
) -> tuple[float, float, float, float]:
    """Partial derivatives (dQ_p/dx_vp, dQ_p/dp_p, dQ_r/dx_vr, dQ_r/dp_r) of the flows."""
    width = c.laminar_pressure
    if x_vp >= 0.0:
        dp = c.supply_pressure - p_p
        dq_p_dx = c.piston_flow_gain * signed_sqrt(dp, width)
        dq_p_dp = -c.piston_flow_gain * x_vp * signed_sqrt_slope(dp, width)
    else:
        dp = p_p - c.tank_pressure
        dq_p_dx = c.piston_flow_gain * signed_sqrt(dp, width)
        dq_p_dp = c.piston_flow_gain * x_vp * signed_sqrt_slope(dp, width)
    if x_vr >= 0.0:
        dp = p_r - c.tank_pressure
        dq_r_dx = c.rod_flow_gain * signed_sqrt(dp, width)
        dq_r_dp = c.rod_flow_gain * x_vr * signed_sqrt_slope(dp, width)
    else:
        dp = c.supply_pressure - p_r
        dq_r_dx = c.rod_flow_gain * signed_sqrt(dp, width)
        dq_r_dp = -c.rod_flow_gain * x_vr * signed_sqrt_slope(dp, width)
    return dq_p_dx, dq_p_dp, dq_r_dx, dq_r_dp


@jit
def friction_force(v: float, c: PlantConstants) -> float:
    """Viscous and (smoothed) Coulomb friction opposing the motion, B_v v + F_c sign(v) [N]."""
    return c.viscous_friction * v + c.coulomb_friction * smooth_sign(v, c.friction_velocity)


@jit
def end_stop_force(x_p: float, v: float, c: PlantConstants) -> float:
    """Contact force of the end stops on the piston [N]: zero inside the stroke."""
    if x_p < 0.0:
        push = c.end_stop_stiffness * (-x_p) - c.end_stop_damping * v
        return max(push, 0.0)
    if x_p > c.stroke:
        push = c.end_stop_stiffness * (x_p - c.stroke) + c.end_stop_damping * v
        return -max(push, 0.0)
    return 0.0


@jit
def _end_stop_slopes(x_p: float, v: float, c: PlantConstants) -> tuple[float, float]:
    """Derivatives (dF/dx_p, dF/dv) of :func:`end_stop_force`."""
    if end_stop_force(x_p, v, c) != 0.0:
        return -c.end_stop_stiffness, -c.end_stop_damping
    return 0.0, 0.0


@jit
def piston_force(
    x_p: float, v: float, p_p: float, p_r: float, f_ext: float, c: PlantConstants
) -> float:
    """Net force on the moving mass, m dv/dt [N] (SPEC 1.2 plus end stops).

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


# --- the state equations --------------------------------------------------------------


@jit
def state_rates(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    f_ext: float,
    beta_p: float,
    beta_r: float,
    c: PlantConstants,
) -> tuple[float, float, float, float]:
    """Time derivatives of ``[x_p, v, p_p, p_r]`` at valve openings ``x_vp, x_vr``.

    The state equations of SPEC 1.2 (with end stops): ``dx_p/dt = v``, ``m dv/dt``
    from :func:`piston_force`, ``dp/dt = beta_e / V (Q - A v)`` per chamber. Every path
    evaluates the plant through this function (:func:`derivatives` for one state
    vector, the batch kernel for many scenarios side by side).

    Parameters
    ----------
    x_p, v, p_p, p_r : float
        Position [m], velocity [m/s], chamber gauge pressures [Pa].
    x_vp, x_vr : float
        Effective valve openings [-] in [-1, 1] (:func:`valve_openings`).
    f_ext : float
        External force opposing positive motion [N].
    beta_p, beta_r : float
        Effective bulk moduli of the chambers at ``p_p`` and ``p_r`` [Pa]
        (:func:`bulk_modulus`; an argument so that a caller evaluating many scenarios
        computes them in a loop of their own, apart from the vectorised rest).
    c : PlantConstants

    Returns
    -------
    tuple of float
        ``(dx_p/dt [m/s], dv/dt [m/s^2], dp_p/dt [Pa/s], dp_r/dt [Pa/s])``.
    """
    q_p, q_r = valve_flows(x_vp, x_vr, p_p, p_r, c)
    v_p, v_r = chamber_volumes(x_p, c)
    return (
        v,
        piston_force(x_p, v, p_p, p_r, f_ext, c) / c.mass,
        beta_p / v_p * (q_p - c.piston_area * v),
        beta_r / v_r * (c.rod_area * v - q_r),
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
        frequency * frequency * (_clip_unit(command) - position)
        - 2.0 * damping * frequency * speed,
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
    p_p, p_r = state[2], state[3]
    out[0], out[1], out[2], out[3] = state_rates(
        state[0], state[1], p_p, p_r, x_vp, x_vr, f_ext, bulk_modulus(p_p, c),
        bulk_modulus(p_r, c), c,
    )  # fmt: skip
    if c.spool_dynamics:
        out[4], out[5] = spool_rates(
            state[4], state[5], command[0], c.piston_spool_frequency, c.piston_spool_damping
        )
        out[6], out[7] = spool_rates(
            state[6], state[7], command[1], c.rod_spool_frequency, c.rod_spool_damping
        )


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
    volume change) vanish, and this reduces to the A and B of SPEC section 3.
    """
    a[:, :] = 0.0
    b[:, :] = 0.0
    e[:] = 0.0
    x_p, v, p_p, p_r = state[0], state[1], state[2], state[3]
    x_vp, x_vr = valve_openings(state, command, c)
    q_p, q_r = valve_flows(x_vp, x_vr, p_p, p_r, c)
    dq_p_dx, dq_p_dp, dq_r_dx, dq_r_dp = _valve_flow_slopes(x_vp, x_vr, p_p, p_r, c)
    v_p, v_r = chamber_volumes(x_p, c)
    inside = 1.0 if 0.0 < x_p < c.stroke else 0.0
    stop_dx, stop_dv = _end_stop_slopes(x_p, v, c)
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
        a[2, 4] = gain_p * _clip_unit_slope(state[4])
        a[3, 6] = gain_r * _clip_unit_slope(state[6])
        w_p, z_p = c.piston_spool_frequency, c.piston_spool_damping
        w_r, z_r = c.rod_spool_frequency, c.rod_spool_damping
        a[4, 5] = 1.0
        a[5, 4] = -w_p * w_p
        a[5, 5] = -2.0 * z_p * w_p
        a[6, 7] = 1.0
        a[7, 6] = -w_r * w_r
        a[7, 7] = -2.0 * z_r * w_r
        b[5, 0] = w_p * w_p * _clip_unit_slope(command[0])
        b[7, 1] = w_r * w_r * _clip_unit_slope(command[1])
    else:
        b[2, 0] = gain_p * _clip_unit_slope(command[0])
        b[3, 1] = gain_r * _clip_unit_slope(command[1])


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
    v_p, v_r = chamber_volumes(x_p, c)
    beta_p = beta_r = c.bulk_modulus
    _, dq_p_dp, _, dq_r_dp = _valve_flow_slopes(x_vp, x_vr, p_p, p_r, c)
    rate = max(beta_p / v_p * abs(dq_p_dp), beta_r / v_r * abs(dq_r_dp))
    stiffness = beta_p * c.piston_area**2 / v_p + beta_r * c.rod_area**2 / v_r
    rate = max(rate, math.sqrt(stiffness / c.mass))
    friction = c.viscous_friction + c.coulomb_friction * smooth_sign_slope(v, c.friction_velocity)
    rate = max(rate, friction / c.mass)
    if x_p < 0.0 or x_p > c.stroke:
        rate = max(rate, math.sqrt(c.end_stop_stiffness / c.mass) + c.end_stop_damping / c.mass)
    if c.spool_dynamics:
        rate = max(rate, c.piston_spool_frequency * (1.0 + c.piston_spool_damping))
        rate = max(rate, c.rod_spool_frequency * (1.0 + c.rod_spool_damping))
    return rate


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


# --- allocating conveniences for Python callers --------------------------------------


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
