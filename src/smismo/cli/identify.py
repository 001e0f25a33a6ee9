"""``smismo identify``: a real axis's parameters fitted to its test-bench record."""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from smismo._atomic import atomic_folder, check_folder
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.operating import configuration
from smismo.cli.progress import Progress
from smismo.errors import SmismoError
from smismo.identify.experiment import design_experiment
from smismo.identify.fit import DEFAULT_KEYS, SIGNALS, fit_parameters, fit_percent, fit_record
from smismo.identify.records import Record, read_record
from smismo.identify.replay import DEFAULT_SEGMENT, Replay
from smismo.report.identification import Identified, write_identification
from smismo.report.identify_figures import experiment_figure
from smismo.report.output import save_figure, write_csv

__all__ = ["add_commands"]

MIN_SEGMENT = 0.01
"""The shortest shooting segment [s]."""


def add_commands(commands: Any) -> None:
    """Register ``identify`` and ``experiment``."""
    experiment = add_command_parser(
        commands,
        "experiment",
        description=(
            "Both valves stepping together to new levels, in and out in turn, tried on the "
            "configured system so that the piston keeps off the stroke's ends and the "
            "pressures stay within [tank, supply]. Writes the commands (CSV) and a preview."
        ),
    )
    experiment.add_argument("--config", metavar="FILE", help="the system to design it for")
    experiment.add_argument("--duration", type=quantity("time"), required=True, metavar="T",
                            help="length of the experiment [s]")  # fmt: skip
    experiment.add_argument("--load", type=quantity("force"), default=0.0, metavar="F",
                            help="external force during it [N] (default 0)")  # fmt: skip
    experiment.add_argument("--step", type=quantity("time"), default=0.5, metavar="T",
                            help="time between level changes [s] (default 0.5 s)")  # fmt: skip
    experiment.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the levels")
    experiment.add_argument("--out", required=True, metavar="FILE",
                            help="the commands (CSV); a preview beside it")  # fmt: skip
    experiment.add_argument(
        "--record", metavar="FILE",
        help="also write the predicted response as a record (CSV, sensor noise x_p 20 um, "
        "v 0.5 mm/s, p 0.3 bar): a dry run of smismo identify",
    )  # fmt: skip
    experiment.set_defaults(run=_experiment)

    parser = add_command_parser(
        commands,
        "identify",
        description=(
            "Output-error fit of configuration parameters to a record (CSV with a header "
            "row, units in brackets, or .mat in SI): columns time, x_vp, x_vr, x_p, p_p, p_r "
            "and optionally v, F_ext. Writes fitted.toml, fit.json, figures, data and a "
            "summary into DIR."
        ),
    )
    parser.add_argument("--data", required=True, metavar="FILE", help="the record to fit")
    parser.add_argument("--config", metavar="FILE", help="the base system (TOML)")
    parser.add_argument(
        "--fit", default=",".join(DEFAULT_KEYS), metavar="KEYS",
        help=f"comma separated configuration keys (default {','.join(DEFAULT_KEYS)})",
    )  # fmt: skip
    parser.add_argument("--validate", metavar="FILE", help="a second record to predict")
    parser.add_argument(
        "--segment", type=quantity("time"), default=DEFAULT_SEGMENT, metavar="T",
        help=f"shooting segment length [s] (default {DEFAULT_SEGMENT:g} s)",
    )  # fmt: skip
    parser.add_argument(
        "--load", type=quantity("force"), default=0.0, metavar="F",
        help="external force [N] where the record has no F_ext column (default 0)",
    )  # fmt: skip
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write (replaced)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(run=_identify)


SENSOR_NOISE = np.array([20e-6, 0.5e-3, 0.3e5, 0.3e5])
"""Standard deviations of the noise of ``experiment --record``: x_p, v, p_p, p_r (SI)."""
MIN_TRAVEL = 1e-3
"""The least piston travel a record must show [m]."""


class IdentificationError(SmismoError, ValueError):
    """A record from which the parameters cannot be identified."""


def _check_motion(record: Record) -> None:
    travel = float(np.ptp(record.position))
    if travel < MIN_TRAVEL:
        raise IdentificationError(
            f"{record.source}: the piston does not move (x_p spans {1e3 * travel:.3g} mm, "
            f"less than {1e3 * MIN_TRAVEL:g} mm): nothing is identifiable from it"
        )


def _identify(args: argparse.Namespace) -> int:
    check_folder(args.out)
    if not (args.segment >= MIN_SEGMENT and math.isfinite(args.segment)):
        raise CommandLineError(
            f"--segment {args.segment:g} s is out of range: allowed [{MIN_SEGMENT:g}, inf) s"
        )
    keys = [key.strip() for key in args.fit.split(",") if key.strip()]
    base = configuration(args)
    fit_parameters(base.system, keys)  # bad keys before reading anything large
    record = read_record(args.data)
    _check_motion(record)
    validation = read_record(args.validate) if args.validate is not None else None
    if validation is not None:
        _check_motion(validation)
    progress = Progress(quiet=args.quiet)
    start = time.perf_counter()
    try:
        result = fit_record(
            base.system, record, keys, segment=args.segment, force=args.load,
            progress=lambda done, cost: progress(
                min(done, 400), 400, f"{done} replays, cost {cost:.4g}"
            ),
        )  # fmt: skip
    finally:
        progress.close()
    seconds = time.perf_counter() - start
    if all(result.determined):
        raise IdentificationError(
            f"{args.data}: the record determines none of {', '.join(keys)} "
            f"({result.determined[0]}, ...): record an excitation that moves the piston "
            "both ways at several speeds (smismo experiment)"
        )
    identified = Identified(base=base, result=result, record=record, data=str(args.data),
                            seconds=seconds)  # fmt: skip
    if validation is not None:
        # a prediction: the fitted model run free from the record's first measured state
        # (and from the first state after each gap), as it would run in a simulation
        predicted = Replay(validation, math.inf, args.load).run(result.system)[:, :4]
        diverged = np.flatnonzero(~np.isfinite(predicted).all(axis=1))
        if diverged.size:
            warnings.warn(
                f"{args.validate}: the fitted model's run diverged at t = "
                f"{validation.time[diverged[0]]:g} s; its validation fit is not defined",
                stacklevel=1,
            )
        measured = validation.measured()
        scores = {
            name: fit_percent(measured[:, i], predicted[:, i])
            for i, name in enumerate(SIGNALS)
            if name in result.fit_percent
        }
        identified = dataclasses.replace(
            identified, validation=validation, validation_model=predicted,
            validation_fit_percent=scores,
        )  # fmt: skip
    with atomic_folder(args.out) as folder:
        write_identification(folder, identified)
    for item, value, std, reason in zip(
        result.parameters, result.values, result.std, result.determined, strict=True
    ):
        status = f"  NOT DETERMINED: {reason}" if reason else ""
        print(f"{item.key:28s} {value:12.6g} +- {std:.3g} {item.unit}{status}")
    fits = ", ".join(f"{k} {v:.1f} %" for k, v in result.fit_percent.items())
    print(f"fit: {fits}")
    if identified.validation_fit_percent is not None:
        scored = identified.validation_fit_percent.items()
        print(f"validation: {', '.join(f'{k} {v:.1f} %' for k, v in scored)}")
    print(f"{result.evaluations} replays in {seconds:.1f} s; wrote {args.out}/ (fitted.toml, "
          "fit.json, summary.html)")  # fmt: skip
    return 0


def _experiment(args: argparse.Namespace) -> int:
    target = Path(args.out)
    if target.suffix.lower() != ".csv":
        raise CommandLineError(f"--out {args.out}: the commands are written as CSV (FILE.csv)")
    if target.is_dir() or not target.parent.is_dir():
        raise CommandLineError(f"--out {args.out}: not a file in an existing folder")
    if args.seed < 0:
        raise CommandLineError(f"--seed {args.seed}: allowed [0, inf) integers")
    if not 0.01 <= args.step <= 60.0:
        raise CommandLineError(f"--step {args.step:g} s is out of range: allowed [0.01, 60] s")
    system = configuration(args).system
    designed = design_experiment(system, args.duration, force=args.load, step=args.step,
                                 seed=args.seed)  # fmt: skip
    figure = experiment_figure(designed, system.cylinder.stroke, system.supply.supply_pressure)
    header = ["time [s]", "x_vp [-]", "x_vr [-]", "F_ext [N]"]
    columns = [designed.time, designed.commands[:, 0], designed.commands[:, 1],
               np.full(designed.time.size, designed.force)]  # fmt: skip
    record = None
    if args.record is not None:
        record = Path(args.record)
        if record.suffix.lower() != ".csv" or record.is_dir() or not record.parent.is_dir():
            raise CommandLineError(f"--record {args.record}: not a .csv file in an existing folder")
    write_csv(target, header, columns)
    if record is not None:
        noise = np.random.default_rng([args.seed, 1]).normal(size=designed.predicted.shape)
        measured = designed.predicted + noise * SENSOR_NOISE
        names = ["x_p [m]", "v [m/s]", "p_p [Pa]", "p_r [Pa]"]
        write_csv(record, [*header, *names], [*columns, *measured.T])
    save_figure(figure, target.parent, target.stem, "the commands and the response the "
                "configured system predicts")  # fmt: skip
    x, p = designed.predicted[:, 0], designed.predicted[:, 2:4]
    print(f"{designed.time.size} samples over {designed.time[-1]:g} s: x_p from "
          f"{1e3 * x.min():.0f} to {1e3 * x.max():.0f} mm, pressures {p.min() / 1e5:.0f} to "
          f"{p.max() / 1e5:.0f} bar (predicted); wrote {target} and {target.with_suffix('.png')}"
          + (f" and {record}" if record is not None else ""))  # fmt: skip
    return 0
