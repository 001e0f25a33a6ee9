"""Operating points: the steady states a SMISMO system can hold (docs: *The model*).

A steady state has constant velocity and constant pressures, hence ``Q_p = A_p v`` and
``Q_r = A_r v`` and a force balance. Two ways to fix one:

- :func:`find_operating_point`: given the velocity, load, position, mounting and ONE chamber
  pressure, the other pressure and both valve openings follow (the thesis' tables).
- :func:`steady_state`: given both valve openings and the load, the velocity and both
  pressures follow (thesis Table 4.1).

Every equation used here is a function of :mod:`smismo.plant`, so a trimmed point is an
exact zero of the plant's derivative.

Examples
--------
>>> from smismo.params import SystemParameters
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> print(f"p_p = {op.piston_pressure / 1e5:.1f} bar, x_vp = {op.piston_opening:.3f}")
p_p = 77.7 bar, x_vp = 0.356
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import OperatingCondition, SystemParameters
from smismo.units import BAR, KILONEWTON, LITRE_PER_MINUTE

__all__ = [
    "Line",
    "OperatingPoint",
    "find_operating_point",
    "operating_point_for",
    "steady_state",
]

Line = Literal["supply", "tank"]
"""A line a valve connects its chamber to."""

_BRACKET_START = 0.1
"""First velocity bracket of the fixed-opening solve [m/s]."""
_BRACKET_GROWTH = 2.0
_BRACKET_STEPS = 80


@dataclass(frozen=True, kw_only=True, slots=True)
class OperatingPoint:
    """A steady state of the plant, the point :func:`smismo.linear.linearise` expands about.

    Attributes
    ----------
    system : SystemParameters
        The system (mounting included) this point belongs to.
    position : float
        Piston position x_p [m].
    velocity : float
        Piston velocity v [m/s].
    piston_pressure, rod_pressure : float
        Chamber gauge pressures p_p, p_r [Pa].
    piston_opening, rod_opening : float
        Valve openings x_vp, x_vr [-].
    piston_flow, rod_flow : float
        Valve flows Q_p (into the piston chamber), Q_r (out of the rod chamber) [m^3/s].
    external_force : float
        External load force F_ext [N].
    """

    system: SystemParameters
    position: float
    velocity: float
    piston_pressure: float
    rod_pressure: float
    piston_opening: float
    rod_opening: float
    piston_flow: float
    rod_flow: float
    external_force: float

    def state(self) -> NDArray[np.float64]:
        """Plant state at this point, shape (4,) or (8,) with spool dynamics (SI units)."""
        values = [self.position, self.velocity, self.piston_pressure, self.rod_pressure]
        if self.system.model.spool_dynamics:
            values += [self.piston_opening, 0.0, self.rod_opening, 0.0]
        return np.array(values)

    def command(self) -> NDArray[np.float64]:
        """Valve commands ``[x_vp, x_vr]`` at this point, shape (2,) [-]."""
        return np.array([self.piston_opening, self.rod_opening])

    def as_dict(self) -> dict[str, float]:
        """The point in SI units, keyed by the thesis' symbols."""
        return {
            "p_p": self.piston_pressure,
            "p_r": self.rod_pressure,
            "x_vp": self.piston_opening,
            "x_vr": self.rod_opening,
            "Q_p": self.piston_flow,
            "Q_r": self.rod_flow,
            "v": self.velocity,
            "x_p": self.position,
        }


def find_operating_point(
    system: SystemParameters,
    *,
    velocity: float,
    external_force: float,
    position: float | None = None,
    rod_pressure: float | None = None,
    piston_pressure: float | None = None,
    lines: tuple[Line | None, Line | None] = (None, None),
    over_pressure: float = 0.0,
    highest_pressure: float | None = None,
) -> OperatingPoint:
    """Find the steady state moving at ``velocity`` with one chamber pressure given.

    Parameters
    ----------
    system : SystemParameters
        The system, its mounting included.
    velocity : float
        Piston velocity v [m/s], either sign.
    external_force : float
        External force F_ext opposing positive motion [N].
    position : float, optional
        Piston position x_p [m], within the stroke; mid-stroke by default.
    rod_pressure, piston_pressure : float, optional
        Exactly one: the given chamber gauge pressure [Pa].
    lines : (str or None, str or None)
        The line, ``"supply"`` or ``"tank"``, the piston and the rod valve connect their
        chambers to (a metering mode, :mod:`smismo.analysis.mode_ranges`); None: the one that
        needs the smaller opening (the thesis' points).
    over_pressure : float
        How far above the supply pressure a chamber may be, as a fraction of it [-]: a
        chamber that passes oil into the supply line (high-side regeneration) is above it.
    highest_pressure : float, optional
        The highest chamber pressure allowed [Pa], instead of the supply pressure and
        ``over_pressure``: on a line whose pressure follows the load, a chamber open to
        the tank may be above the line (:mod:`smismo.supplied`).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    UnreachableOperatingPoint
        If the other pressure falls outside [0, p_s] or an opening beyond [-1, 1]; the
        message says which limit and by how much.
    ParameterError
        If the position is outside the stroke or not exactly one pressure is given.
    """
    if (rod_pressure is None) == (piston_pressure is None):
        raise ParameterError("give exactly one of rod_pressure and piston_pressure")
    for line in lines:
        if line not in (None, "supply", "tank"):
            raise ParameterError(f"valve line {line!r}: allowed supply, tank or None")
    if not 0.0 <= over_pressure <= 1.0:
        raise ParameterError(f"over_pressure = {over_pressure:g} is out of range: allowed [0, 1]")
    highest = system.supply.supply_pressure * (1.0 + over_pressure)
    if highest_pressure is not None:
        highest = float(highest_pressure)
    x_p = _checked_position(system, position)
    c = plant.plant_constants(system)
    context = f"v = {velocity:g} m/s, F_ext = {external_force / KILONEWTON:g} kN"
    # The net force is linear in each pressure: solve it for the one not given.
    if rod_pressure is not None:
        _check_pressure(highest, "p_r", rod_pressure, context, given=True)
        p_r = float(rod_pressure)
        p_p = -plant.piston_force(x_p, velocity, 0.0, p_r, external_force, c) / c.piston_area
        _check_pressure(highest, "p_p", p_p, context)
    else:
        assert piston_pressure is not None
        _check_pressure(highest, "p_p", piston_pressure, context, given=True)
        p_p = float(piston_pressure)
        p_r = plant.piston_force(x_p, velocity, p_p, 0.0, external_force, c) / c.rod_area
        _check_pressure(highest, "p_r", p_r, context)
    q_p, q_r = c.piston_area * velocity, c.rod_area * velocity
    x_vp = _opening_for_flow(system, "x_vp", q_p, p_p, p_r, context, lines[0])
    x_vr = _opening_for_flow(system, "x_vr", q_r, p_p, p_r, context, lines[1])
    return OperatingPoint(
        system=system,
        position=x_p,
        velocity=float(velocity),
        piston_pressure=p_p,
        rod_pressure=p_r,
        piston_opening=x_vp,
        rod_opening=x_vr,
        piston_flow=q_p,
        rod_flow=q_r,
        external_force=float(external_force),
    )


def operating_point_for(system: SystemParameters, condition: OperatingCondition) -> OperatingPoint:
    """Find the operating point described by an :class:`~smismo.params.OperatingCondition`."""
    return find_operating_point(
        system,
        velocity=condition.velocity,
        external_force=condition.external_force,
        position=condition.position,
        rod_pressure=condition.rod_pressure,
        piston_pressure=condition.piston_pressure,
    )


def steady_state(
    system: SystemParameters,
    *,
    openings: tuple[float, float],
    external_force: float,
    position: float | None = None,
) -> OperatingPoint:
    """Find the steady state the plant settles in with both valve openings held fixed.

    The net force at steady state decreases monotonically with the velocity (pressures
    follow from the flows), so the velocity is the unique root of a bracketed 1-D problem.

    Parameters
    ----------
    system : SystemParameters
    openings : tuple of float
        Valve openings ``(x_vp, x_vr)`` [-], each in [-1, 1], not both zero.
    external_force : float
        External force F_ext [N].
    position : float, optional
        Piston position x_p [m]; mid-stroke by default.

    Returns
    -------
    OperatingPoint

    Raises
    ------
    UnreachableOperatingPoint
        If a resulting pressure lies outside [0, p_s].
    ParameterError
        If an opening is outside [-1, 1], both are zero, or the position is off the stroke.
    """
    x_vp, x_vr = (float(value) for value in openings)
    for name, value in (("x_vp", x_vp), ("x_vr", x_vr)):
        if not -1.0 <= value <= 1.0:
            raise ParameterError(f"{name} = {value:g} is out of range: allowed [-1, 1]")
    if x_vp == 0.0 and x_vr == 0.0:
        raise ParameterError("both valves closed (x_vp = x_vr = 0): the steady state is not unique")
    x_p = _checked_position(system, position)
    c = plant.plant_constants(system)

    def pressures(v: float) -> tuple[float, float]:
        if x_vp == 0.0:  # blocked piston chamber: v = 0, p_p from the force balance
            p_r = plant.rod_pressure_for_flow(x_vr, 0.0, c)
            return -plant.piston_force(x_p, 0.0, 0.0, p_r, external_force, c) / c.piston_area, p_r
        p_p = plant.piston_pressure_for_flow(x_vp, c.piston_area * v, c)
        if x_vr == 0.0:
            return p_p, plant.piston_force(x_p, 0.0, p_p, 0.0, external_force, c) / c.rod_area
        return p_p, plant.rod_pressure_for_flow(x_vr, c.rod_area * v, c)

    def residual(v: float) -> float:
        p_p, p_r = pressures(v)
        return float(plant.piston_force(x_p, v, p_p, p_r, external_force, c))

    velocity = 0.0 if 0.0 in (x_vp, x_vr) else _bracketed_root(residual)
    p_p, p_r = pressures(velocity)
    context = f"x_vp = {x_vp:g}, x_vr = {x_vr:g}, F_ext = {external_force / KILONEWTON:g} kN"
    _check_pressure(system.supply.supply_pressure, "p_p", p_p, context)
    _check_pressure(system.supply.supply_pressure, "p_r", p_r, context)
    q_p, q_r = plant.valve_flows(x_vp, x_vr, p_p, p_r, c)
    return OperatingPoint(
        system=system,
        position=x_p,
        velocity=velocity,
        piston_pressure=p_p,
        rod_pressure=p_r,
        piston_opening=x_vp,
        rod_opening=x_vr,
        piston_flow=q_p,
        rod_flow=q_r,
        external_force=float(external_force),
    )


def _bracketed_root(function: Callable[[float], float]) -> float:
    """Root of a decreasing function of the velocity [m/s], bracketed by growing steps."""
    from scipy.optimize import brentq  # here: the operating points by velocity need none

    low, high = -_BRACKET_START, _BRACKET_START
    for _ in range(_BRACKET_STEPS):
        if function(low) >= 0.0 >= function(high):
            return float(brentq(function, low, high, xtol=1e-15, rtol=4.0 * np.finfo(float).eps))
        low, high = low * _BRACKET_GROWTH, high * _BRACKET_GROWTH
    raise UnreachableOperatingPoint(
        "no steady state: the net force does not change sign for any velocity",
        quantity="v",
        value=math.inf,
        limit=high,
    )


def _checked_position(system: SystemParameters, position: float | None) -> float:
    stroke = system.cylinder.stroke
    if position is None:
        return system.cylinder.mid_stroke
    x_p = float(position)
    if not 0.0 <= x_p <= stroke:
        raise ParameterError(
            f"position x_p = {x_p:g} m is outside the stroke: allowed [0, {stroke:g}] m"
        )
    return x_p


_PRESSURE_NAMES = {"p_p": "piston-side pressure p_p", "p_r": "rod-side pressure p_r"}


def _check_pressure(
    supply: float, symbol: str, value: float, context: str, *, given: bool = False
) -> None:
    """Check a chamber pressure against [0, ``supply``] [Pa]."""
    name = _PRESSURE_NAMES[symbol]
    if math.isnan(value):
        raise ParameterError(f"{name} is not a number")
    if 0.0 <= value <= supply:
        return
    limit = 0.0 if value < 0.0 else supply
    where = "below 0 bar (cavitation)" if value < 0.0 else f"above the supply {supply / BAR:g} bar"
    if given:
        raise ParameterError(
            f"given {name} = {value / BAR:g} bar is out of range: allowed [0, {supply / BAR:g}] bar"
        )
    raise UnreachableOperatingPoint(
        f"operating point unreachable ({context}): {name} would be {value / BAR:.4g} bar, "
        f"{where} by {abs(value - limit) / BAR:.3g} bar",
        quantity=symbol,
        value=value,
        limit=limit,
    )


_VALVES = {"x_vp": ("piston valve", 0), "x_vr": ("rod valve", 1)}
"""Each opening's valve name and its index in the flows of :func:`smismo.plant.valve_flows`."""


def _opening_for_flow(
    system: SystemParameters,
    symbol: str,
    flow: float,
    p_p: float,
    p_r: float,
    context: str,
    line: Line | None = None,
) -> float:
    """Opening of one valve passing ``flow`` [m^3/s] at the chamber pressures [Pa].

    The flow is linear in the opening on each side of zero (the sign picks the line), so
    the per-unit flows at +1 and -1 give both candidates; the physical one has the sign
    its line requires, and of two the smaller, unless ``line`` names the one to take.
    """
    c = plant.plant_constants(system)
    valve, side = _VALVES[symbol]
    if flow == 0.0:
        return 0.0
    per_unit_open = plant.valve_flows(1.0, 1.0, p_p, p_r, c)[side]
    per_unit_reverse = plant.valve_flows(-1.0, -1.0, p_p, p_r, c)[side]
    # The piston valve opens to supply at positive openings, the rod valve at negative ones.
    positive, negative = ("supply", "tank") if side == 0 else ("tank", "supply")
    candidates = []
    if per_unit_open != 0.0 and flow / per_unit_open >= 0.0 and line in (None, positive):
        candidates.append(flow / per_unit_open)
    if per_unit_reverse != 0.0 and -flow / per_unit_reverse <= 0.0 and line in (None, negative):
        candidates.append(-flow / per_unit_reverse)
    litres_per_minute = abs(flow) / LITRE_PER_MINUTE
    if not candidates:
        pressure = p_p if side == 0 else p_r
        raise UnreachableOperatingPoint(
            f"operating point unreachable ({context}): the {valve} cannot pass "
            f"{litres_per_minute:.3g} l/min at a chamber pressure of {pressure / BAR:.4g} bar "
            f"(tank {system.supply.tank_pressure / BAR:g} bar, "
            f"supply {system.supply.supply_pressure / BAR:g} bar)",
            quantity=symbol,
            value=math.inf,
            limit=1.0,
        )
    opening = min(candidates, key=abs)
    if abs(opening) > 1.0:
        limit = math.copysign(1.0, opening)
        raise UnreachableOperatingPoint(
            f"operating point unreachable ({context}): {valve} opening {symbol} would be "
            f"{opening:.3g}, "
            f"beyond the limit {limit:+g} by {abs(opening) - 1.0:.3g} "
            f"(the valve is too small for {litres_per_minute:.3g} l/min at these pressures)",
            quantity=symbol,
            value=opening,
            limit=limit,
        )
    return opening
