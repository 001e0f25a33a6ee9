"""Operating points and linear models of an axis on a supply of its own (docs: *Supplies*).

On the constant source the line's pressure is a parameter. On a pump that follows the
load it is a state, and so are the pump's displacement and the load-sensing signal: the
steady state the axis holds fixes theirs too, and a linear model about it gains their
modes, coupled to the axis' through the valve open to the line.

- :func:`find_supplied_point` trims the axis as :func:`~smismo.trim.find_operating_point`
  does, at the line's own steady pressure (:func:`~smismo.plant.supply.steady_line`): a
  variable pump within its regulation band above its set point (load sensing: the load
  pressure plus the margin), where the displacement delivers what the axis draws (at
  rest none: the pump at zero displacement, its standby); a fixed pump's relief valve
  passing the rest.
- :func:`linearise_supplied` expands the axis and its line about that point
  (:func:`~smismo.plant.line_jacobian.supplied_jacobian`).

An accumulator's charging pump switches, so its line has no steady state: the point is
taken at a given line pressure with the pump's mean delivery equal to the draw, which
leaves the line's pressure as an integrator of the draw through the gas' compliance.

Examples
--------
>>> import dataclasses
>>> from smismo.params import SystemParameters
>>> system = SystemParameters()
>>> system = dataclasses.replace(system, supply=dataclasses.replace(system.supply,
...                                                                 kind="load-sensing"))
>>> point = find_supplied_point(system, velocity=0.03, external_force=100e3,
...                             rod_pressure=20e5)
>>> print(f"p_s = {point.line_pressure / 1e5:.1f} bar over p_p = "
...       f"{point.axis.piston_pressure / 1e5:.1f} bar")
p_s = 96.2 bar over p_p = 77.7 bar
>>> linearise_supplied(point).state_labels
['v', 'p_p', 'p_r', 'p_s', 'displacement', 'p_ls']
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.linear import named_model, state_names
from smismo.params import OperatingCondition, SystemParameters
from smismo.plant.line_jacobian import line_state_names, supplied_jacobian
from smismo.plant.machine import axis_draw
from smismo.plant.supply import (
    ACCUMULATOR,
    CONSTANT,
    SupplyConstants,
    steady_line,
    supply_constants,
)
from smismo.trim import Line, OperatingPoint, find_operating_point
from smismo.units import BAR, LITRE_PER_MINUTE

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "SuppliedPoint",
    "find_supplied_point",
    "linearise_supplied",
    "supplied_point_for",
]

_ITERATIONS = 8
"""Passes of the line's pressure through the axis' trim; two settle it (module notes)."""


@dataclass(frozen=True, kw_only=True, slots=True)
class SuppliedPoint:
    """A steady state of an axis and its supply line.

    Attributes
    ----------
    system : SystemParameters
        The system with its own supply.
    axis : OperatingPoint
        The axis' steady state at the line's pressure: its ``system`` is ``system`` on a
        constant source at ``line_pressure``.
    line_pressure : float
        p_s [Pa], gauge.
    displacement : float
        The variable pump's relative displacement eps [-], the accumulator's charging
        pump's mean duty [-], 1 for a fixed pump.
    signal_pressure : float
        The load-sensing signal p_ls [Pa]: the axis' load pressure.
    draw : float
        The flow the axis draws from the line [m^3/s].
    relief_flow : float
        The relief valve's flow [m^3/s].
    """

    system: SystemParameters
    axis: OperatingPoint
    line_pressure: float
    displacement: float
    signal_pressure: float
    draw: float
    relief_flow: float

    def line(self) -> NDArray[np.float64]:
        """The line's state ``[p_s, eps, p_ls, charging]`` [Pa, -, Pa, -] at this point.

        The accumulator's charging pump runs its mean duty (module notes).
        """
        charging = self.displacement if self.system.supply.kind == "accumulator" else 0.0
        return np.array([self.line_pressure, self.displacement, self.signal_pressure, charging])

    def as_dict(self) -> dict[str, float]:
        """The point in SI units: the axis' symbols and the line's."""
        return {
            **self.axis.as_dict(),
            "p_s": self.line_pressure,
            "displacement": self.displacement,
            "p_ls": self.signal_pressure,
            "Q_s": self.draw,
            "Q_relief": self.relief_flow,
        }


def _on_line(system: SystemParameters, p_s: float) -> SystemParameters:
    """``system`` on a constant source at ``p_s`` [Pa]: the axis as its line feeds it."""
    supply = dataclasses.replace(system.supply, kind="constant", supply_pressure=p_s)
    return dataclasses.replace(system, supply=supply)


def _steady_line(
    draw: float, load: float, s: SupplyConstants, context: str
) -> tuple[float, float, float]:
    """``(p_s [Pa], eps [-], Q_relief [m^3/s])`` of :func:`~smismo.plant.supply.steady_line`."""
    p_s, displacement, relief, code = steady_line(draw, load, s)
    delivered = s.volumetric_efficiency * s.pump_flow
    if code == 1:
        raise UnreachableOperatingPoint(
            f"no steady supply ({context}): the axis draws {draw / LITRE_PER_MINUTE:.4g} "
            f"l/min, more than the pump delivers ({delivered / LITRE_PER_MINUTE:.4g} l/min)",
            quantity="Q_s",
            value=draw,
            limit=delivered,
        )
    if code == 2:
        raise UnreachableOperatingPoint(
            f"no steady supply ({context}): the axis pushes "
            f"{-draw / LITRE_PER_MINUTE:.3g} l/min into the line, which only its relief "
            "valve could take",
            quantity="Q_s",
            value=draw,
            limit=0.0,
        )
    return p_s, displacement, relief


def find_supplied_point(
    system: SystemParameters,
    *,
    velocity: float,
    external_force: float,
    position: float | None = None,
    rod_pressure: float | None = None,
    piston_pressure: float | None = None,
    lines: tuple[Line | None, Line | None] = (None, None),
    line_pressure: float | None = None,
) -> SuppliedPoint:
    """Find the steady state of the axis and its line, moving at ``velocity``.

    Parameters
    ----------
    system : SystemParameters
        The system and its supply (any kind; the constant source gives its ``p_s``).
    velocity, external_force, position, rod_pressure, piston_pressure, lines
        As :func:`~smismo.trim.find_operating_point`: v [m/s], F_ext [N], x_p [m], one
        chamber gauge pressure [Pa] and the valves' lines.
    line_pressure : float, optional
        The accumulator's line pressure [Pa], within its cut-in and cut-out pressures;
        by default their middle. Only for the accumulator, whose line has no steady state.

    Returns
    -------
    SuppliedPoint

    Raises
    ------
    UnreachableOperatingPoint
        If the axis cannot hold the motion at the line's pressure, or the pump cannot
        deliver its draw; the message says which and by how much.
    ParameterError
        For the arguments :func:`~smismo.trim.find_operating_point` refuses, and a
        ``line_pressure`` for another kind than the accumulator or outside its switch's
        range.
    """
    supply = system.supply
    s = supply_constants(supply, system.fluid.atmospheric_pressure)
    if line_pressure is not None and s.kind != ACCUMULATOR:
        raise ParameterError(
            f"line_pressure is for the accumulator only: supply.kind is {supply.kind!r}"
        )
    p_s = supply.supply_pressure
    if s.kind == ACCUMULATOR:
        low, high = supply.cut_in_pressure, supply.cut_out_pressure
        p_s = 0.5 * (low + high) if line_pressure is None else float(line_pressure)
        if not low <= p_s <= high:
            raise ParameterError(
                f"line_pressure = {p_s / BAR:g} bar is out of range: allowed "
                f"[{low / BAR:g}, {high / BAR:g}] bar (the accumulator's cut-in to cut-out)"
            )
    context = f"{supply.kind} supply, v = {velocity:g} m/s"
    draw = load = relief = 0.0
    displacement = 1.0
    for _ in range(_ITERATIONS):
        # A chamber open to the tank may be above a line that follows the load.
        axis = find_operating_point(
            _on_line(system, p_s), velocity=velocity, external_force=external_force,
            position=position, rod_pressure=rod_pressure, piston_pressure=piston_pressure,
            lines=lines, highest_pressure=max(p_s, supply.supply_pressure),
        )  # fmt: skip
        c = plant.plant_constants(axis.system)
        draw, load = axis_draw(axis.piston_opening, axis.rod_opening, axis.piston_pressure,
                               axis.rod_pressure, p_s, c)  # fmt: skip
        if s.kind == CONSTANT:
            break
        if s.kind == ACCUMULATOR:  # the line's pressure is given; the pump's duty follows
            displacement = _steady_line(draw, load, s, context)[1]
            break
        previous = p_s
        p_s, displacement, relief = _steady_line(draw, load, s, context)
        if abs(p_s - previous) <= 1e-12 * abs(p_s):
            break
    else:
        raise UnreachableOperatingPoint(
            f"no steady supply ({context}): the line's pressure does not settle",
            quantity="p_s",
            value=p_s,
            limit=supply.supply_pressure,
        )
    return SuppliedPoint(
        system=system,
        axis=axis,
        line_pressure=p_s,
        displacement=displacement,
        signal_pressure=load,
        draw=draw,
        relief_flow=relief,
    )


def supplied_point_for(
    system: SystemParameters, condition: OperatingCondition, line_pressure: float | None = None
) -> SuppliedPoint:
    """:func:`find_supplied_point` at an :class:`~smismo.params.OperatingCondition`."""
    return find_supplied_point(
        system,
        velocity=condition.velocity,
        external_force=condition.external_force,
        position=condition.position,
        rod_pressure=condition.rod_pressure,
        piston_pressure=condition.piston_pressure,
        line_pressure=line_pressure,
    )


def linearise_supplied(
    point: SuppliedPoint, *, include_position: bool = False, include_load: bool = False
) -> ct.StateSpace:
    """Linearise the axis and its line at a :class:`SuppliedPoint`.

    Parameters
    ----------
    point : SuppliedPoint
    include_position, include_load : bool
        As :func:`~smismo.linear.linearise`: keep ``x_p``; add ``F_ext`` [N] as an input.

    Returns
    -------
    control.StateSpace
        The states of :func:`~smismo.linear.linearise`, then the line's (SI units): ``p_s``
        for every kind but the constant source, ``displacement`` for the variable pumps,
        ``p_ls`` for load sensing. Inputs ``x_vp, x_vr[, F_ext]``, outputs the states; all
        signals are deviations from the point. The pressure-compensated pump is at its
        fixed set point (a planned one is an input the model does not have).
    """
    s = supply_constants(point.system.supply, point.system.fluid.atmospheric_pressure)
    c = plant.plant_constants(point.axis.system)
    a, b, e = supplied_jacobian(point.axis.state(), point.axis.command(),
                                point.axis.external_force, point.line(), c, s)  # fmt: skip
    if not include_position:
        a, b, e = a[1:, 1:], b[1:, :], e[1:]
    states = state_names(point.axis, include_position=include_position)
    states += list(line_state_names(s))
    return named_model(a, b, e, states, include_load=include_load, name="smismo_supplied")
