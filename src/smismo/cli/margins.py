"""``smismo analyse margins``: every controller's margins on the sampled linear loop.

The sensitivity peaks and the margins they guarantee, and what a real axis adds: the
largest delay of every measurement before the loop goes unstable, the factor on the
valves' gain at which it does and the valve dead band that factor allows
(:mod:`smismo.control.margins`), at the operating point of the operating-point flags.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smismo.cli._parser import quantity
from smismo.cli.format import table
from smismo.cli.simulate import controller_names
from smismo.control import catalogue
from smismo.control.margins import loop_margins
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME
from smismo.params import OperatingCondition, SystemParameters
from smismo.report import write_csv
from smismo.report.describe import describe_condition
from smismo.report.tables import margins_table

__all__ = ["margins", "margins_options"]

Writer = Callable[[Path], object]


def margins_options(group: argparse._ArgumentGroup) -> None:
    """The options of ``analyse margins``."""
    group.add_argument(
        "--controllers", default="all", metavar="LIST",
        help="controllers, comma separated, or all (default)",
    )  # fmt: skip
    group.add_argument(
        "--sample-time", type=quantity("time"), default=DEFAULT_SAMPLE_TIME, metavar="T",
        help=f"controller sample time [s] (default {DEFAULT_SAMPLE_TIME:g})",
    )  # fmt: skip


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def margins(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> tuple[str, dict[str, Any], list[Writer]]:
    """The margins table, its numbers and its CSV (``positions`` unused: one point)."""
    del positions
    names = controller_names(args.controllers)
    controllers = [
        catalogue.build(name, system, chosen, sample_time=args.sample_time) for name in names
    ]
    computed = [loop_margins(controller) for controller in controllers]
    header, rows = margins_table(controllers, computed)
    numbers = {
        "condition": describe_condition(system, chosen),
        "controllers": [
            {
                "controller": controller.label,
                "input_peak": m.input_peak,
                "phase_margin_deg": m.phase_margin,
                "delay_margin_s": _finite(m.delay_margin),
                "gain_limit": _finite(m.gain_limit),
                "dead_band_margin": m.dead_band_margin,
            }
            for controller, m in zip(controllers, computed, strict=True)
        ],
    }
    csv_header = [
        "controller", "input_peak [-]", "phase_margin [deg]", "delay_margin [s]", "gain_limit [-]",
        "dead_band_margin [-]",
    ]  # fmt: skip
    columns: list[list[Any]] = [
        [c.label for c in controllers],
        [m.input_peak for m in computed],
        [m.phase_margin for m in computed],
        [m.delay_margin for m in computed],
        [m.gain_limit for m in computed],
        [m.dead_band_margin for m in computed],
    ]

    def write(folder: Path) -> object:
        return write_csv(folder / "margins.csv", csv_header, columns)

    title = (
        "Margins on the sampled linear loop, broken at the valves "
        f"({describe_condition(system, chosen)})"
    )
    return f"{title}\n{table(header, rows)}", numbers, [write]
