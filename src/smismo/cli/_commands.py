"""The commands of ``smismo``: the module that defines each, and its one-line help.

A command's parser is built only when that command runs; the others are listed with their
help alone. So ``smismo --help`` imports none of the commands' modules, and ``smismo trim``
imports what a trim needs, not what a simulation or a report needs.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

__all__ = ["BY_NAME", "COMMANDS", "Command", "add_command_parser"]


@dataclass(frozen=True, slots=True)
class Command:
    """A command of the command line."""

    name: str
    help: str
    module: str
    """The module whose ``add_commands(commands)`` adds its parser (and its neighbours')."""
    aliases: tuple[str, ...] = ()


COMMANDS = (
    Command("config", "write or show a system configuration", "smismo.cli.system"),
    Command("trim", "find an operating point (steady state)", "smismo.cli.system"),
    Command("linearise", "linear model at an operating point", "smismo.cli.system", ("linearize",)),
    Command("analyse", "system analysis (ch. 6)", "smismo.cli.analyse", ("analyze",)),
    Command("simulate", "run one controller through a scenario", "smismo.cli.simulate"),
    Command("compare", "compare controllers on a scenario", "smismo.cli.simulate"),
    Command("scenario", "write or show a scenario (TOML)", "smismo.cli.simulate"),
    Command(
        "machine",
        "several axes on one supply: the supplies compared on a duty cycle",
        "smismo.cli.machine",
    ),
    Command(
        "reproduce", "run the whole thesis study and write a report folder", "smismo.thesis.cli"
    ),
    Command("study", "robustness: Monte Carlo and sensitivity studies", "smismo.cli.study"),
    Command(
        "export",
        "export a controller: JSON description, C, Structured Text or FMU",
        "smismo.cli.export",
    ),
    Command(
        "experiment",
        "design an identification experiment: valve steps to play on the rig",
        "smismo.cli.identify",
    ),
    Command("identify", "fit a system's parameters to a test-bench record", "smismo.cli.identify"),
    Command(
        "serve",
        "serve the simulated axis over OPC UA, for a PLC program: stepped or in real time",
        "smismo.cli.serve",
    ),
)
"""Every command, in the order ``smismo --help`` lists them."""
BY_NAME = {name: command for command in COMMANDS for name in (command.name, *command.aliases)}
"""Each command by its name and by its aliases."""


def add_command_parser(commands: Any, name: str, **options: Any) -> argparse.ArgumentParser:
    """Add command ``name``'s parser to ``commands`` with its help and aliases from the list.

    Parameters
    ----------
    commands : argparse subparsers action
        The ``smismo`` parser's commands.
    name : str
        A name of :data:`COMMANDS`.
    **options
        More keyword arguments of ``add_parser`` (a description, say).

    Returns
    -------
    argparse.ArgumentParser
        The command's parser, for its arguments.
    """
    command = BY_NAME[name]
    parser: argparse.ArgumentParser = commands.add_parser(
        command.name, help=command.help, aliases=list(command.aliases), **options
    )
    return parser
