"""``smismo reproduce``: the thesis study end to end, into a report folder."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from smismo._atomic import atomic_folder
from smismo.cli._commands import add_command_parser
from smismo.cli.operating import configuration
from smismo.cli.progress import Progress
from smismo.thesis.report import write_report
from smismo.thesis.study import run_thesis_study

__all__ = ["add_commands"]


def add_commands(commands: Any) -> None:
    """Register ``reproduce``."""
    parser = add_command_parser(commands, "reproduce")
    parser.add_argument("--config", metavar="FILE", help="your system (smismo config --write)")
    parser.add_argument("--out", metavar="DIR", default="report", help="report folder (report)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="coarser sweeps, 10 s scenarios, 2 Monte Carlo draws",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(run=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    config = configuration(args)
    command = (
        "smismo " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["reproduce"] else "smismo reproduce"
    )
    progress = Progress(quiet=args.quiet)
    try:
        with atomic_folder(args.out) as folder:
            study = run_thesis_study(
                config.system,
                config.operating_point,
                quick=args.quick,
                progress=lambda done, total, label: progress(done, total + 1, label),
                identified=config.identified,
            )
            write_report(
                study,
                folder,
                command=command,
                progress=lambda done, total, label: progress(7 + done / total, 8, label),
            )
    finally:
        progress.close()
    elapsed = time.perf_counter() - start
    print(f"wrote {args.out}/report.html and report.md in {elapsed:.1f} s")
    return 0
