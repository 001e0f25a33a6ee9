"""The oil with its entrained air: the effective bulk modulus of thesis eq. 4.9."""

from __future__ import annotations

from smismo._jit import jit
from smismo._vecmath import power
from smismo.plant.constants import PlantConstants

__all__ = ["bulk_modulus", "bulk_modulus_parts", "bulk_modulus_slope"]


@jit
def bulk_modulus_parts(p: float, c: PlantConstants) -> tuple[float, float]:
    """Effective bulk modulus at gauge pressure ``p`` [Pa] as ``(N, D)`` with ``beta_e = N / D``.

    Eq. 4.9, ``1 / beta_e = 1 / beta_0 + air / (n p_abs)`` with the air's volume share
    ``air = 1 / (R (p_abs / p_atm)^(1/n) + 1)``, ``R = (1 - eps_a) / eps_a``, written as
    ``beta_e = beta_0 K / (K + beta_0)``, ``K = (R (p_abs / p_atm)^(1/n) + 1) n p_abs``
    [Pa] (the air's stiffness): ``N = beta_0 K`` [Pa^2] and ``D = K + beta_0`` [Pa], one
    division instead of four, which the state equations share between both chambers
    (:func:`smismo.plant.state_rates`). Without air ``N = beta_0`` [Pa] and ``D = 1`` [-].
    Below the cavitation pressure (absolute) the numerator tapers to zero at absolute
    vacuum.

    Straight-line code (each choice a selection between values, the power function
    :func:`smismo._vecmath.power`): the form a compiler vectorises across chambers. The
    guards keep the unused branch finite.
    """
    absolute = p + c.atmospheric_pressure
    positive = absolute if absolute > 0.0 else 1.0
    aerated = c.air_content > 0.0
    expansion = power(positive * c.inverse_atmospheric, c.inverse_index)
    stiffness = (c.air_ratio * expansion + 1.0) * (c.polytropic_index * positive)
    numerator = c.bulk_modulus * stiffness if aerated else c.bulk_modulus
    denominator = stiffness + c.bulk_modulus if aerated else 1.0
    y = absolute * c.inverse_cavitation
    numerator = numerator * (y * (2.0 - y)) if y < 1.0 else numerator
    return (numerator if absolute > 0.0 else 0.0), denominator


@jit
def bulk_modulus(p: float, c: PlantConstants) -> float:
    """Effective bulk modulus beta_e of a chamber at gauge pressure ``p`` [Pa] (eq. 4.9).

    With air content 0 this is the constant beta_0 (the limit of eq. 4.9). Below the
    cavitation pressure (absolute) it tapers to zero at absolute vacuum.
    """
    numerator, denominator = bulk_modulus_parts(p, c)
    return numerator / denominator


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
        ratio = c.air_ratio
        expansion = power(absolute * c.inverse_atmospheric, c.inverse_index)
        air = 1.0 / (ratio * expansion + 1.0)
        air_slope = -air * air * ratio * expansion / (index * absolute)
        compliance = air / (index * absolute)
        compliance_slope = (air_slope * absolute - air) / (index * absolute * absolute)
        beta = 1.0 / (1.0 / c.bulk_modulus + compliance)
        slope = -beta * beta * compliance_slope
    y = absolute * c.inverse_cavitation
    if y < 1.0:
        taper = y * (2.0 - y)
        taper_slope = (2.0 - 2.0 * y) * c.inverse_cavitation
        slope = slope * taper + beta * taper_slope
    return slope
