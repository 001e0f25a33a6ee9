"""``smismo simulate``, ``smismo compare`` and ``smismo scenario``: the closed loop (ch. 7)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from smismo._atomic import check_folder, prepare_folder
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError, quantity, show_or_write
from smismo.cli.axis_options import add_axis_arguments, with_axis_arguments
from smismo.cli.format import table
from smismo.cli.operating import (
    add_operating_point_arguments,
    add_supply_argument,
    condition,
    with_supply,
)
from smismo.cli.progress import Progress
from smismo.control import PredictiveController, catalogue
from smismo.control.controller import label
from smismo.control.mpc import QP_SOLVERS
from smismo.errors import ParameterError
from smismo.export.c_code import SOURCE
from smismo.export.files import DESCRIPTION, ControllerSource, read_controller_file
from smismo.report import save_figure, write_csv
from smismo.report.describe import describe_condition
from smismo.report.metering_figures import mode_timeline_figure
from smismo.report.metering_tables import metering_baseline, metering_table
from smismo.report.simulation_figures import COMPARISON_FIGURES, run_figure
from smismo.report.supply_tables import supply_table
from smismo.report.tables import comparison_table, margins_table, step_time_table, write_table
from smismo.scenario import (
    PRESETS,
    Scenario,
    dumps_scenario,
    load_scenario,
    preset,
    save_scenario,
)
from smismo.simulation import SIGNALS, SimulationResult
from smismo.study.comparison import ComparisonRun, compare_controllers
from smismo.study.savings import MODE_CHOICES

__all__ = [
    "RunStatusWarning",
    "add_commands",
    "chosen_scenario",
    "controller_files",
    "controller_name",
    "controller_names",
    "write_series",
]


class RunStatusWarning(UserWarning):
    """A run did not end ``ok``.

    It diverged, its start was unreachable, or its pressures left the plant's range.
    """


def add_commands(commands: Any) -> None:
    """Register ``simulate``, ``compare`` and ``scenario``."""
    everything = ", ".join(catalogue.names())
    single = add_command_parser(commands, "simulate")
    which = single.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--controller",
        type=controller_name,
        metavar="NAME",
        help=f"the controller: one of {everything}",
    )
    which.add_argument(
        "--controller-file",
        metavar="FILE",
        help=f"an exported controller: {DESCRIPTION} (or its folder), or {SOURCE} to run the "
        "compiled C in the loop",
    )
    _common(single)
    single.set_defaults(run=_simulate)

    several = add_command_parser(commands, "compare")
    several.add_argument(
        "--controllers",
        metavar="LIST",
        help=f"comma separated of {everything}, or all (default the thesis' five, or none "
        "when --controller-file is given)",
    )
    several.add_argument(
        "--controller-file",
        action="append",
        default=[],
        metavar="FILE",
        help=f"an exported controller ({DESCRIPTION} or {SOURCE}) to compare too; repeatable",
    )
    _common(several)
    several.set_defaults(run=_compare)

    scenario = add_command_parser(commands, "scenario")
    scenario.add_argument("--preset", choices=list(PRESETS), default="thesis-horizontal")
    scenario.add_argument("--write", metavar="FILE", help="write it here (else print it)")
    scenario.add_argument("--force", action="store_true", help="overwrite an existing FILE")
    scenario.set_defaults(run=_scenario)


def _common(parser: argparse.ArgumentParser) -> None:
    add_operating_point_arguments(parser)
    group = parser.add_argument_group("simulation")
    group.add_argument(
        "--plant", choices=["nonlinear", "linear"], default="nonlinear", help="the plant model"
    )
    group.add_argument(
        "--scenario",
        metavar="FILE|NAME",
        help=f"a scenario file or preset ({', '.join(PRESETS)}); default: thesis-linear for "
        "the linear plant, thesis-horizontal or thesis-vertical for the nonlinear one",
    )
    group.add_argument("--seed", type=int, metavar="N", help="noise seed (default the scenario's)")
    group.add_argument(
        "--duration", type=quantity("time"), metavar="T", help="shorten or extend the run [s]"
    )
    group.add_argument(
        "--domain",
        choices=["discrete", "continuous"],
        default="discrete",
        help="design the gains for the sampled controller (default) or in continuous time",
    )
    group.add_argument(
        "--anti-windup",
        choices=["off", "on", "both"],
        default="off",
        help="anti-windup of the controllers that have integrators or dynamics",
    )
    group.add_argument(
        "--tracking-time",
        type=quantity("time"),
        metavar="T",
        help="anti-windup time constant [s] (default the scenario's, 0.1 s)",
    )
    group.add_argument(
        "--metering",
        type=_metering,
        default=("normal",),
        metavar="LIST",
        help="run the controllers in these ways, comma-separated: normal (the thesis: 20 bar, "
        "no modes), powered (extension and retraction modes at the planned pressure), auto "
        "(every metering mode, switched on the fly); default normal",
    )
    group.add_argument(
        "--qp-solver",
        choices=QP_SOLVERS,
        default="active-set",
        help="the predictive controllers' programme solver: smismo's exact active-set method "
        "(default) or OSQP (the [mpc] extra)",
    )
    add_supply_argument(group)
    group.add_argument("--out", metavar="DIR", help="folder for figures, tables and time series")
    group.add_argument("--json", action="store_true", help="print the metrics as JSON")
    group.add_argument("--quiet", action="store_true", help="no progress display")
    add_axis_arguments(parser)


def chosen_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``--scenario``, ``--vertical``, ``--duration`` and the axis flags."""
    if args.scenario is None:
        name = "thesis-linear" if args.plant == "linear" else "thesis-horizontal"
        if args.vertical and args.plant == "nonlinear":
            name = "thesis-vertical"
        scenario = preset(name)
    elif args.scenario in PRESETS and not Path(args.scenario).exists():
        scenario = preset(args.scenario)
    else:
        scenario = load_scenario(args.scenario)
    if args.vertical and not scenario.vertical:
        scenario = dataclasses.replace(scenario, vertical=True)
    if args.duration is not None:
        scenario = _with_duration(scenario, args.duration)
    if args.tracking_time is not None:
        scenario = dataclasses.replace(scenario, tracking_time=args.tracking_time)
    if args.seed is not None and args.seed < 0:
        raise CommandLineError(f"--seed {args.seed}: allowed [0, inf) integers")
    return with_axis_arguments(scenario, args)


def _with_duration(scenario: Scenario, duration: float) -> Scenario:
    """The scenario cut or extended to ``duration``; a measured step beyond it is dropped."""
    step = scenario.metrics_step
    beyond = step is not None and step >= duration
    return dataclasses.replace(scenario, duration=duration, metrics_step=None if beyond else step)


def _metering(text: str) -> tuple[str, ...]:
    chosen = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    wrong = [part for part in chosen if part not in MODE_CHOICES]
    if wrong or not chosen:
        raise argparse.ArgumentTypeError(
            f"{wrong[0] if wrong else text!r} is not a way to run: allowed "
            f"{', '.join(MODE_CHOICES)}, comma-separated"
        )
    return chosen


def _anti_windup(choice: str) -> tuple[bool, ...]:
    return {"off": (False,), "on": (True,), "both": (False, True)}[choice]


def controller_name(text: str) -> str:
    """An argparse ``type``: a name the controller catalogue has."""
    try:
        return catalogue.entry(text).name
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def controller_names(text: str, flag: str = "--controllers") -> list[str]:
    """Controller names from a comma-separated list (or ``all``), checked by the catalogue."""
    try:
        return list(catalogue.parse_names(text))
    except ParameterError as error:
        raise CommandLineError(f"{flag}: {error}") from None


def controller_files(paths: list[str]) -> list[ControllerSource]:
    """The controller files named on the command line, read (their labels distinct)."""
    sources = [read_controller_file(path) for path in paths]
    labels = [source.label for source in sources]
    for repeated in {name for name in labels if labels.count(name) > 1}:
        raise CommandLineError(
            f"--controller-file: two files are both {repeated}: give each export its own folder"
        )
    return sources


def _run(
    args: argparse.Namespace, names: list[str], files: Sequence[str] = ()
) -> tuple[list[ComparisonRun], Path | None, str]:
    if args.out is not None:
        check_folder(args.out)  # a bad --out before any computing
    predictive = catalogue.names(predictive=True)
    if args.qp_solver != "active-set" and not any(name in predictive for name in names):
        raise CommandLineError(
            f"--qp-solver {args.qp_solver} applies to the predictive controllers named by "
            f"--controller(s) ({', '.join(predictive)}); none is (a controller file keeps "
            "its own solver)"
        )
    system, chosen = condition(args)
    system = with_supply(system, args.supply)
    scenario = chosen_scenario(args)
    built = [source.build() for source in controller_files(list(files))]
    kept = [c.label for c in built if isinstance(c, PredictiveController)]
    if args.qp_solver != "active-set" and kept:
        warnings.warn(
            f"--qp-solver {args.qp_solver} applies to the named controllers; the controller "
            f"files' {', '.join(kept)} run the solver they were exported with (active-set)",
            stacklevel=1,
        )
    progress = Progress(quiet=args.quiet)
    try:
        runs = compare_controllers(
            system,
            chosen,
            names,
            scenario,
            plant=args.plant,
            domain=args.domain,
            anti_windup=_anti_windup(args.anti_windup),
            seed=args.seed,
            progress=progress,
            built=built,
            metering=args.metering,
            qp_solver=args.qp_solver,
        )
    finally:
        progress.close()
    for run in runs:
        if run.summary.status != "ok":
            warnings.warn(
                f"{run.summary.label}: {run.summary.status}: {run.summary.status_reason}",
                RunStatusWarning,
                stacklevel=1,
            )
    folder = prepare_folder(args.out) if args.out is not None else None
    mounted = system.with_mounting(vertical=scenario.vertical)
    caption = (
        f"Linearised at {describe_condition(mounted, chosen)}; "
        f"{args.domain} design, seed {runs[0].result.seed}"
    )
    return runs, folder, caption


def write_series(folder: Path, stem: str, result: SimulationResult) -> None:
    """Write ``result``'s time series as ``<stem>.csv`` (SI units in the header)."""
    signals = result.signals()
    write_csv(
        folder / f"{stem}.csv",
        [f"{name} [{SIGNALS[name]}]" for name in signals],
        list(signals.values()),
    )


def _report(runs: list[ComparisonRun], folder: Path | None, caption: str, as_json: bool) -> None:
    header, rows = comparison_table([run.summary for run in runs])
    margin_header, margin_rows = margins_table([run.controller for run in runs])
    metering_header, metering_rows = metering_table([run.result for run in runs])
    supply_header, supply_rows = supply_table([run.result for run in runs])
    if folder is not None:
        write_table(folder, "metrics", header, rows)
        if metering_rows:
            write_table(folder, "metering", metering_header, metering_rows)
        if supply_rows:
            write_table(folder, "supply", supply_header, supply_rows)
        write_table(folder, "margins", margin_header, margin_rows)
        step_header, step_rows = step_time_table([run.result for run in runs])
        if step_rows:
            write_table(folder, "step_times", step_header, step_rows)
    if as_json:
        print(json.dumps([_finite(run.summary.as_dict()) for run in runs], indent=1))
    else:
        print(f"{runs[0].result.scenario.name} on the {runs[0].result.plant} plant ({caption})")
        print(table(header, rows))
        print(
            "\nMargins on the linear model at the linearisation point (loop broken at the valves)"
        )
        print(table(margin_header, margin_rows))
        if metering_rows:
            print("\nMetering modes (pump energy p_s Q_s: a constant-pressure supply)")
            print(table(metering_header, metering_rows))
        if supply_rows:
            print("\nThe supply, from the pump's shaft to the axes (docs: Supplies)")
            print(table(supply_header, supply_rows))
        step_header, step_rows = step_time_table([run.result for run in runs])
        if step_rows:
            sample_time = runs[0].result.scenario.sample_time
            print(
                f"\nTime per controller step on this machine (sample time {1e3 * sample_time:g} ms)"
            )
            print(table(step_header, step_rows))
        if folder is not None:
            print(f"wrote {folder}/")


def _finite(values: dict[str, Any]) -> dict[str, Any]:
    return {
        key: None if isinstance(v, float) and not math.isfinite(v) else v
        for key, v in values.items()
    }


def _simulate(args: argparse.Namespace) -> int:
    if args.controller_file is not None:
        if args.anti_windup != "off" or args.domain != "discrete":
            raise CommandLineError(
                "--controller-file: the file's controller was designed at export; "
                "--anti-windup and --domain apply to built-in controllers"
            )
        runs, folder, caption = _run(args, [], [args.controller_file])
    elif args.anti_windup != "off" and not catalogue.entry(args.controller).winds_up:
        raise CommandLineError(
            f"{args.controller} has no integrator: --anti-windup applies to "
            f"{', '.join(catalogue.names(winds_up=True))}"
        )
    else:
        runs, folder, caption = _run(args, [args.controller])
    if folder is not None:
        for run in runs:
            stem = _stem(run)
            save_figure(run_figure(run.result), folder, f"run_{stem}", caption)
            write_series(folder, f"timeseries_{stem}", run.result)
    _report(runs, folder, caption, args.json)
    return 0


def _stem(run: ComparisonRun) -> str:
    return label(run.summary.controller, run.summary.anti_windup, "_")


def _compare(args: argparse.Namespace) -> int:
    if args.controllers is None:
        names = [] if args.controller_file else list(catalogue.names(thesis=True))
    else:
        names = controller_names(args.controllers)
    runs, folder, caption = _run(args, names, args.controller_file)
    if folder is not None:
        results = [run.result for run in runs]
        for name, draw in COMPARISON_FIGURES.items():
            save_figure(draw(results), folder, f"compare_{name}", caption)
        for result in results:
            if result.mode is not None:
                timeline = mode_timeline_figure(result, metering_baseline(result, results))
                save_figure(
                    timeline,
                    folder,
                    f"modes_{label(result.controller, result.anti_windup, '_')}",
                    caption,
                )
        for run in runs:
            write_series(folder, f"timeseries_{_stem(run)}", run.result)
    _report(runs, folder, caption, args.json)
    return 0


def _scenario(args: argparse.Namespace) -> int:
    scenario = preset(args.preset)
    return show_or_write(
        dumps_scenario(scenario),
        args.write,
        args.force,
        lambda target: save_scenario(scenario, target),
    )
