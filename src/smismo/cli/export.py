"""``smismo export``: a designed controller as a description, C, Structured Text or an FMU."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from smismo._atomic import check_folder, prepare_folder, write_files_atomic
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.operating import add_operating_point_arguments, condition
from smismo.cli.simulate import controller_name
from smismo.control import catalogue
from smismo.control.controller import DEFAULT_TRACKING_TIME
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME
from smismo.export import describe
from smismo.export.c_code import HEADER, SOURCE, generate_c
from smismo.export.files import DESCRIPTION
from smismo.export.fmu import build_fmu, model_identifier
from smismo.export.structured_text import FILE, generate_structured_text

__all__ = ["FORMATS", "add_commands"]

FORMATS = ("json", "c", "st", "fmu")
MIN_SAMPLE_TIME, MAX_SAMPLE_TIME = 1e-6, 1.0
"""The sample times an export accepts [s] (within what a description may hold)."""


def add_commands(commands: Any) -> None:
    """Register ``export``."""
    names = ", ".join(catalogue.names())
    parser = add_command_parser(
        commands,
        "export",
        description=(
            "Design a controller at the operating point and write it for a target: "
            f"{DESCRIPTION} always, and the format's files beside it."
        ),
    )
    parser.add_argument(
        "--controller", required=True, type=controller_name, metavar="NAME",
        help=f"the controller: one of {names}",
    )  # fmt: skip
    add_operating_point_arguments(parser)
    parser.add_argument(
        "--format", choices=FORMATS, default="json",
        help=f"json: {DESCRIPTION} only; c: {HEADER} and {SOURCE}; st: {FILE} (IEC "
        "61131-3); fmu: an FMI 2.0 co-simulation FMU, compiled for this machine",
    )  # fmt: skip
    parser.add_argument(
        "--precision", choices=["double", "single"], default="double",
        help="arithmetic of the C and the FMU (single: float)",
    )  # fmt: skip
    parser.add_argument(
        "--sample-time", type=quantity("time"), default=DEFAULT_SAMPLE_TIME, metavar="T",
        help=f"controller sample time [s] (default {1e3 * DEFAULT_SAMPLE_TIME:g} ms)",
    )  # fmt: skip
    parser.add_argument(
        "--domain", choices=["discrete", "continuous"], default="discrete",
        help="design the gains for the sampled controller (default) or in continuous time",
    )  # fmt: skip
    parser.add_argument("--anti-windup", action="store_true", help="with anti-windup")
    parser.add_argument(
        "--tracking-time", type=quantity("time"), default=DEFAULT_TRACKING_TIME, metavar="T",
        help=f"anti-windup time constant [s] (default {DEFAULT_TRACKING_TIME:g} s)",
    )  # fmt: skip
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write into")
    parser.set_defaults(run=_export)


def _export(args: argparse.Namespace) -> int:
    check_folder(args.out)  # a bad --out before any computing
    if not MIN_SAMPLE_TIME <= args.sample_time <= MAX_SAMPLE_TIME:
        raise CommandLineError(
            f"--sample-time {args.sample_time:g} s is out of range: allowed "
            f"[{MIN_SAMPLE_TIME:g}, {MAX_SAMPLE_TIME:g}] s"
        )
    if not (args.tracking_time > 0.0 and math.isfinite(args.tracking_time)):
        raise CommandLineError(
            f"--tracking-time {args.tracking_time:g} s is out of range: allowed (0, inf) s"
        )
    entry = catalogue.entry(args.controller)
    if args.anti_windup and not entry.winds_up:
        raise CommandLineError(
            f"{args.controller} has no integrator: --anti-windup applies to "
            f"{', '.join(catalogue.names(winds_up=True))}"
        )
    if args.precision == "single" and args.format in ("json", "st"):
        raise CommandLineError(
            f"--precision single applies to --format c and fmu (the {args.format} export "
            "is in double precision)"
        )
    if entry.predictive and args.domain != "discrete":
        raise CommandLineError(
            f"--domain {args.domain}: {args.controller} is designed for the sampled "
            "controller only (its programme is in discrete time)"
        )
    if entry.predictive and args.precision == "single":
        raise CommandLineError(
            f"--precision single: {args.controller} is exported in double precision only "
            "(its programme's solver works to the tolerances of doubles)"
        )
    system, chosen = condition(args)
    controller = catalogue.build(
        args.controller, system, chosen, sample_time=args.sample_time, domain=args.domain,
        anti_windup=args.anti_windup, tracking_time=args.tracking_time,
    )  # fmt: skip
    description = describe(controller)
    files: dict[str, bytes] = {DESCRIPTION: description.dumps().encode()}
    if args.format == "c":
        code = generate_c(description, args.precision)
        files.update({HEADER: code.header.encode(), SOURCE: code.source.encode()})
    elif args.format == "st":
        files[FILE] = generate_structured_text(description).encode()
    elif args.format == "fmu":
        files[model_identifier(description) + ".fmu"] = build_fmu(description, args.precision)
    folder = prepare_folder(args.out)  # everything is computed: now write, all or none
    write_files_atomic(folder, files)
    written = ", ".join(str(Path(args.out) / name) for name in files)
    print(f"{controller.label} ({args.format}): wrote {written}")
    return 0
