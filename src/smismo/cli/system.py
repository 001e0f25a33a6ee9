"""``smismo config``, ``smismo trim`` and ``smismo linearise``: the system at a point."""

from __future__ import annotations

import argparse
import json
from typing import Any

from smismo.cli._commands import add_command_parser
from smismo.cli._parser import show_or_write
from smismo.cli.format import format_linear_model, format_operating_point
from smismo.cli.operating import add_operating_point_arguments, configuration, operating_point
from smismo.config import dumps_config, save_config
from smismo.linear import linearise, modes

__all__ = ["add_commands"]


def add_commands(commands: Any) -> None:
    """Register ``config``, ``trim`` and ``linearise``."""
    config = add_command_parser(commands, "config")
    config.add_argument("--write", metavar="FILE", help="write the configuration (TOML) here")
    config.add_argument("--force", action="store_true", help="overwrite an existing FILE")
    config.add_argument("--config", metavar="FILE", help="start from this configuration")
    config.set_defaults(run=_run_config)

    trim = add_command_parser(commands, "trim")
    add_operating_point_arguments(trim)
    trim.add_argument("--json", action="store_true", help="print JSON in SI units")
    trim.set_defaults(run=_run_trim)

    lin = add_command_parser(commands, "linearise")
    add_operating_point_arguments(lin)
    lin.add_argument("--with-position", action="store_true", help="4 states: keep x_p")
    lin.add_argument("--with-load-input", action="store_true", help="add F_ext as a third input")
    lin.add_argument("--json", action="store_true", help="print JSON in SI units")
    lin.set_defaults(run=_run_linearise)


def _run_config(args: argparse.Namespace) -> int:
    config = configuration(args)
    return show_or_write(
        dumps_config(config), args.write, args.force, lambda target: save_config(config, target)
    )


def _run_trim(args: argparse.Namespace) -> int:
    op = operating_point(args)
    if args.json:
        print(json.dumps(op.as_dict(), indent=2))
    else:
        print(format_operating_point(op))
    return 0


def _run_linearise(args: argparse.Namespace) -> int:
    op = operating_point(args)
    model = linearise(op, include_position=args.with_position, include_load=args.with_load_input)
    if args.json:
        found = modes(model)
        document = {
            "A": model.A.tolist(),
            "B": model.B.tolist(),
            "C": model.C.tolist(),
            "D": model.D.tolist(),
            "states": list(model.state_labels),
            "inputs": list(model.input_labels),
            "poles": [[pole.real, pole.imag] for pole in found.poles],
            "damping": found.damping.tolist(),
            "natural_frequency": found.natural_frequency.tolist(),
        }
        print(json.dumps(document, indent=2))
    else:
        print(format_operating_point(op))
        print()
        print(format_linear_model(model))
    return 0
