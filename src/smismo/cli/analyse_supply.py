"""``smismo analyse supply``: the axis' steady state and modes with its supply line's states.

At the operating-point flags' condition, for each supply kind (or the one ``--supply``
names): the line's steady state (:func:`smismo.supplied.find_supplied_point`) and the
modes of the axis and its line (:func:`smismo.supplied.linearise_supplied`), as tables,
CSV and a pole map.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.format import table
from smismo.cli.operating import add_supply_argument, with_supply
from smismo.errors import UnreachableOperatingPoint
from smismo.linear import Modes, modes
from smismo.params import OperatingCondition, SystemParameters
from smismo.report import save_figure, write_csv
from smismo.report.analysis_figures import supply_poles_figure
from smismo.report.describe import describe_condition
from smismo.supplied import SuppliedPoint, linearise_supplied, supplied_point_for
from smismo.supply import SUPPLY_KINDS
from smismo.units import BAR, LITRE_PER_MINUTE

__all__ = ["supply_analysis", "supply_options"]

Writer = Callable[[Path], object]


def supply_options(group: argparse._ArgumentGroup) -> None:
    """The options of ``analyse supply``."""
    add_supply_argument(group)
    group.add_argument(
        "--line-pressure", type=quantity("pressure"), metavar="P",
        help="the accumulator's line pressure [Pa] (default the middle of its cut-in and "
        "cut-out pressures)",
    )  # fmt: skip


def supply_analysis(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> tuple[str, dict[str, Any], list[Writer]]:
    """The line's steady state and the modes per supply kind (``positions`` unused).

    ``eps`` is the variable pump's displacement, or the accumulator's charging pump's
    mean duty; ``p_load`` the highest chamber pressure open to the line.
    """
    del positions
    kinds = [args.supply] if args.supply else list(SUPPLY_KINDS)
    if args.line_pressure is not None and "accumulator" not in kinds:
        raise CommandLineError("--line-pressure is for --supply accumulator only")
    points: dict[str, SuppliedPoint] = {}
    poles: dict[str, Modes] = {}
    unreachable: dict[str, str] = {}
    for kind in kinds:
        line_pressure = args.line_pressure if kind == "accumulator" else None
        try:
            point = supplied_point_for(with_supply(system, kind), chosen, line_pressure)
        except UnreachableOperatingPoint as error:
            if args.supply or (not points and len(unreachable) == len(kinds) - 1):
                raise  # nothing to show
            unreachable[kind] = str(error)
            continue
        points[kind], poles[kind] = point, modes(linearise_supplied(point))
    rows = [_point_row(kind, point) for kind, point in points.items()]
    pole_rows = [
        [kind, f"{pole.real:.4g}", f"{abs(pole.imag):.4g}", f"{w:.4g}", f"{z:.3f}"]
        for kind, found in poles.items()
        for pole, w, z in zip(found.poles, found.natural_frequency, found.damping, strict=True)
        if pole.imag >= 0.0
    ]
    caption = describe_condition(system, chosen)
    text = (
        f"The supply line at the steady state ({caption})\n"
        + table(_POINT_HEADER, rows)
        + "\n\nModes of the axis and its line (one row per pole pair)\n"
        + table(_POLE_HEADER, pole_rows)
    )
    for kind, reason in unreachable.items():
        text += f"\n{kind}: {reason}"
    numbers = {
        "points": {kind: point.as_dict() for kind, point in points.items()},
        "poles": {kind: [[p.real, p.imag] for p in found.poles] for kind, found in poles.items()},
        "unreachable": unreachable,
    }
    point_columns: list[Any] = [list(points)] + [
        [getattr(point, name) for point in points.values()] for name in _POINT_FIELDS
    ]
    point_columns += [[getattr(point.axis, name) for point in points.values()]
                      for name in ("piston_opening", "rod_opening")]  # fmt: skip
    listed = [(kind, pole) for kind, found in poles.items() for pole in found.poles]
    pole_columns: list[Any] = [
        [kind for kind, _ in listed],
        [pole.real for _, pole in listed],
        [pole.imag for _, pole in listed],
    ]

    def write_tables(folder: Path) -> object:
        write_csv(folder / "supply_point.csv", _POINT_CSV_HEADER, point_columns)
        return write_csv(folder / "supply_poles.csv",
                         ["supply", "Re [rad/s]", "Im [rad/s]"], pole_columns)  # fmt: skip

    def write_figure(folder: Path) -> object:
        return save_figure(supply_poles_figure(poles), folder, "supply_poles", caption)

    return text, numbers, [write_tables, write_figure]


_POINT_HEADER = ["supply", "p_s [bar]", "eps [-]", "p_load [bar]", "Q_s [l/min]",
                 "Q_relief [l/min]", "x_vp [-]", "x_vr [-]"]  # fmt: skip
_POINT_CSV_HEADER = ["supply", "p_s [Pa]", "eps [-]", "p_load [Pa]", "Q_s [m^3/s]",
                     "Q_relief [m^3/s]", "x_vp [-]", "x_vr [-]"]  # fmt: skip
_POINT_FIELDS = ("line_pressure", "displacement", "signal_pressure", "draw", "relief_flow")
"""The :class:`~smismo.supplied.SuppliedPoint` fields of the CSV's columns after the kind."""
_POLE_HEADER = ["supply", "Re [rad/s]", "±Im [rad/s]", "omega_n [rad/s]", "zeta [-]"]
_DISPLACED = ("pressure-compensated", "load-sensing", "accumulator")
"""The kinds whose ``displacement`` is a pump's: its displacement or charging duty."""


def _point_row(kind: str, point: SuppliedPoint) -> list[str]:
    return [
        kind,
        f"{point.line_pressure / BAR:.2f}",
        f"{point.displacement:.3f}" if kind in _DISPLACED else "-",
        f"{point.signal_pressure / BAR:.2f}",
        f"{point.draw / LITRE_PER_MINUTE:.2f}",
        f"{point.relief_flow / LITRE_PER_MINUTE:.2f}",
        f"{point.axis.piston_opening:.3f}",
        f"{point.axis.rod_opening:.3f}",
    ]
