"""Readable tables for the terminal: engineering units (bar, %, l/min, rad/s, kN)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np

from smismo.linear import modes
from smismo.report.describe import describe_mounting
from smismo.trim import OperatingPoint
from smismo.units import BAR, KILONEWTON, LITRE_PER_MINUTE

if TYPE_CHECKING:
    import control as ct

__all__ = ["format_linear_model", "format_operating_point", "table"]


def table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str = "") -> str:
    """Align ``rows`` under ``header`` in columns.

    ``align`` has one letter per column, ``l`` or ``r``; by default the first column is
    left-aligned and the others right-aligned (numbers).
    """
    columns = list(zip(header, *rows, strict=True))
    widths = [max(len(cell) for cell in column) for column in columns]
    align = align or "l" + "r" * (len(widths) - 1)
    lines = []
    for row in (header, *rows):
        cells = [
            cell.ljust(width) if side == "l" else cell.rjust(width)
            for cell, width, side in zip(row, widths, align, strict=True)
        ]
        lines.append("  ".join(cells).rstrip())
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def format_operating_point(op: OperatingPoint) -> str:
    """The operating point as a table in engineering units."""
    title = (
        f"Operating point ({describe_mounting(op.system)}, m = {op.system.load.mass:g} kg, "
        f"F_ext = {op.external_force / KILONEWTON:g} kN)"
    )
    rows = [
        ("velocity v", f"{op.velocity:.4f}", "m/s"),
        ("position x_p", f"{op.position:.4f}", "m"),
        ("piston pressure p_p", f"{op.piston_pressure / BAR:.2f}", "bar"),
        ("rod pressure p_r", f"{op.rod_pressure / BAR:.2f}", "bar"),
        ("piston valve opening x_vp", f"{100 * op.piston_opening:.2f}", "%"),
        ("rod valve opening x_vr", f"{100 * op.rod_opening:.2f}", "%"),
        ("piston flow Q_p", f"{op.piston_flow / LITRE_PER_MINUTE:.2f}", "l/min"),
        ("rod flow Q_r", f"{op.rod_flow / LITRE_PER_MINUTE:.2f}", "l/min"),
    ]
    return f"{title}\n{table(('quantity', 'value', 'unit'), rows, 'lrl')}"


def _matrix(name: str, matrix: np.ndarray, rows: Sequence[str], columns: Sequence[str]) -> str:
    body = [
        (label, *(f"{value:.5g}" for value in line))
        for label, line in zip(rows, matrix, strict=True)
    ]
    return f"{name} (SI units)\n{table((name, *columns), body)}"


def format_linear_model(model: ct.StateSpace) -> str:
    """State matrices and modes of a linear model as tables."""
    states, inputs = list(model.state_labels), list(model.input_labels)
    found = modes(model)
    rows = [
        (
            f"{pole.real:.4g} {'+' if pole.imag >= 0 else '-'} {abs(pole.imag):.4g}j",
            f"{100 * zeta:.2f}",
            f"{frequency:.4g}",
        )
        for pole, zeta, frequency in zip(
            found.poles, found.damping, found.natural_frequency, strict=True
        )
    ]
    return "\n\n".join(
        [
            f"Linear model: states [{', '.join(states)}], inputs [{', '.join(inputs)}]",
            _matrix("A", np.asarray(model.A), states, states),
            _matrix("B", np.asarray(model.B), states, inputs),
            "Modes\n" + table(("pole [rad/s]", "damping [%]", "natural frequency [rad/s]"), rows),
        ]
    )
