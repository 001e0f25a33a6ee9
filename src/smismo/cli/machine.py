"""``smismo machine``: a machine's duty cycle on every supply, against coupled metering."""

from __future__ import annotations

import argparse
from typing import Any

from smismo._atomic import check_folder, prepare_folder
from smismo.cli._commands import add_command_parser
from smismo.cli.format import table
from smismo.cli.operating import configuration
from smismo.report import save_figure
from smismo.report.supply_figures import supply_cycle_figure, supply_detail_figure
from smismo.report.supply_tables import supply_comparison_table
from smismo.report.tables import write_table
from smismo.scenario.machines import MACHINES
from smismo.study.supplies import supply_comparison

__all__ = ["add_commands"]


def add_commands(commands: Any) -> None:
    """Register ``machine``."""
    parser = add_command_parser(commands, "machine")
    parser.add_argument(
        "--machine",
        choices=list(MACHINES),
        default="excavator",
        help="the duty cycle: an excavator's boom and arm, or a press's two cylinders "
        "(default excavator)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="the system of every axis, and the supply's parameters (its kind is each run's)",
    )
    parser.add_argument("--out", metavar="DIR", help="folder for the table and the figure")
    parser.set_defaults(run=_machine)


_DETAIL = (("lqi", "load-sensing", False), ("lqi-coupled", "load-sensing", False))
"""The runs the detailed figure draws: independent and coupled metering on load sensing."""


def _machine(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_folder(args.out)  # a bad --out before any computing
    config = configuration(args)
    runs = supply_comparison(args.machine, config.system, config.operating_point)
    header, rows = supply_comparison_table(runs)
    print(
        f"The {args.machine}'s duty cycle: independent metering (an LQI per axis, the rod "
        "pressure at its reference) on every supply kind, the pressure-compensated pump "
        "also at the planned pressure, and coupled metering on load sensing"
    )
    print(table(header, rows))
    if args.out is not None:
        folder = prepare_folder(args.out)
        write_table(folder, "supplies", header, rows)
        caption = f"{args.machine}: each axis' velocity, the supply pressure and the shaft power"
        save_figure(supply_cycle_figure(runs, args.machine), folder, "supplies", caption)
        detail = [run for run in runs if (run.controller, run.supply, run.planned) in _DETAIL]
        caption = f"{args.machine}: chamber pressures, the valves' modes and power"
        save_figure(supply_detail_figure(detail, args.machine), folder, "supply_detail", caption)
        print(f"wrote {folder}/")
    return 0
