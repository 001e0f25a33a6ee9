"""Units at the edges: parsing quantities such as ``"20bar"`` and formatting for tables.

Inside smismo every number is SI (m, m/s, Pa, m^3, m^3/s, N, kg, rad). This module is the
only place that knows bar, kN, l/min or per cent.

Examples
--------
>>> parse_quantity("20bar", "pressure")
2000000.0
>>> parse_quantity("100 kN", "force")
100000.0
>>> parse_quantity("0.03", "velocity")
0.03
>>> parse_quantity("1%", "fraction")
0.01
"""

from __future__ import annotations

import math
import re
from typing import Final

from smismo.errors import UnitError

__all__ = [
    "BAR",
    "DIMENSIONS",
    "KILOJOULE",
    "KILONEWTON",
    "KILOWATT",
    "LITRE_PER_MINUTE",
    "parse_quantity",
]

BAR: Final = 1.0e5
"""One bar in Pa."""
KILONEWTON: Final = 1.0e3
"""One kN in N."""
LITRE_PER_MINUTE: Final = 1.0e-3 / 60.0
"""One l/min in m^3/s."""
KILOJOULE: Final = 1.0e3
"""One kJ in J."""
KILOWATT: Final = 1.0e3
"""One kW in W."""

DIMENSIONS: Final[dict[str, dict[str, float]]] = {
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": BAR, "mbar": 1e2},
    "force": {"N": 1.0, "kN": KILONEWTON, "MN": 1e6},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "mass": {"kg": 1.0, "t": 1e3, "g": 1e-3},
    "flow": {"m^3/s": 1.0, "m3/s": 1.0, "l/min": LITRE_PER_MINUTE, "L/min": LITRE_PER_MINUTE},
    "volume": {"m^3": 1.0, "m3": 1.0, "l": 1e-3, "L": 1e-3, "cm^3": 1e-6, "cm3": 1e-6},
    "fraction": {"%": 1e-2},
    "opening": {"%": 1e-2},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "frequency": {"rad/s": 1.0, "Hz": 2.0 * math.pi},
    "viscous": {"N s/m": 1.0, "Ns/m": 1.0, "kN s/m": 1e3, "kNs/m": 1e3},
}
"""Accepted unit suffixes per dimension and their factor to SI."""

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(text: str, dimension: str) -> float:
    """Parse a number with an optional unit suffix and return it in SI units.

    Parameters
    ----------
    text : str
        A plain number (taken as SI) or a number followed by a unit of ``dimension``,
        for example ``"20bar"``, ``"100 kN"``, ``"-30mm/s"``, ``"1%"``.
    dimension : str
        One of the keys of :data:`DIMENSIONS` (``"pressure"``, ``"force"``, ...).

    Returns
    -------
    float
        The value in SI units.

    Raises
    ------
    UnitError
        If ``text`` is not a finite number or its unit does not belong to ``dimension``.
    """
    units = DIMENSIONS[dimension]
    match = _NUMBER.match(text)
    if match is None:
        raise UnitError(
            f"{text!r} is not a number (expected a {dimension}, e.g. {_example(dimension)})"
        )
    number, suffix = float(match.group(1)), match.group(2)
    if not suffix:
        value = number
    elif suffix in units:
        value = number * units[suffix]
    else:
        allowed = ", ".join(units)
        raise UnitError(f"{text!r}: unknown unit {suffix!r} for a {dimension} (allowed: {allowed})")
    if not math.isfinite(value):
        raise UnitError(f"{text!r} is not a finite number")
    return value


def _example(dimension: str) -> str:
    first = next(iter(DIMENSIONS[dimension]))
    return f"'1.5' or '1.5{first}'"
