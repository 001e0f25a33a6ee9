"""The ``smismo`` command line: ``main(argv) -> exit status``.

Bad input of any kind prints one line to stderr and returns 2; nothing is half-written.
Warnings are one line each (``smismo: warning: ...``); a reader that closes the pipe
(``smismo linearise --json | head -1``) ends the command quietly, as Unix tools do; an
error smismo did not foresee is one line too, with status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import TextIO

from smismo import __version__
from smismo.cli._parser import Parser, show_or_write
from smismo.cli.analyse import add_analyse_command
from smismo.cli.export import add_export_command
from smismo.cli.format import format_linear_model, format_operating_point
from smismo.cli.identify import add_identify_command
from smismo.cli.operating import add_operating_point_arguments, configuration, operating_point
from smismo.cli.reproduce import add_reproduce_command
from smismo.cli.simulate import add_simulation_commands
from smismo.cli.study import add_study_command
from smismo.config import dumps_config, save_config
from smismo.errors import SmismoError
from smismo.linear import linearise, modes

__all__ = ["main"]

_USAGE_ERROR = 2
_INTERNAL_ERROR = 1
_BROKEN_PIPE = 141
"""The status of a command whose output pipe was closed (128 + SIGPIPE)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input.
    """
    parser = _parser()
    with _one_line_warnings():
        try:
            args = parser.parse_args(argv)
            if args.command is None:
                parser.print_help()
                return 0
            status = int(args.run(args))
            sys.stdout.flush()  # here, where a closed pipe can still be answered
            return status
        except BrokenPipeError:
            _silence_stdout()
            return _BROKEN_PIPE
        except SmismoError as error:
            _report(error)
            return _USAGE_ERROR
        except OSError as error:
            _report(error)
            return _USAGE_ERROR
        except MemoryError:
            _report("not enough memory for this (a smaller run, sweep or study fits)")
            return _USAGE_ERROR
        except KeyboardInterrupt:
            print("smismo: interrupted", file=sys.stderr)
            return 130
        except Exception as error:
            _report(f"internal error ({type(error).__name__}: {error}); please report it")
            return _INTERNAL_ERROR


def _report(error: BaseException | str) -> None:
    message = " ".join(str(error).split())
    print(f"smismo: error: {message}", file=sys.stderr)


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """Warnings raised while a command runs, each as one line on stderr."""

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        print(f"smismo: warning: {' '.join(str(message).split())}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show
        yield


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit cannot fail again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _parser() -> Parser:
    parser = Parser(
        prog="smismo",
        description="Model, analyse and control separate meter-in separate meter-out "
        "hydraulic actuators.",
    )
    parser.add_argument("--version", action="version", version=f"smismo {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    config = commands.add_parser("config", help="write or show a system configuration")
    config.add_argument("--write", metavar="FILE", help="write the configuration (TOML) here")
    config.add_argument("--force", action="store_true", help="overwrite an existing FILE")
    config.add_argument("--config", metavar="FILE", help="start from this configuration")
    config.set_defaults(run=_run_config)

    trim = commands.add_parser("trim", help="find an operating point (steady state)")
    add_operating_point_arguments(trim)
    trim.add_argument("--json", action="store_true", help="print JSON in SI units")
    trim.set_defaults(run=_run_trim)

    lin = commands.add_parser(
        "linearise", aliases=["linearize"], help="linear model at an operating point"
    )
    add_operating_point_arguments(lin)
    lin.add_argument("--with-position", action="store_true", help="4 states: keep x_p")
    lin.add_argument("--with-load-input", action="store_true", help="add F_ext as a third input")
    lin.add_argument("--json", action="store_true", help="print JSON in SI units")
    lin.set_defaults(run=_run_linearise)

    add_analyse_command(commands)
    add_simulation_commands(commands)
    add_reproduce_command(commands)
    add_study_command(commands)
    add_export_command(commands)
    add_identify_command(commands)
    return parser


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
