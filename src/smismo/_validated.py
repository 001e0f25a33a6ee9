"""Validated parameter classes: each field with its unit, allowed range and description.

:func:`quantity` declares a field; :class:`Validated` checks every field against its
range after construction, so a bad value fails at once with a one-line message naming
the key, the value, its unit and the allowed range (:class:`~smismo.errors.ParameterError`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Final

from smismo.errors import ParameterError

__all__ = ["ANY", "NON_NEGATIVE", "POSITIVE", "Bound", "Validated", "format_number", "quantity"]

_INF: Final = math.inf


@dataclass(frozen=True, slots=True)
class Bound:
    """An interval of allowed values, open or closed at each end."""

    low: float = -_INF
    high: float = _INF
    low_closed: bool = False
    high_closed: bool = False

    def __contains__(self, value: float) -> bool:
        above = value >= self.low if self.low_closed else value > self.low
        below = value <= self.high if self.high_closed else value < self.high
        return above and below

    def __str__(self) -> str:
        left = "[" if self.low_closed else "("
        right = "]" if self.high_closed else ")"
        return f"{left}{format_number(self.low)}, {format_number(self.high)}{right}"


POSITIVE: Final = Bound(0.0)
NON_NEGATIVE: Final = Bound(0.0, low_closed=True)
ANY: Final = Bound()


def quantity(
    default: float | None,
    unit: str,
    bound: Bound = POSITIVE,
    doc: str = "",
    *,
    optional: bool = False,
) -> Any:
    """Declare a dataclass field with its unit, allowed range and description.

    Parameters
    ----------
    default : float or None
        Default value in SI units (``None`` for "not given").
    unit : str
        SI unit of the field, shown in errors and in TOML comments.
    bound : Bound
        Allowed range.
    doc : str
        One-line description, written as a TOML comment.
    optional : bool
        Whether ``None`` ("not given") is an allowed value.

    Returns
    -------
    dataclasses.Field
        The field, to be assigned in a dataclass body.
    """
    metadata = {"unit": unit, "bound": bound, "doc": doc, "optional": optional}
    return field(default=default, metadata=metadata)


class Validated:
    """Mixin: check every field against its metadata after construction.

    Number fields declared with :func:`quantity` are checked against their range (and
    stored as floats); fields whose default is a bool must be bools. ``section`` names the
    class in error messages; :meth:`_check_relations` checks constraints between fields.
    """

    __slots__ = ()
    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, item.name)
            name = f"{self.section}.{item.name}"
            if "bound" not in item.metadata:
                if isinstance(item.default, bool) and not isinstance(value, bool):
                    raise ParameterError(f"{name} = {value!r} is not true or false")
                continue
            if value is None and item.metadata["optional"]:
                continue
            object.__setattr__(self, item.name, _check_number(name, value, item.metadata))
        self._check_relations()

    def _check_relations(self) -> None:
        """Check constraints between fields (overridden where there are any)."""

    def _fail(self, name: str, message: str) -> None:
        unit = self._unit(name)
        value = getattr(self, name)
        raise ParameterError(f"{self.section}.{name} = {format_number(value)}{unit}: {message}")

    def _unit(self, name: str) -> str:
        for item in dataclasses.fields(self):  # type: ignore[arg-type]
            if item.name == name:
                unit = str(item.metadata.get("unit", ""))
                return f" {unit}" if unit and unit != "1" else ""
        return ""


def _check_number(name: str, value: object, metadata: Any) -> float:
    unit = metadata["unit"]
    suffix = f" {unit}" if unit and unit != "1" else ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} = {value!r} is not a number (expected a value in{suffix})")
    number = float(value)
    bound: Bound = metadata["bound"]
    if math.isnan(number) or number not in bound:
        raise ParameterError(
            f"{name} = {format_number(number)}{suffix} is out of range: allowed {bound}"
        )
    return number


def format_number(value: float) -> str:
    """``value`` as error messages show it: six significant digits, ``inf`` spelt out."""
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.6g}"
