"""Short, unit-bearing descriptions of systems and operating points for captions."""

from __future__ import annotations

import math

from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import OperatingPoint
from smismo.units import BAR, KILONEWTON

__all__ = ["describe_condition", "describe_mounting", "describe_operating_point"]


def describe_mounting(system: SystemParameters) -> str:
    """``"horizontal"``, ``"vertical"`` or ``"inclined 30 deg"``."""
    load = system.load
    if load.vertical:
        return "vertical"
    if load.inclination == 0.0:
        return "horizontal"
    return f"inclined {math.degrees(load.inclination):.3g} deg"


def _system(system: SystemParameters) -> str:
    return (
        f"{describe_mounting(system)}, m = {system.load.mass:g} kg, "
        f"air content {100 * system.fluid.air_content:g} %"
    )


def describe_condition(system: SystemParameters, condition: OperatingCondition) -> str:
    """The steady motion and the system it applies to, in engineering units."""
    if condition.rod_pressure is not None:
        given = f"p_r = {condition.rod_pressure / BAR:g} bar"
    else:
        assert condition.piston_pressure is not None
        given = f"p_p = {condition.piston_pressure / BAR:g} bar"
    return (
        f"v = {condition.velocity:g} m/s, F_ext = {condition.external_force / KILONEWTON:g} kN, "
        f"{given}; {_system(system)}"
    )


def describe_operating_point(op: OperatingPoint) -> str:
    """The operating point in engineering units."""
    return (
        f"x_p = {op.position:.3g} m, v = {op.velocity:.3g} m/s, "
        f"F_ext = {op.external_force / KILONEWTON:g} kN, p_p = {op.piston_pressure / BAR:.4g} bar, "
        f"p_r = {op.rod_pressure / BAR:.4g} bar, x_vp = {op.piston_opening:.3f}, "
        f"x_vr = {op.rod_opening:.3f}; {_system(op.system)}"
    )
