"""Regularised elementary functions of the plant laws: the orifice root and sign(v).

See :mod:`smismo.plant` for why and how each is regularised.
"""

from __future__ import annotations

import math

from smismo._jit import jit
from smismo._vecmath import larger, smaller
from smismo.plant.layout import VALVE_LIMIT

__all__ = [
    "clip_unit",
    "clip_unit_slope",
    "orifice_root",
    "overlap",
    "overlap_inverse",
    "overlap_slope",
    "sign_law",
    "signed_sqrt",
    "signed_sqrt_inverse",
    "signed_sqrt_slope",
    "smooth_sign",
    "smooth_sign_slope",
]


@jit
def orifice_root(dp: float, width: float, root_width: float, inverse_width: float) -> float:
    """:func:`signed_sqrt` [Pa^0.5] given ``sqrt(width)`` and ``1 / width`` of its width.

    The law itself, as the state equations evaluate it: straight-line code (the choice a
    selection between values) with the width's root and reciprocal precomputed
    (:class:`smismo.plant.PlantConstants`), which a compiler vectorises.
    """
    magnitude = abs(dp)
    z = dp * inverse_width
    laminar = root_width * z * (1.25 - 0.25 * z * z)
    turbulent = math.copysign(math.sqrt(magnitude), dp)
    return turbulent if magnitude >= width else laminar


@jit
def signed_sqrt(dp: float, width: float) -> float:
    """Regularised ``sqrt(|dp|) sign(dp)`` of the orifice law [Pa^0.5].

    ``sqrt(width) (5/4 z - 1/4 z^3)``, ``z = dp / width``, inside the laminar width
    (:func:`orifice_root`).

    Parameters
    ----------
    dp : float
        Pressure difference [Pa].
    width : float
        Laminar width [Pa], > 0; exact outside ``|dp| < width``.
    """
    return orifice_root(dp, width, math.sqrt(width), 1.0 / width)


@jit
def signed_sqrt_slope(dp: float, width: float) -> float:
    """Derivative of :func:`signed_sqrt` with respect to ``dp`` [Pa^-0.5]."""
    magnitude = abs(dp)
    z = dp / width
    inside = (1.25 - 0.75 * z * z) / math.sqrt(width)
    outside = 0.5 / math.sqrt(magnitude)
    return outside if magnitude >= width else inside  # straight-line code (vectorised)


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
def sign_law(v: float, width: float, inverse_width: float) -> float:
    """:func:`smooth_sign` [-] given ``1 / width`` [s/m] (straight-line code)."""
    z = v * inverse_width
    inside = z * (1.5 - 0.5 * z * z)
    outside = 1.0 if v >= width else -1.0
    return inside if abs(v) < width else outside


@jit
def smooth_sign(v: float, width: float) -> float:
    """Regularised ``sign(v)`` of Coulomb friction [-], exact outside ``|v| < width``.

    ``3/2 z - 1/2 z^3``, ``z = v / width``, inside (:func:`sign_law`).
    """
    return sign_law(v, width, 1.0 / width)


@jit
def smooth_sign_slope(v: float, width: float) -> float:
    """Derivative of :func:`smooth_sign` with respect to ``v`` [s/m]."""
    z = v / width
    inside = 1.5 * (1.0 - z * z) / width
    return 0.0 if abs(v) >= width else inside  # straight-line code (vectorised)


@jit
def clip_unit(value: float) -> float:
    """``value`` clipped to [-1, 1] (a valve opening or command) [-]."""
    return smaller(VALVE_LIMIT, larger(-VALVE_LIMIT, value))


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
    shaped = math.copysign(larger(abs(opening) - dead_band, 0.0) / (1.0 - dead_band), opening)
    return opening if dead_band == 0.0 else shaped  # straight-line code (vectorised)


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
