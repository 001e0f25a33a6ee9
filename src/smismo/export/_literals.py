"""Literals, comments and templates of the generated C and Structured Text.

A literal reads back as exactly the number it writes (``repr`` of the double, or of the
single-precision value), so the generated code computes with the controller's own
numbers. The code around them is the package's template files (:func:`template`).
"""

from __future__ import annotations

import importlib.resources
import textwrap
from collections.abc import Iterable
from typing import Literal

import numpy as np

__all__ = [
    "c_array",
    "c_comment",
    "c_literal",
    "c_type",
    "law_shapes",
    "padded",
    "st_array",
    "st_comment",
    "st_literal",
    "template",
]

Precision = Literal["double", "single"]
"""The C type of the generated code's numbers: ``double`` or ``float``."""


def template(name: str) -> str:
    """The package's template file ``export/templates/<name>``, as it is."""
    return (importlib.resources.files("smismo.export") / "templates" / name).read_text(
        encoding="utf-8"
    )


def c_type(precision: Precision) -> str:
    """The C type of ``precision``: ``double`` or ``float``."""
    return "double" if precision == "double" else "float"


def law_shapes(order: int) -> dict[str, tuple[int, int]]:
    """The shapes of a law's matrices ``a`` ... ``e`` in the generated code.

    ``order`` is at least 1: an order-0 law's matrices are padded with zeros.
    """
    return {"a": (order, order), "b": (order, 5), "c": (2, order), "d": (2, 5), "e": (order, 2)}


def c_literal(value: float, precision: Precision) -> str:
    """A C literal that reads back as exactly ``value`` (rounded to ``float`` if single)."""
    if precision == "single":
        text = repr(float(np.float32(value)))
        return text + "f" if ("." in text or "e" in text) else text + ".0f"
    text = repr(float(value))
    return text if ("." in text or "e" in text) else text + ".0"


def c_array(values: np.ndarray, precision: Precision, indent: str = "    ") -> str:
    """A nested C initialiser of ``values`` (at least one element per dimension)."""
    if values.ndim == 1:
        items = [c_literal(v, precision) for v in values] or [c_literal(0.0, precision)]
        return "{" + ", ".join(items) + "}"
    inner = [c_array(v, precision, indent + "    ") for v in values]
    if not inner:
        inner = [c_array(np.zeros((1,) * (values.ndim - 1)), precision, indent + "    ")]
    return "{\n" + ",\n".join(indent + "    " + item for item in inner) + "\n" + indent + "}"


def padded(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` in an array of ``shape`` (zeros where it has no element: order 0)."""
    out = np.zeros(shape)
    out[tuple(slice(0, n) for n in values.shape)] = values
    return out


def c_comment(lines: Iterable[str], indent: str = "", width: int = 88) -> str:
    """A block comment, each line wrapped to ``width`` (continuations indented)."""
    wrapped = []
    for line in lines:
        lead = " " * (len(line) - len(line.lstrip()))
        wrapped += textwrap.wrap(line, width - len(indent) - 3, subsequent_indent=lead + "  ") or [
            ""
        ]
    body = "\n".join(f"{indent} * {line}".rstrip() for line in wrapped)
    return f"{indent}/*\n{body}\n{indent} */"


def st_literal(value: float) -> str:
    """An ``LREAL`` literal that reads back as exactly ``value`` (``1.0E-05``, ``-2.5``)."""
    text = repr(float(value))
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (f"E{exponent}" if exponent else "")


def st_array(values: np.ndarray) -> str:
    """A flat IEC array initialiser (row-major, the last index fastest), eight per line."""
    items = [st_literal(v) for v in np.asarray(values, dtype=float).ravel()]
    lines = [", ".join(items[i : i + 8]) for i in range(0, len(items), 8)]
    return "[\n        " + ",\n        ".join(lines) + "\n    ]"


def st_comment(lines: list[str]) -> str:
    """A Structured Text block comment, each line wrapped (continuations indented)."""
    wrapped: list[str] = []
    for line in lines:
        lead = " " * (len(line) - len(line.lstrip()))
        wrapped += textwrap.wrap(line, 84, subsequent_indent=lead + "  ") or [""]
    return "(*\n" + "\n".join(f" * {line}".rstrip() for line in wrapped) + "\n *)"
