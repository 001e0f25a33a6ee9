"""Exceptions raised by smismo.

Every error a user can cause derives from :class:`SmismoError`; the command line turns
it into one line on stderr and exit status 2. Each also derives from the built-in error it
is (a bad value is a ``ValueError``, an unusable output folder an ``OSError``), so code
that knows nothing of smismo catches them as usual.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "OutputError",
    "ParameterError",
    "SmismoError",
    "ToolError",
    "UnitError",
    "UnreachableOperatingPoint",
]


class SmismoError(Exception):
    """Base class of all errors caused by invalid input to smismo."""


class ParameterError(SmismoError, ValueError):
    """A parameter value is outside its allowed range."""


class UnitError(SmismoError, ValueError):
    """A quantity could not be parsed or carries the wrong unit."""


class ConfigError(SmismoError, ValueError):
    """A configuration file is missing, unreadable or malformed."""


class OutputError(SmismoError, OSError):
    """An output folder or file cannot be used."""


class ToolError(SmismoError, RuntimeError):
    """A program smismo needs (a C compiler) is missing or failed on generated input."""


class UnreachableOperatingPoint(SmismoError, ValueError):  # noqa: N818 - names the condition, as in the thesis
    """The valves cannot hold the requested steady state.

    Parameters
    ----------
    message : str
        The sentence shown to the user.
    quantity : str
        Which limited quantity is violated (``"x_vp"``, ``"p_p"``, ...).
    value : float
        The value the steady state would need (SI units).
    limit : float
        The limit it violates (SI units).
    """

    def __init__(self, message: str, *, quantity: str, value: float, limit: float) -> None:
        super().__init__(message)
        self.quantity = quantity
        self.value = value
        self.limit = limit

    def __reduce__(self) -> tuple[object, ...]:
        """Pickled with its keywords (raised in a worker process, it reaches the parent)."""
        return _unreachable, (str(self), self.quantity, self.value, self.limit)

    @property
    def excess(self) -> float:
        """How far the value lies beyond the limit (SI units, positive)."""
        return abs(self.value - self.limit)


def _unreachable(
    message: str, quantity: str, value: float, limit: float
) -> UnreachableOperatingPoint:
    return UnreachableOperatingPoint(message, quantity=quantity, value=value, limit=limit)
