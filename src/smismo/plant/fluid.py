"""The oil with its entrained air: the effective bulk modulus of thesis eq. 4.9."""

from __future__ import annotations

from smismo._jit import jit
from smismo.plant.constants import PlantConstants

__all__ = ["air_expansion", "bulk_modulus", "bulk_modulus_slope", "bulk_modulus_with"]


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
