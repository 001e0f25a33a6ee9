"""The ``smismo`` command line: ``main(argv) -> exit status``.

Bad input of any kind prints one line to stderr and returns 2; nothing is half-written.
Warnings are one line each (``smismo: warning: ...``); a reader that closes the pipe
(``smismo linearise --json | head -1``) ends the command quietly, as Unix tools do; an
error smismo did not foresee is one line too, with status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import TextIO

import smismo
from smismo.cli._commands import BY_NAME, COMMANDS
from smismo.cli._parser import Parser
from smismo.errors import SmismoError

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
    argv = sys.argv[1:] if argv is None else list(argv)
    with _one_line_warnings():
        try:
            parser = _parser(argv)  # imports the command's modules: a Ctrl-C may come here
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
            _report(_internal(error))
            return _INTERNAL_ERROR


def _internal(error: Exception) -> str:
    """The message of an error smismo did not expect."""
    name = error.name if isinstance(error, ModuleNotFoundError) else None
    if name is not None and name.startswith("smismo."):
        # numba's cache reads a kernel's types, which name their modules, before it
        # checks the kernel's source: a cache of another smismo can name moved modules
        return (
            f"no module {name}: a numba cache of another version of smismo names it (delete "
            "the cache, the folder NUMBA_CACHE_DIR names or else the .nbi and .nbc files in "
            "smismo's __pycache__ folders, and run again), or smismo is installed only in part"
        )
    return f"internal error ({type(error).__name__}: {error}); please report it"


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


class _Version(argparse.Action):
    """``--version``: looked up only when asked for (reading the metadata takes a while)."""

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(f"smismo {smismo.__version__}")
        parser.exit()


def _parser(argv: Sequence[str]) -> Parser:
    """The parser: the full one of the command in ``argv``, the others by name and help."""
    parser = Parser(
        prog="smismo",
        description="Model, analyse and control separate meter-in separate meter-out "
        "hydraulic actuators.",
    )
    parser.add_argument(
        "--version",
        action=_Version,
        nargs=0,
        default=argparse.SUPPRESS,
        help="print the version and exit",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    chosen = BY_NAME.get(next((a for a in argv if not a.startswith("-")), ""))
    built = False  # the chosen command's module adds its commands where its first one stands
    for command in COMMANDS:
        if chosen is None or command.module != chosen.module:
            commands.add_parser(command.name, help=command.help, aliases=list(command.aliases))
        elif not built:
            importlib.import_module(command.module).add_commands(commands)
            built = True
    return parser
