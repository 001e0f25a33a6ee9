"""``smismo analyse metering``: where each independent-metering mode holds a steady motion.

The force each mode holds at each velocity (:mod:`smismo.analysis.mode_ranges`), as a CSV
and a plotted map, and a table at a few velocities; for the operating-point flags'
system and mounting.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smismo.analysis.mode_ranges import (
    CAVITATION_MARGIN,
    MODES,
    float_velocity,
    force_range,
    mode_map,
)
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.format import table
from smismo.params import OperatingCondition, SystemParameters
from smismo.report import save_figure, write_csv
from smismo.report.metering_figures import metering_map_figure
from smismo.units import BAR, KILONEWTON

__all__ = ["metering", "metering_options"]

Writer = Callable[[Path], object]


def metering_options(group: argparse._ArgumentGroup) -> None:
    """The options of ``analyse metering``."""
    group.add_argument(
        "--max-velocity", type=quantity("velocity"), default=0.1, metavar="V",
        help="the map's velocities run from -V to V [m/s] (default 0.1)",
    )  # fmt: skip
    group.add_argument(
        "--cavitation-margin", type=quantity("pressure"), default=CAVITATION_MARGIN,
        metavar="P", help="every pressure this far above cavitation [Pa] (default 1 bar)",
    )  # fmt: skip


def _entry(value: float) -> str:
    return "-" if math.isnan(value) else f"{value / KILONEWTON:.1f}"


def metering(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> tuple[str, dict[str, Any], list[Writer]]:
    """The modes' force ranges, their map and CSV (``chosen``, ``positions`` unused)."""
    del chosen, positions
    if not 0.0 < args.max_velocity <= 1.0:
        raise CommandLineError(f"--max-velocity {args.max_velocity:g}: allowed (0, 1] m/s")
    if not args.cavitation_margin >= 0.0:
        raise CommandLineError(f"--cavitation-margin {args.cavitation_margin:g}: allowed >= 0 Pa")
    margin = float(args.cavitation_margin)
    velocities = np.linspace(-args.max_velocity, args.max_velocity, 81)
    ranges = {
        name: [
            force_range(name, system, float(v), margin)
            if v * connection.direction > 0.0
            else (math.nan, math.nan)
            for v in velocities
        ]
        for name, connection in MODES.items()
    }
    spread = max(
        (abs(x) for rows in ranges.values() for pair in rows for x in pair if math.isfinite(x)),
        default=300 * KILONEWTON,
    )
    forces = np.linspace(-spread, spread, 121)
    chart = mode_map(system, velocities, forces, margin)
    float_forces = np.linspace(-spread, spread, 81)
    float_curve = (float_forces, np.array([float_velocity(system, f) for f in float_forces]))
    header = ["v [m/s]"] + [f"{name}, F_ext {end} [N]" for name in MODES for end in ("min", "max")]
    columns: list[Any] = [velocities]
    for name in MODES:
        columns += [[pair[0] for pair in ranges[name]], [pair[1] for pair in ranges[name]]]
    shown = [-args.max_velocity / 2, -args.max_velocity / 10, args.max_velocity / 10,
             args.max_velocity / 2]  # fmt: skip
    rows = []
    for name, connection in MODES.items():
        cells = []
        for v in shown:
            low, high = (
                force_range(name, system, v, margin)
                if v * connection.direction > 0
                else (math.nan,) * 2
            )
            cells.append("-" if math.isnan(low) else f"{_entry(low)} to {_entry(high)}")
        rows.append([name, *cells])
    modes = {
        name: {
            "velocity_m_s": velocities.tolist(),
            "force_min_N": [None if math.isnan(x) else x for x in columns[1 + 2 * i]],
            "force_max_N": [None if math.isnan(x) else x for x in columns[2 + 2 * i]],
        }
        for i, name in enumerate(MODES)
    }
    numbers = {"cavitation_margin_Pa": margin, "modes": modes}

    def write_csv_file(folder: Path) -> object:
        return write_csv(folder / "metering.csv", header, columns)

    def write_map(folder: Path) -> object:
        caption = "Steady (velocity, load) points each metering mode holds; float in red"
        return save_figure(metering_map_figure(chart, float_curve), folder, "metering_map", caption)

    title = (
        "External load [kN] each metering mode holds steadily (valves within full opening; "
        f"pressures {margin / BAR:g} bar above cavitation, at most the supply + 10 %)"
    )
    text = f"{title}\n" + table(["mode", *(f"v = {1e3 * v:g} mm/s" for v in shown)], rows)
    return text, numbers, [write_csv_file, write_map]
