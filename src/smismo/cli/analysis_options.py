"""The options of ``smismo analyse``: each analysis' own flags, and their parsing.

Each ``*_options`` adds an analysis' flags to its argument group (:data:`OPTIONS`, by
analysis); the ``parse_*`` functions turn the flags' text into numbers, with a
:class:`~smismo.cli._parser.CommandLineError` naming the flag and the allowed range.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from smismo.analysis import PAIRINGS
from smismo.analysis.coupling import DEFAULT_FREQUENCY_COUNT, MAX_FREQUENCIES
from smismo.analysis.stroke import DEFAULT_POSITION_COUNT, MAX_POSITIONS, chosen_positions
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.analyse_metering import metering_options
from smismo.cli.analyse_supply import supply_options
from smismo.cli.margins import margins_options
from smismo.errors import UnitError
from smismo.params import SystemParameters
from smismo.units import parse_quantity

__all__ = [
    "DEFAULT_FREQUENCIES",
    "OPTIONS",
    "checked_count",
    "pairings",
    "parse_frequencies",
    "parse_list",
    "parse_positions",
]

DEFAULT_FREQUENCIES = f"0.1:1000:{DEFAULT_FREQUENCY_COUNT}"
"""The default of ``--frequencies`` [rad/s]."""


def stroke_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--count", type=int, default=DEFAULT_POSITION_COUNT, metavar="N",
        help=f"positions of the stroke sweep (default {DEFAULT_POSITION_COUNT})",
    )  # fmt: skip


def frequency_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--frequencies",
        default=DEFAULT_FREQUENCIES,
        metavar="LOW:HIGH[:N]",
        help=f"log-spaced frequencies [rad/s] (default {DEFAULT_FREQUENCIES})",
    )
    group.add_argument(
        "--pairing",
        choices=[*PAIRINGS, "both"],
        default="both",
        help="outputs: primary [v, p_r], secondary [v, p_p], or both (default)",
    )


def modes_options(group: argparse._ArgumentGroup) -> None:
    stroke_options(group)
    group.add_argument(
        "--velocities",
        metavar="LIST",
        help="velocities to compare, comma separated [m/s] (default: the operating point's)",
    )


def rga_options(group: argparse._ArgumentGroup) -> None:
    frequency_options(group)
    stroke_options(group)


def svd_options(group: argparse._ArgumentGroup) -> None:
    frequency_options(group)
    group.add_argument(
        "--unscaled",
        action="store_true",
        help="SVD of the plant in SI units, as the thesis (default: outputs scaled by |v| "
        "and p_s, so the condition number does not just reflect m/s against Pa)",
    )


def steps_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument("--valve", choices=["x_vp", "x_vr"], default="x_vp", help="stepped valve")
    group.add_argument(
        "--step", type=quantity("opening"), default=0.01, metavar="DX", help="total step [-]"
    )
    group.add_argument("--stages", type=int, default=1, metavar="K", help="equal steps to it")
    group.add_argument(
        "--stage-duration",
        type=quantity("time"),
        default=1.0,
        metavar="T",
        help="time each stage is held [s]",
    )


OPTIONS: dict[str, Callable[[argparse._ArgumentGroup], None]] = {
    "modes": modes_options,
    "steps": steps_options,
    "rga": rga_options,
    "svd": svd_options,
    "margins": margins_options,
    "metering": metering_options,
    "supply": supply_options,
}


def parse_positions(text: str | None, system: SystemParameters) -> np.ndarray:
    """``--positions``: in m or % of the stroke [m]; the chosen positions by default."""
    stroke = system.cylinder.stroke
    if text is None:
        return chosen_positions(system)
    values = []
    try:
        for token in filter(None, (part.strip() for part in text.split(","))):
            if token.endswith("%"):
                values.append(parse_quantity(token, "fraction") * stroke)
            else:
                values.append(parse_quantity(token, "length"))
    except UnitError as error:
        raise CommandLineError(f"--positions: {error}") from None
    if not values:
        raise CommandLineError("--positions: give at least one position")
    return np.array(values)


def parse_list(text: str, dimension: str, flag: str) -> list[float]:
    """A comma-separated list of ``flag``'s quantities of ``dimension``, in SI."""
    try:
        values = [parse_quantity(part, dimension) for part in text.split(",") if part.strip()]
    except UnitError as error:
        raise CommandLineError(f"{flag}: {error}") from None
    if not values:
        raise CommandLineError(f"{flag}: give at least one value")
    return values


def parse_frequencies(text: str) -> np.ndarray:
    """``--frequencies LOW:HIGH[:N]``: N log-spaced frequencies [rad/s]."""
    parts = text.split(":")
    try:
        low, high = parse_quantity(parts[0], "frequency"), parse_quantity(parts[1], "frequency")
        count = int(parts[2]) if len(parts) > 2 else DEFAULT_FREQUENCY_COUNT
    except (IndexError, ValueError):
        raise CommandLineError(
            f"--frequencies {text!r}: expected LOW:HIGH[:N] in rad/s, e.g. {DEFAULT_FREQUENCIES}"
        ) from None
    if len(parts) > 3 or not 0.0 < low < high or count < 1:
        raise CommandLineError(
            f"--frequencies {text!r}: empty frequency range; need 0 < LOW < HIGH and N >= 1"
        )
    if count > MAX_FREQUENCIES:
        raise CommandLineError(
            f"--frequencies {text!r}: {count:,} frequencies are too many: allowed at most "
            f"{MAX_FREQUENCIES:,}"
        )
    return np.logspace(np.log10(low), np.log10(high), count)


def pairings(choice: str) -> list[str]:
    """The output pairings of ``--pairing``."""
    return list(PAIRINGS) if choice == "both" else [choice]


def checked_count(args: argparse.Namespace) -> int:
    """``--count``, the positions of a stroke sweep, checked."""
    if not 2 <= args.count <= MAX_POSITIONS:
        raise CommandLineError(
            f"--count {args.count}: out of range: allowed 2 to {MAX_POSITIONS:,} positions"
        )
    return int(args.count)
