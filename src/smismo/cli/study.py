"""``smismo study montecarlo|sensitivity|uncertainty``: robustness over uncertain parameters."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from smismo._atomic import write_text_atomic
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError, quantity, show_or_write
from smismo.cli.axis_options import add_axis_arguments, with_axis_arguments
from smismo.cli.format import table
from smismo.cli.operating import add_supply_argument, configuration, with_supply
from smismo.cli.progress import Progress
from smismo.cli.simulate import controller_files, controller_names
from smismo.config import read_toml
from smismo.control import catalogue
from smismo.errors import ConfigError
from smismo.report import save_figure
from smismo.report.study_figures import distribution_figure, sensitivity_figure
from smismo.report.tables import write_table
from smismo.scenario import PRESETS, load_scenario, preset
from smismo.study.engines import ENGINES, run_study
from smismo.study.ranking import rank_controllers, ranking_table
from smismo.study.robustness import StudyDefinition
from smismo.study.summary import load_table, summarise_table
from smismo.study.uncertainty import (
    UncertainParameters,
    default_uncertainty,
    uncertainty_from_document,
    uncertainty_to_document,
)

__all__ = ["add_commands"]


def add_commands(commands: Any) -> None:
    """Register ``study`` and its kinds."""
    parser = add_command_parser(commands, "study")
    kinds = parser.add_subparsers(dest="study", metavar="KIND", required=True)
    for kind, summary in (
        ("montecarlo", "N draws of the uncertain parameters, every controller on each"),
        ("sensitivity", "each uncertain parameter alone over its range"),
    ):
        sub = kinds.add_parser(kind, help=summary, description=summary)
        sub.add_argument(
            "--controllers", metavar="LIST",
            help=f"comma separated, of {','.join(catalogue.names())}, or all (default lqi,lqg-i, "
            "or none when --controller-file is given)",
        )  # fmt: skip
        sub.add_argument(
            "--controller-file", action="append", default=[], metavar="FILE",
            help="an exported controller (controller.json or smismo_controller.c) to study "
            "too, as it is; repeatable",
        )  # fmt: skip
        sub.add_argument(
            "--samples", type=int, default=100 if kind == "montecarlo" else 5, metavar="N",
            help="draws (montecarlo) or levels per parameter (sensitivity)",
        )  # fmt: skip
        sub.add_argument("--seed", type=int, default=0, metavar="S", help="study seed")
        sub.add_argument("--uncertainty", metavar="FILE", help="uncertain parameters (TOML)")
        sub.add_argument(
            "--scenario", metavar="FILE|NAME", default="thesis-horizontal",
            help=f"scenario file or preset ({', '.join(PRESETS)})",
        )  # fmt: skip
        sub.add_argument("--config", metavar="FILE", help="the nominal system (TOML)")
        add_supply_argument(sub)
        sub.add_argument("--anti-windup", action="store_true", help="with anti-windup")
        sub.add_argument(
            "--tracking-time", type=quantity("time"), metavar="T",
            help="anti-windup time constant [s] (default the scenario's, 0.1 s)",
        )  # fmt: skip
        sub.add_argument("--engine", choices=ENGINES, default="local", help="where to run")
        sub.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, tcp://host:port")
        sub.add_argument("--workers", type=int, metavar="N", help="worker processes (all cores)")
        sub.add_argument("--out", metavar="DIR", required=True, help="study folder (resumable)")
        sub.add_argument("--quiet", action="store_true", help="no progress display")
        add_axis_arguments(sub)
        sub.set_defaults(run=_run, kind=kind)
    defaults = kinds.add_parser(
        "uncertainty", help="write or show the default uncertain parameters"
    )
    defaults.add_argument("--write", metavar="FILE", help="write them here (TOML)")
    defaults.add_argument("--force", action="store_true", help="overwrite an existing FILE")
    defaults.set_defaults(run=_uncertainty)


def dumps_uncertainty(space: UncertainParameters) -> str:
    """TOML of uncertain parameters: ``[uncertainty]`` with one distribution per line."""
    lines = [
        "# Uncertain parameters of a smismo robustness study, SI units (load_level,",
        "# valve_flow_gain: factors; noise_level: fraction of the operating values; the axis",
        "# effects sensor_delay, sensor_lag, jitter, command_delay, computation_delay [s],",
        "# pressure_step, pressure_offset [Pa], dead_band, flow_asymmetry [-]).",
        "# Each: {uniform = [low, high]} or {normal = [mean, standard deviation]}.",
        "[uncertainty]",
    ]
    for name, entry in uncertainty_to_document(space).items():
        ((kind, (low, high)),) = entry.items()
        lines.append(f"{name} = {{{kind} = [{low!r}, {high!r}]}}")
    return "\n".join(lines) + "\n"


def _load_uncertainty(path: str | None) -> UncertainParameters:
    if path is None:
        return default_uncertainty()
    document = read_toml(path, "uncertainty file")
    if set(document) != {"uncertainty"} or not isinstance(document["uncertainty"], dict):
        raise ConfigError(f"{path}: expected one [uncertainty] section")
    return uncertainty_from_document(document["uncertainty"], path)


def _uncertainty(args: argparse.Namespace) -> int:
    text = dumps_uncertainty(default_uncertainty())
    return show_or_write(
        text, args.write, args.force, lambda target: write_text_atomic(target, text)
    )


def _run(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise CommandLineError(f"--samples {args.samples}: N must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise CommandLineError(f"--workers {args.workers}: need at least 1")
    config = configuration(args)
    scenario = (
        preset(args.scenario)
        if args.scenario in PRESETS and not Path(args.scenario).exists()
        else load_scenario(args.scenario)
    )
    if args.tracking_time is not None:
        scenario = dataclasses.replace(scenario, tracking_time=args.tracking_time)
    scenario = with_axis_arguments(scenario, args)
    files = controller_files(args.controller_file)
    if args.controllers is None:
        names = [] if files else ["lqi", "lqg-i"]
    else:
        names = controller_names(args.controllers)
    definition = StudyDefinition(
        kind=args.kind,
        controllers=(*names, *(source.label for source in files)),
        files=tuple(files),
        samples=args.samples,
        seed=args.seed,
        uncertainty=_load_uncertainty(args.uncertainty),
        scenario=scenario,
        system=with_supply(config.system, args.supply),
        condition=config.operating_point,
        anti_windup=args.anti_windup,
    )
    progress = Progress(quiet=args.quiet)
    start = time.perf_counter()
    try:
        outcome = run_study(
            definition, args.out, engine=args.engine, scheduler=args.scheduler,
            workers=args.workers, progress=progress,
        )  # fmt: skip
    finally:
        progress.close()
    elapsed = time.perf_counter() - start
    folder = Path(args.out)
    results = load_table(outcome.results)
    header, rows = summarise_table(results)
    write_table(folder, "summary", header, rows)
    if args.kind == "montecarlo":
        save_figure(distribution_figure(results), folder, "distributions")
        rank_header, rank_rows = ranking_table(rank_controllers(results))
        write_table(folder, "ranking", rank_header, rank_rows)
    else:
        save_figure(sensitivity_figure(results), folder, "sensitivity_velocity_rmse")
        save_figure(
            sensitivity_figure(results, "saturation_time"), folder, "sensitivity_saturation"
        )
    timing = {"computed_runs": outcome.computed, "total_runs": outcome.total, "seconds": elapsed}
    write_text_atomic(folder / "timing.json", json.dumps(timing, indent=1))
    print(
        f"{args.kind}: {outcome.total} runs ({outcome.computed} computed now) on the "
        f"{args.engine} engine in {elapsed:.1f} s"
    )
    print(table(header, rows))
    if args.kind == "montecarlo":
        print("\nRanking (paired over the draws; velocity RMSE)")
        print(table(rank_header, rank_rows))
    print(f"wrote {folder}/results.csv, summary.(md|csv), ranking.(md|csv) and figures")
    return 0
