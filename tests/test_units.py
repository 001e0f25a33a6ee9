from __future__ import annotations

import pytest

from smismo.errors import UnitError
from smismo.units import parse_quantity


@pytest.mark.parametrize(
    ("text", "dimension", "expected"),
    [
        ("20bar", "pressure", 20e5),
        ("20 bar", "pressure", 20e5),
        ("2e6", "pressure", 2e6),
        ("1.6GPa", "pressure", 1.6e9),
        ("100kN", "force", 1e5),
        ("-30mm/s", "velocity", -0.03),
        ("-3e-2", "velocity", -0.03),
        ("1%", "fraction", 0.01),
        ("12t", "mass", 12_000),
        ("40l/min", "flow", 40e-3 / 60),
        ("90deg", "angle", 1.5707963267948966),
    ],
)
def test_parses_numbers_with_units(text: str, dimension: str, expected: float) -> None:
    assert parse_quantity(text, dimension) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("text", "dimension", "message"),
    [
        ("abc", "pressure", "not a number"),
        ("20kN", "pressure", "unknown unit 'kN' for a pressure"),
        ("1e400", "force", "not a finite number"),
        ("nan", "force", "not a number"),
        ("", "force", "not a number"),
    ],
)
def test_rejects_bad_quantities(text: str, dimension: str, message: str) -> None:
    with pytest.raises(UnitError, match=message):
        parse_quantity(text, dimension)
