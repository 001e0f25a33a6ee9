"""Regularised elementary functions of the plant laws: the orifice root and sign(v).

See :mod:`smismo.plant` for why and how each is regularised.
"""

from __future__ import annotations

import math

from smismo._jit import jit
from smismo.plant.layout import VALVE_LIMIT

__all__ = [
    "clip_unit",
    "clip_unit_slope",
    "overlap",
    "overlap_inverse",
    "overlap_slope",
    "signed_sqrt",
    "signed_sqrt_inverse",
    "signed_sqrt_slope",
    "smooth_sign",
    "smooth_sign_slope",
]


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
def clip_unit(value: float) -> float:
    """``value`` clipped to [-1, 1] (a valve opening or command) [-]."""
    return min(VALVE_LIMIT, max(-VALVE_LIMIT, value))


@jit
def clip_unit_slope(value: float) -> float:
    """Derivative of :func:`clip_unit` [-]: 1 inside [-1, 1], 0 outside."""
    return 1.0 if abs(value) <= VALVE_LIMIT else 0.0


@jit
def overlap(opening: float, dead_band: float) -> float:
    """The flow opening [-] of an overlapped spool at ``opening`` [-] in [-1, 1].

    No flow within ``dead_band`` [-] of centre, then a straight line to full flow at
    full opening (a data sheet's flow characteristic of an overlapped spool):
    ``sign(x) max(|x| - d, 0) / (1 - d)``. Without a dead band, the opening itself.
    """
    if dead_band == 0.0:
        return opening
    return math.copysign(max(abs(opening) - dead_band, 0.0) / (1.0 - dead_band), opening)


@jit
def overlap_slope(opening: float, dead_band: float) -> float:
    """Derivative of :func:`overlap` [-]: 0 within the dead band, ``1 / (1 - d)`` beyond."""
    if dead_band == 0.0:
        return 1.0
    return 0.0 if abs(opening) <= dead_band else 1.0 / (1.0 - dead_band)


@jit
def overlap_inverse(flow_opening: float, dead_band: float) -> float:
    """The spool opening [-] whose :func:`overlap` is ``flow_opening`` (outside the band)."""
    if dead_band == 0.0 or flow_opening == 0.0:
        return flow_opening
    return math.copysign(dead_band + (1.0 - dead_band) * abs(flow_opening), flow_opening)
