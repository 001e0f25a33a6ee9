"""An argparse parser that reports errors as one line and never exits by itself."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from smismo.errors import SmismoError, UnitError
from smismo.units import parse_quantity

__all__ = ["CommandLineError", "Parser", "quantity", "show_or_write"]

# Any token that starts like a number ("-0.03", "-3e-2", "-30mm/s") is a value, not a flag.
_NEGATIVE_NUMBER = re.compile(r"^-(?:\d|\.\d)")


class CommandLineError(SmismoError, ValueError):
    """Bad command-line usage (unknown flag, missing or malformed value)."""


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` raising :class:`CommandLineError` instead of printing usage."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        """Raise the parse error as a :class:`CommandLineError` naming the command."""
        raise CommandLineError(f"{self.prog}: {message} (see '{self.prog} --help')")


def quantity(dimension: str) -> Callable[[str], float]:
    """An argparse ``type`` parsing a number with an optional unit of ``dimension`` to SI."""

    def parse(text: str) -> float:
        try:
            return parse_quantity(text, dimension)
        except UnitError as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    parse.__name__ = dimension
    return parse


def show_or_write(
    text: str, destination: str | None, force: bool, save: Callable[[Path], object]
) -> int:
    """Print ``text``, or ``save`` it to ``destination`` unless that exists (and not ``force``)."""
    if destination is None:
        print(text, end="")
        return 0
    if not destination:
        raise CommandLineError("--write: no file name given (an empty path)")
    target = Path(destination)
    if target.is_dir():
        raise CommandLineError(f"{target} is a folder: give a file to write")
    if target.exists() and not force:
        raise CommandLineError(f"{target} exists; use --force to overwrite it")
    save(target)
    print(f"wrote {target}", file=sys.stderr)
    return 0
