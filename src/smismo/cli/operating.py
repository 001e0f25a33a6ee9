"""The operating-point flags shared by ``trim``, ``linearise`` and later commands."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from smismo.cli._parser import CommandLineError, quantity
from smismo.config import Configuration, load_config
from smismo.params import OperatingCondition, SystemParameters
from smismo.supply import SUPPLY_KINDS
from smismo.trim import OperatingPoint, operating_point_for, steady_state

__all__ = [
    "add_operating_point_arguments",
    "add_supply_argument",
    "condition",
    "configuration",
    "operating_point",
    "system",
    "with_supply",
]


def add_operating_point_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the flags that choose a system and an operating point."""
    group = parser.add_argument_group(
        "operating point",
        "Numbers are SI; unit suffixes such as 20bar, 100kN, 30mm/s, 1%% are accepted. "
        "Flags left out take the value of --config (or the thesis' linearisation point).",
    )
    group.add_argument("--config", metavar="FILE", help="system configuration (TOML)")
    group.add_argument("--velocity", type=quantity("velocity"), metavar="V", help="v [m/s]")
    group.add_argument(
        "--load", type=quantity("force"), metavar="F", help="external force F_ext [N]"
    )
    pressures = group.add_mutually_exclusive_group()
    pressures.add_argument(
        "--rod-pressure", type=quantity("pressure"), metavar="P", help="given p_r [Pa]"
    )
    pressures.add_argument(
        "--piston-pressure", type=quantity("pressure"), metavar="P", help="given p_p [Pa]"
    )
    group.add_argument(
        "--position", type=quantity("length"), metavar="X", help="x_p [m] (default mid-stroke)"
    )
    group.add_argument("--vertical", action="store_true", help="mount vertically, extending up")
    group.add_argument("--mass", type=quantity("mass"), metavar="M", help="moved mass m [kg]")
    group.add_argument(
        "--air-content", type=quantity("fraction"), metavar="E", help="eps_a [-], e.g. 0.01 or 1%%"
    )
    group.add_argument(
        "--open",
        type=quantity("opening"),
        nargs=2,
        metavar=("XVP", "XVR"),
        help="fixed valve openings [-]: the steady state they settle in (thesis Table 4.1)",
    )
    group.add_argument(
        "--no-friction", action="store_true", help="set viscous and Coulomb friction to zero"
    )


def configuration(args: argparse.Namespace) -> Configuration:
    """The configuration named by ``--config``, or the thesis preset."""
    return load_config(args.config) if args.config else Configuration()


def system(args: argparse.Namespace, config: Configuration) -> SystemParameters:
    """The configured system with the command-line overrides applied."""
    result = config.system
    if args.mass is not None:
        result = dataclasses.replace(result, load=dataclasses.replace(result.load, mass=args.mass))
    if args.air_content is not None:
        fluid = dataclasses.replace(result.fluid, air_content=args.air_content)
        result = dataclasses.replace(result, fluid=fluid)
    if args.vertical:
        result = result.with_mounting(vertical=True)
    if args.no_friction:
        result = result.without_friction()
    return result


def condition(args: argparse.Namespace) -> tuple[SystemParameters, OperatingCondition]:
    """Resolve the flags to a system and the steady motion to analyse.

    With ``--open`` the steady state of the fixed openings is found first; it does not
    depend on the position, so its velocity and rod pressure describe it anywhere.
    """
    parameters, chosen, settled = _resolve(args)
    if settled is None:
        return parameters, chosen
    return parameters, OperatingCondition(
        velocity=settled.velocity,
        external_force=settled.external_force,
        position=settled.position,
        rod_pressure=settled.rod_pressure,
    )


def operating_point(args: argparse.Namespace) -> OperatingPoint:
    """Resolve the flags to a trimmed operating point."""
    parameters, chosen, settled = _resolve(args)
    return operating_point_for(parameters, chosen) if settled is None else settled


def _resolve(
    args: argparse.Namespace,
) -> tuple[SystemParameters, OperatingCondition, OperatingPoint | None]:
    """Apply the flags: the system, the chosen condition, and the ``--open`` steady state."""
    config = configuration(args)
    parameters = system(args, config)
    base = config.operating_point
    chosen = dataclasses.replace(
        base.with_given_pressure(rod=args.rod_pressure, piston=args.piston_pressure),
        velocity=base.velocity if args.velocity is None else args.velocity,
        external_force=base.external_force if args.load is None else args.load,
        position=base.position if args.position is None else args.position,
    )
    if args.open is None:
        return parameters, chosen, None
    given = [
        flag
        for flag, value in (
            ("--velocity", args.velocity),
            ("--rod-pressure", args.rod_pressure),
            ("--piston-pressure", args.piston_pressure),
        )
        if value is not None
    ]
    if given:
        raise CommandLineError(
            f"--open fixes the openings; it cannot be combined with {', '.join(given)}"
        )
    settled = steady_state(
        parameters,
        openings=(args.open[0], args.open[1]),
        external_force=chosen.external_force,
        position=chosen.position,
    )
    return parameters, chosen, settled


def add_supply_argument(parser: Any) -> None:
    """Add ``--supply KIND``: the supply model, instead of the configuration's."""
    parser.add_argument(
        "--supply",
        choices=SUPPLY_KINDS,
        metavar="KIND",
        help=f"the supply model: one of {', '.join(SUPPLY_KINDS)} (docs: Supplies); default "
        "the configuration's [supply] kind, the thesis' constant source",
    )


def with_supply(system: SystemParameters, kind: str | None) -> SystemParameters:
    """``system`` with its supply of ``kind`` (``--supply``), or as it is for None."""
    if kind is None:
        return system
    return dataclasses.replace(system, supply=dataclasses.replace(system.supply, kind=kind))
