"""Independent-metering modes and where each can hold a steady motion (quasi-static).

With the thesis' topology each 4/3 valve connects its chamber to the supply line or to the
tank line. A metering mode fixes those connections for a direction of motion (Shenouda
and Book's five modes by load quadrant):

- ``extension`` (powered): piston chamber from supply, rod chamber to tank;
- ``retraction`` (powered): rod chamber from supply, piston chamber to tank;
- ``high-side regeneration`` (extending): both chambers on the supply line, the rod
  chamber's oil joining the pump's, which delivers only ``(A_p - A_r) v``;
- ``low-side regeneration, extending`` and ``low-side regeneration, retracting``
  (overrunning loads): both chambers on the tank line, the growing chamber filled from
  tank, no pump flow;

and ``float``: both chambers on the tank line with the valves fully open, the motion left
to the load.

A mode holds a steady velocity ``v`` against a load force ``F`` if there are chamber
pressures that balance the force,
``A_p p_p - A_r p_r = F + B_v v + F_c sign(v) + m g sin(inclination)``,
and through which each valve passes its chamber's flow (``A_p v`` and ``A_r v``) within
its full opening: a valve of flow gain ``k_v`` passing ``Q`` needs a pressure drop of at
least ``(Q / k_v)^2`` (valve authority; the turbulent orifice law, whose laminar
regularisation below ``model.laminar_pressure`` the quasi-static balance leaves out).
Every pressure stays between the cavitation pressure plus a margin (absolute) and the
supply pressure plus the simulator's over-pressure margin; a chamber that passes oil to
the supply line must be above the supply pressure, one that takes oil from the tank line
below the tank pressure. Each chamber's admissible pressures are an interval, so the
forces a mode holds are an interval too (:func:`force_range`).

Examples
--------
>>> from smismo.params import SystemParameters
>>> system = SystemParameters()
>>> low, high = force_range("high-side regeneration", system, velocity=0.03)
>>> round(high / 1e3)  # kN: (A_p - A_r) p_s = 134 kN, less the valves' drops and friction
101
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.units import BAR

__all__ = [
    "CAVITATION_MARGIN",
    "MODES",
    "Connection",
    "ModeMap",
    "Ranges",
    "admissible",
    "float_velocity",
    "force_range",
    "forces_within",
    "lines_mode",
    "mode_map",
    "pressure_ranges",
    "pump_flow",
    "rod_pressure_range",
    "rod_pressures_within",
]

CAVITATION_MARGIN = 1.0 * BAR
"""Default distance of every chamber pressure above the cavitation pressure [Pa]."""
OVER_PRESSURE = 0.1
"""How far above the supply a chamber may go, as a fraction of the supply pressure [-]
(the simulator's over-pressure margin, :data:`smismo.simulation.setup.PRESSURE_MARGIN`)."""
Ranges = tuple[tuple[float, float], tuple[float, float]]
"""The piston and rod chambers' admissible pressures [Pa, gauge] (:func:`pressure_ranges`)."""


@dataclass(frozen=True, slots=True)
class Connection:
    """A mode's valve connections and direction of motion.

    Attributes
    ----------
    piston, rod : {"supply", "tank"}
        The line each chamber's valve connects it to.
    direction : int
        +1 extending, -1 retracting.
    pump : {"piston", "rod", "difference", "none"}
        What the pump delivers: ``A_p |v|``, ``A_r |v|``, ``(A_p - A_r) |v|`` or nothing
        (:func:`pump_flow`).
    """

    piston: str
    rod: str
    direction: int
    pump: str


MODES: dict[str, Connection] = {
    "extension": Connection("supply", "tank", +1, "piston"),
    "retraction": Connection("tank", "supply", -1, "rod"),
    "high-side regeneration": Connection("supply", "supply", +1, "difference"),
    "low-side regeneration, extending": Connection("tank", "tank", +1, "none"),
    "low-side regeneration, retracting": Connection("tank", "tank", -1, "none"),
}
"""The five metering modes by the connections of their valves (float: :func:`float_velocity`)."""


def pump_flow(mode: str, system: SystemParameters, velocity: float) -> float:
    """The flow [m^3/s] the pump delivers in ``mode`` at ``velocity`` [m/s] (steady)."""
    cylinder = system.cylinder
    area = {
        "piston": cylinder.piston_area,
        "rod": cylinder.rod_area,
        "difference": cylinder.piston_area - cylinder.rod_area,
        "none": 0.0,
    }[_mode(mode).pump]
    return area * abs(velocity)


def lines_mode(openings: NDArray[np.float64], velocity: NDArray[np.float64]) -> NDArray[np.int8]:
    """The metering mode the valves' lines make, per sample: its index in :data:`MODES`.

    Parameters
    ----------
    openings : ndarray, shape (N, 2)
        The valve openings ``[x_vp, x_vr]`` [-]; the piston valve opens to supply at
        positive openings, the rod valve at negative ones.
    velocity : ndarray, shape (N,)
        The piston's velocity [m/s]: both valves on the tank line is low-side
        regeneration, extending or retracting by its sign.

    Returns
    -------
    ndarray of int8, shape (N,)
        The mode's index, or -1 where a valve is closed (the axis held).
    """
    piston = np.sign(openings[:, 0])
    rod = -np.sign(openings[:, 1])  # +1: on the supply line
    names = list(MODES)
    mode = np.full(piston.shape, -1, dtype=np.int8)
    mode[(piston > 0) & (rod < 0)] = names.index("extension")
    mode[(piston < 0) & (rod > 0)] = names.index("retraction")
    mode[(piston > 0) & (rod > 0)] = names.index("high-side regeneration")
    both_tank = (piston < 0) & (rod < 0)
    mode[both_tank & (velocity >= 0.0)] = names.index("low-side regeneration, extending")
    mode[both_tank & (velocity < 0.0)] = names.index("low-side regeneration, retracting")
    return mode


def _mode(name: str) -> Connection:
    if name not in MODES:
        raise ParameterError(f"metering mode {name!r}: allowed {', '.join(MODES)}")
    return MODES[name]


def _limits(system: SystemParameters, margin: float) -> tuple[float, float]:
    """The lowest and highest chamber pressure [Pa, gauge] of a steady motion."""
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ParameterError(f"cavitation margin = {margin:g} Pa is out of range: allowed [0, inf)")
    lowest = system.model.cavitation_pressure + margin - system.fluid.atmospheric_pressure
    return lowest, system.supply.supply_pressure * (1.0 + OVER_PRESSURE)


def _chamber(
    line: str,
    inflow: bool,
    drop: float,
    system: SystemParameters,
    limits: tuple[float, float],
    least_drop: float = 0.0,
) -> tuple[float, float]:
    """The pressures [Pa] at which a chamber on ``line`` passes its flow.

    With ``drop`` [Pa] across its valve, and ``least_drop`` [Pa] more where the oil
    leaves the chamber.
    """
    lowest, highest = limits
    source = system.supply.supply_pressure if line == "supply" else system.supply.tank_pressure
    if inflow:  # oil from the line into the chamber: the chamber below the line
        return lowest, source - drop
    return source + drop + least_drop, highest


def pressure_ranges(
    mode: str,
    system: SystemParameters,
    velocity: float,
    margin: float = CAVITATION_MARGIN,
    opening: float = 1.0,
    least_drop: float = 0.0,
) -> Ranges:
    """The piston and rod chambers' admissible pressures [Pa, gauge] at ``velocity`` [m/s].

    Each an interval ``(low, high)``; empty where ``low > high``. ``opening`` [-] in
    (0, 1] is the largest opening the valves may use (1: full; less keeps authority
    in reserve for a controller): each valve's drop is ``(Q / (k_v opening))^2``, and
    ``least_drop`` [Pa] more across a valve metering oil out of its chamber (a back
    pressure that keeps the outflow controlled at low speed).

    Raises
    ------
    ParameterError
        An unknown mode, a velocity against the mode's direction, a negative margin or
        an opening outside (0, 1].
    """
    connection = _mode(mode)
    if not 0.0 < opening <= 1.0:
        raise ParameterError(f"opening = {opening:g} is out of range: allowed (0, 1]")
    if not (math.isfinite(least_drop) and least_drop >= 0.0):
        raise ParameterError(f"least_drop = {least_drop:g} Pa is out of range: allowed [0, inf)")
    if velocity * connection.direction < 0.0:
        direction = "extending (v >= 0)" if connection.direction > 0 else "retracting (v <= 0)"
        raise ParameterError(f"mode {mode!r} is {direction}: velocity = {velocity:g} m/s")
    limits = _limits(system, margin)
    cylinder = system.cylinder
    speed = abs(velocity)
    piston_drop = (cylinder.piston_area * speed / (system.piston_valve.flow_gain * opening)) ** 2
    rod_drop = (cylinder.rod_area * speed / (system.rod_valve.flow_gain * opening)) ** 2
    extending = connection.direction > 0
    return (
        _chamber(connection.piston, extending, piston_drop, system, limits, least_drop),
        _chamber(connection.rod, not extending, rod_drop, system, limits, least_drop),
    )


def _load_free_force(system: SystemParameters, velocity: float) -> float:
    """The force [N] the chambers supply besides the load: friction and weight at ``v``."""
    load = system.load
    sign = math.copysign(1.0, velocity) if velocity else 0.0
    return load.viscous_friction * velocity + load.coulomb_friction * sign + load.weight_force


def force_range(
    mode: str,
    system: SystemParameters,
    velocity: float,
    margin: float = CAVITATION_MARGIN,
    opening: float = 1.0,
    least_drop: float = 0.0,
) -> tuple[float, float]:
    """The external forces [N] (opposing positive motion) ``mode`` holds at ``velocity``.

    ``(nan, nan)`` where the chambers have no admissible pressures at all; ``opening``
    and ``least_drop`` as for :func:`pressure_ranges`.
    """
    return forces_within(
        pressure_ranges(mode, system, velocity, margin, opening, least_drop), system, velocity
    )


def forces_within(ranges: Ranges, system: SystemParameters, velocity: float) -> tuple[float, float]:
    """:func:`force_range` of the chambers' ``ranges`` at ``velocity`` [m/s]."""
    (p_low, p_high), (r_low, r_high) = ranges
    if p_low > p_high or r_low > r_high:
        return math.nan, math.nan
    cylinder = system.cylinder
    other = _load_free_force(system, velocity)
    low = cylinder.piston_area * p_low - cylinder.rod_area * r_high - other
    high = cylinder.piston_area * p_high - cylinder.rod_area * r_low - other
    return low, high


def rod_pressure_range(
    mode: str,
    system: SystemParameters,
    force: float,
    velocity: float,
    margin: float = CAVITATION_MARGIN,
    opening: float = 1.0,
    least_drop: float = 0.0,
) -> tuple[float, float]:
    """The rod-chamber pressures [Pa, gauge] at which ``mode`` holds a motion.

    At ``velocity`` [m/s] against ``force`` [N]: those of the rod chamber's own range
    whose force balance puts the piston chamber within its range too; ``low > high``
    where there are none (the mode does not hold the point). ``margin``, ``opening``
    and ``least_drop`` as for :func:`pressure_ranges`.
    """
    return rod_pressures_within(
        pressure_ranges(mode, system, velocity, margin, opening, least_drop),
        system, force, velocity,
    )  # fmt: skip


def rod_pressures_within(
    ranges: Ranges, system: SystemParameters, force: float, velocity: float
) -> tuple[float, float]:
    """:func:`rod_pressure_range` of the chambers' ``ranges``, against ``force`` [N]."""
    (p_low, p_high), (r_low, r_high) = ranges
    cylinder = system.cylinder
    net = force + _load_free_force(system, velocity)
    low = max(r_low, (cylinder.piston_area * p_low - net) / cylinder.rod_area)
    high = min(r_high, (cylinder.piston_area * p_high - net) / cylinder.rod_area)
    return low, high


def admissible(
    mode: str,
    system: SystemParameters,
    force: float,
    velocity: float,
    margin: float = CAVITATION_MARGIN,
) -> bool:
    """Whether ``mode`` holds ``velocity`` [m/s] against the external ``force`` [N]."""
    low, high = force_range(mode, system, velocity, margin)
    return bool(low <= force <= high)


def float_velocity(system: SystemParameters, force: float) -> float:
    """The steady velocity [m/s] the load ``force`` [N] drives with both chambers on tank.

    Both valves fully open to the tank line (the float mode): the chambers' pressures
    follow from the flows, the velocity from the force balance; 0 where the load cannot
    overcome the Coulomb friction and the tank pressure's net force. Cavitation is not
    checked here (a chamber filled from tank is below the tank pressure).
    """
    cylinder = system.cylinder
    p_t = system.supply.tank_pressure
    k_p, k_r = system.piston_valve.flow_gain, system.rod_valve.flow_gain

    def residual(v: float) -> float:
        drop_p = (cylinder.piston_area * v / k_p) ** 2
        drop_r = (cylinder.rod_area * v / k_r) ** 2
        sign = 1.0 if v > 0 else -1.0
        p_p = p_t - sign * drop_p  # extending: the piston chamber fills from tank
        p_r = p_t + sign * drop_r  # extending: the rod chamber empties to tank
        return (
            cylinder.piston_area * p_p
            - cylinder.rod_area * p_r
            - force
            - _load_free_force(system, v)
        )

    at_rest_up, at_rest_down = residual(1e-12), residual(-1e-12)
    if at_rest_up <= 0.0 <= at_rest_down:
        return 0.0
    direction = 1.0 if at_rest_up > 0.0 else -1.0
    low, high = 0.0, 1.0
    while residual(direction * high) * direction > 0.0:
        high *= 2.0
        if high > 1e3:
            raise ParameterError(f"float: no steady velocity against {force:g} N")
    for _ in range(200):
        middle = 0.5 * (low + high)
        if residual(direction * middle) * direction > 0.0:
            low = middle
        else:
            high = middle
    return direction * 0.5 * (low + high)


@dataclass(frozen=True, slots=True)
class ModeMap:
    """Which modes hold each (velocity, force) of a grid.

    Attributes
    ----------
    velocities : ndarray, shape (V,)
        [m/s].
    forces : ndarray, shape (F,)
        External force [N].
    holds : dict of str to ndarray, shape (F, V)
        Per mode: whether it holds each point (a mode does not hold velocities against
        its direction).
    margin : float
        The cavitation margin [Pa].
    """

    velocities: NDArray[np.float64]
    forces: NDArray[np.float64]
    holds: dict[str, NDArray[np.bool_]]
    margin: float


def mode_map(
    system: SystemParameters,
    velocities: NDArray[np.float64],
    forces: NDArray[np.float64],
    margin: float = CAVITATION_MARGIN,
) -> ModeMap:
    """:func:`admissible` of every mode on the grid ``forces`` x ``velocities``."""
    v = np.asarray(velocities, dtype=float)
    f = np.asarray(forces, dtype=float)
    holds: dict[str, NDArray[np.bool_]] = {}
    for name, connection in MODES.items():
        grid = np.zeros((f.size, v.size), dtype=bool)
        for j, velocity in enumerate(v):
            if velocity * connection.direction < 0.0 or velocity == 0.0:
                continue
            low, high = force_range(name, system, float(velocity), margin)
            grid[:, j] = (f >= low) & (f <= high)
        holds[name] = grid
    return ModeMap(velocities=v, forces=f, holds=holds, margin=float(margin))
