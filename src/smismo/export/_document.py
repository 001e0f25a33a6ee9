"""Reading a controller description's JSON strictly: every key, type and shape checked.

Numbers are written with Python's shortest round-trip ``repr``, so a float read back is
the float written, bit for bit. NaN and infinities are neither written nor accepted.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smismo.errors import ConfigError

__all__ = ["Reader", "complex_list", "encode", "matrix", "parse_json"]


def matrix(values: NDArray[np.float64]) -> list[Any]:
    """A real array as nested lists of floats (for JSON)."""
    return np.asarray(values, dtype=np.float64).tolist()  # type: ignore[no-any-return]


def complex_list(values: Sequence[complex] | NDArray[np.complex128]) -> list[list[float]]:
    """Complex numbers as ``[re, im]`` pairs."""
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(values).ravel()]


def encode(value: Any) -> Any:
    """Plain JSON data of a design's tuning: arrays as lists, complex as ``{"re", "im"}``."""
    if isinstance(value, Mapping):
        return {str(k): encode(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return encode(value.tolist())
    if isinstance(value, list | tuple):
        return [encode(v) for v in value]
    if isinstance(value, complex | np.complexfloating):
        return {"re": float(value.real), "im": float(value.imag)}
    if isinstance(value, np.floating | np.integer | np.bool_):
        return value.item()
    return value


def decode(value: Any) -> Any:
    """The inverse of :func:`encode` (lists stay lists)."""
    if isinstance(value, dict) and set(value) == {"re", "im"}:
        return complex(value["re"], value["im"])
    if isinstance(value, dict):
        return {k: decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode(v) for v in value]
    return value


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text; ``source`` names it in the error (a :class:`ConfigError`)."""
    try:
        return json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique)
    except ValueError as error:
        raise ConfigError(f"{source}: not valid JSON ({error})") from None


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """An object whose keys are distinct (JSON allows a repeated key; a reader should not)."""
    keys = [key for key, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"the key {key!r} appears twice in one object")
    return dict(pairs)


class Reader:
    """Typed access to one object of a JSON document, each error naming the key path.

    Parameters
    ----------
    data : object
        The parsed JSON value.
    source : str
        The file, for messages.
    path : str
        Where ``data`` sits in the document (``law``, ``members[3].design``).
    """

    def __init__(self, data: Any, source: str, path: str = "") -> None:
        self.source = source
        self.path = path
        if not isinstance(data, dict):
            raise self.error(f"{path or 'the document'} must be an object")
        self.data: dict[str, Any] = data

    def error(self, message: str) -> ConfigError:
        """A :class:`ConfigError` about this document."""
        return ConfigError(f"{self.source}: {message}")

    def _where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str) -> Any:
        """The value at ``key`` as parsed; an error if it is missing."""
        if key not in self.data:
            raise self.error(f"missing key {self._where(key)!r}")
        return self.data[key]

    def has(self, key: str) -> bool:
        """Whether ``key`` is present and not null."""
        return self.data.get(key) is not None

    def child(self, key: str) -> Reader:
        """The object at ``key``."""
        return Reader(self.raw(key), self.source, self._where(key))

    def children(self, key: str) -> list[Reader]:
        """The list of objects at ``key``."""
        items = self.raw(key)
        if not isinstance(items, list):
            raise self.error(f"{self._where(key)} must be a list")
        return [
            Reader(item, self.source, f"{self._where(key)}[{i}]") for i, item in enumerate(items)
        ]

    def text(self, key: str, allowed: Sequence[str] | None = None) -> str:
        """A string, one of ``allowed`` if given."""
        value = self.raw(key)
        if not isinstance(value, str):
            raise self.error(f"{self._where(key)} must be a string, not {value!r}")
        if allowed is not None and value not in allowed:
            raise self.error(f"{self._where(key)} = {value!r}: allowed {', '.join(allowed)}")
        return value

    def flag(self, key: str) -> bool:
        """A boolean."""
        value = self.raw(key)
        if not isinstance(value, bool):
            raise self.error(f"{self._where(key)} must be true or false, not {value!r}")
        return value

    def number(self, key: str, *, low: float = -math.inf, high: float = math.inf) -> float:
        """A finite number in ``[low, high]``."""
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(f"{self._where(key)} must be a number, not {value!r}")
        number = float(value)
        if not (math.isfinite(number) and low <= number <= high):
            raise self.error(
                f"{self._where(key)} = {number!r} is out of range: allowed [{low:g}, {high:g}]"
            )
        return number

    def array(self, key: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
        """A real array of exactly ``shape``, every entry finite."""
        value = self.raw(key)
        try:
            array = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.error(
                f"{self._where(key)} must be a {_shape(shape)} array of numbers"
            ) from None
        if array.size == 0 and int(np.prod(shape)) == 0:
            array = array.reshape(shape)
        if array.shape != shape or _has_text(value):
            raise self.error(
                f"{self._where(key)} has shape {_shape(array.shape)}: expected {_shape(shape)}"
            )
        if not np.all(np.isfinite(array)):
            raise self.error(f"{self._where(key)} holds a value that is not finite")
        return np.ascontiguousarray(array)

    def vector(self, key: str) -> NDArray[np.float64]:
        """A 1-D real array of any length, every entry finite."""
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(f"{self._where(key)} must be a list of numbers")
        return self.array(key, (len(value),))

    def complex_vector(self, key: str) -> NDArray[np.complex128]:
        """``[re, im]`` pairs as complex numbers."""
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(f"{self._where(key)} must be a list of [re, im] pairs")
        pairs = self.array(key, (len(value), 2))
        return pairs[:, 0] + 1j * pairs[:, 1]


def _has_text(value: Any) -> bool:
    """Whether nested lists hold anything but numbers (numpy would convert '1.0')."""
    if isinstance(value, list):
        return any(_has_text(v) for v in value)
    return isinstance(value, str | bool) or value is None


def _shape(shape: tuple[int, ...]) -> str:
    return "(" + ", ".join(str(n) for n in shape) + ")"
