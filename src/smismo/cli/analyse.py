"""``smismo analyse modes|steps|rga|svd|margins|metering|supply``: the system analysis.

The first four are the thesis' chapter 6. ``margins`` analyses the controllers on the
sampled loop (:mod:`smismo.cli.margins`), ``metering`` the independent-metering modes
(:mod:`smismo.cli.analyse_metering`), ``supply`` the axis with its supply line's states
(:mod:`smismo.cli.analyse_supply`).

Each computes first, then writes PNG and SVG figures and CSV tables into ``--out DIR`` and
prints a short table (or, with ``--json``, the numbers) on stdout; the tables are those of
the report (:mod:`smismo.report.analysis_tables`). Nothing is written when the input is bad
or the analysis cannot be computed.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smismo._atomic import check_folder, prepare_folder
from smismo.analysis import (
    PAIRINGS,
    CouplingMap,
    coupling_along_stroke,
    modes_along_stroke,
    pole_zero_map,
    step_comparison,
    structural_properties,
)
from smismo.analysis.stroke import (
    checked_positions,
)
from smismo.analysis.structure import characteristic_scale
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError
from smismo.cli.analyse_metering import metering
from smismo.cli.analyse_supply import supply_analysis
from smismo.cli.analysis_options import (
    OPTIONS,
    checked_count,
    pairings,
    parse_frequencies,
    parse_list,
    parse_positions,
)
from smismo.cli.format import table
from smismo.cli.margins import margins
from smismo.cli.operating import add_operating_point_arguments, condition
from smismo.params import OperatingCondition, SystemParameters
from smismo.report import save_figure, write_csv
from smismo.report.analysis_figures import (
    modes_figure,
    pole_zero_figure,
    rga_figure,
    rga_map_figure,
    step_figure,
    svd_figure,
)
from smismo.report.analysis_tables import (
    Rows,
    coupling_series,
    coupling_table,
    modes_table,
    pole_zero_series,
    step_series,
    step_table,
    structure_table,
    svd_table,
)
from smismo.report.describe import describe_condition, describe_operating_point
from smismo.trim import operating_point_for
from smismo.units import BAR

__all__ = ["add_commands"]

Writer = Callable[[Path], object]
"""Writes one output into the folder."""
Findings = tuple[str, dict[str, Any], list[Writer]]
"""What an analysis gives: the text to print, the numbers for ``--json``, its outputs."""
Analysis = Callable[
    [argparse.Namespace, SystemParameters, OperatingCondition, np.ndarray], Findings
]
_RGA = ("|lambda_11|", "|lambda_12|", "RGA number")
"""The columns of ``rga_*.csv`` besides position and frequency."""
_SVD = ("sigma_max", "sigma_min", "condition number")
"""The columns of ``svd_*.csv`` besides position and frequency."""


def add_commands(commands: Any) -> None:
    """Register ``analyse`` and its analyses on the sub-command parser."""
    parser = add_command_parser(commands, "analyse")
    kinds = parser.add_subparsers(dest="analysis", metavar="ANALYSIS", required=True)
    for name, run, summary in (
        ("modes", _modes, "poles, damping and natural frequency along the stroke"),
        ("steps", _steps, "valve steps, linear against nonlinear model"),
        ("rga", _rga, "relative gain array over frequency and position"),
        ("svd", _svd, "singular values, condition number, controllability"),
        ("margins", margins, "every controller's margins: sensitivity, delay, gain, dead band"),
        ("metering", metering, "where each independent-metering mode holds a steady motion"),
        ("supply", supply_analysis, "the supply line's steady state and modes with the axis"),
    ):
        sub = kinds.add_parser(name, help=summary, description=summary)
        add_operating_point_arguments(sub)
        group = sub.add_argument_group("analysis")
        group.add_argument(
            "--positions",
            metavar="LIST",
            help="chosen piston positions, comma separated, in m or %% of stroke "
            "(default 10%%,50%%,90%%)",
        )
        group.add_argument("--out", metavar="DIR", required=True, help="folder for figures and CSV")
        group.add_argument("--json", action="store_true", help="print the numbers as JSON")
        OPTIONS[name](group)
        sub.set_defaults(run=_runner(run))


def _runner(analysis: Analysis) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        check_folder(args.out)  # a bad --out before any computing
        system, chosen = condition(args)
        positions = checked_positions(system, parse_positions(args.positions, system))
        text, numbers, outputs = analysis(args, system, chosen, positions)
        folder = prepare_folder(args.out)
        for write in outputs:
            write(folder)
        print(json.dumps(numbers, indent=1) if args.json else f"{text}\nwrote {folder}/")
        return 0

    return run


def _printed(title: str, rows: Rows) -> str:
    header, body = rows
    return f"{title}\n{table(header, body)}"


def _figure(draw: Callable[[], Any], stem: str, caption: str) -> Writer:
    return lambda folder: save_figure(draw(), folder, stem, caption)


def _csv(name: str, header: list[str], columns: list[Any]) -> Writer:
    return lambda folder: write_csv(folder / name, header, columns)


# --- the four analyses -----------------------------------------------------------------


def _modes(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> Findings:
    velocities = (
        parse_list(args.velocities, "velocity", "--velocities")
        if args.velocities
        else [chosen.velocity]
    )
    count = checked_count(args)
    conditions = [dataclasses.replace(chosen, velocity=v) for v in velocities]
    results = [modes_along_stroke(system, c, count=count) for c in conditions]
    maps = [
        pole_zero_map(operating_point_for(system, dataclasses.replace(chosen, position=float(x))))
        for x in positions
    ]
    at_chosen = [modes_along_stroke(system, c, positions) for c in conditions]
    caption = describe_condition(system, chosen)
    labels = [f"v = {v:g} m/s" for v in velocities]
    header, columns = _modes_csv(velocities, results)
    outputs = [
        _figure(lambda: modes_figure(results, labels), "modes", caption),
        _figure(lambda: pole_zero_figure(maps), "pole_zero", caption),
        _csv("modes.csv", header, columns),
        _csv("pole_zero.csv", *pole_zero_series(maps)),
    ]
    text = _printed(f"Modes along the stroke ({caption})", modes_table(at_chosen))
    numbers = {
        "velocities": velocities,
        "positions": results[0].positions.tolist(),
        "poles": [[[[p.real, p.imag] for p in row] for row in r.modes.poles] for r in results],
        "damping": [r.modes.damping.tolist() for r in results],
        "natural_frequency": [r.modes.natural_frequency.tolist() for r in results],
    }
    return text, numbers, outputs


def _modes_csv(velocities: list[float], results: list[Any]) -> tuple[list[str], list[Any]]:
    """Every pole of every sweep, one row per velocity and position."""
    header = ["velocity [m/s]", "x_p [m]", "x_p [% of stroke]"]
    n = results[0].modes.poles.shape[1]
    for k in range(n):
        header += [
            f"pole{k + 1} real [rad/s]",
            f"pole{k + 1} imag [rad/s]",
            f"pole{k + 1} damping [-]",
            f"pole{k + 1} natural frequency [rad/s]",
        ]
    columns: list[list[float]] = [[] for _ in header]
    for velocity, result in zip(velocities, results, strict=True):
        for i, x in enumerate(result.positions):
            row = [velocity, x, 100 * result.stroke_fraction[i]]
            for k in range(n):
                pole = result.modes.poles[i, k]
                row += [pole.real, pole.imag, result.modes.damping[i, k],
                        result.modes.natural_frequency[i, k]]  # fmt: skip
            for column, value in zip(columns, row, strict=True):
                column.append(value)
    return header, columns


def _couplings(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    scale: Callable[[str], np.ndarray | None] | None = None,
) -> dict[str, CouplingMap]:
    omega = parse_frequencies(args.frequencies)
    return {
        pairing: coupling_along_stroke(
            system,
            chosen,
            positions,
            omega,
            outputs=pairing,
            output_scale=None if scale is None else scale(pairing),
        )
        for pairing in pairings(args.pairing)
    }


def _rga(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> Findings:
    couplings = _couplings(args, system, chosen, positions)
    stroke = np.linspace(0.0, system.cylinder.stroke, checked_count(args))
    sweeps = {
        pairing: coupling_along_stroke(system, chosen, stroke, coupling.omega, outputs=pairing)
        for pairing, coupling in couplings.items()
    }
    caption = describe_condition(system, chosen)
    outputs = [_figure(lambda: rga_figure(list(couplings.values())), "rga", caption)]
    for pairing, sweep in sweeps.items():
        outputs += [
            _figure(functools.partial(rga_map_figure, sweep), f"rga_map_{pairing}", caption),
            _csv(f"rga_{pairing}.csv", *coupling_series(couplings[pairing], keep=_RGA)),
            _csv(f"rga_map_{pairing}.csv", *coupling_series(sweep, keep=("RGA number",))),
        ]
    numbers = {
        pairing: {
            "outputs": list(coupling.outputs),
            "positions": coupling.positions.tolist(),
            "omega": coupling.omega.tolist(),
            "rga_number": coupling.rga_number.tolist(),
            "lambda_11_abs": coupling.diagonal_gain.tolist(),
        }
        for pairing, coupling in couplings.items()
    }
    return _printed(f"Relative gain array ({caption})", coupling_table(couplings)), numbers, outputs


def _svd(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> Findings:
    points = [
        operating_point_for(system, dataclasses.replace(chosen, position=float(x)))
        for x in positions
    ]

    def scale(pairing: str) -> np.ndarray:
        return characteristic_scale(points[0], PAIRINGS[pairing])

    couplings = _couplings(args, system, chosen, positions, None if args.unscaled else scale)
    scaling = (
        "outputs in SI units (m/s, Pa)"
        if args.unscaled
        else f"outputs scaled by |v| = {scale('primary')[0]:g} m/s and p_s = "
        f"{scale('primary')[1] / BAR:g} bar"
    )
    caption = f"{describe_condition(system, chosen)}; {scaling}"
    entries = [
        (op.position, measured, structural_properties(op, measured))
        for op in points
        for measured in (("v", "p_p", "p_r"), ("v", "p_r"))
    ]
    outputs = [_figure(lambda: svd_figure(list(couplings.values())), "svd", caption)]
    unit = "SI per unit opening" if args.unscaled else "-"
    outputs += [
        _csv(f"svd_{pairing}.csv", *coupling_series(coupling, keep=_SVD, singular_unit=unit))
        for pairing, coupling in couplings.items()
    ]
    structure = structure_table(entries)
    ranks = [f"{name} [-]" if name.endswith("rank") else name for name in structure[0]]
    outputs.append(_csv("structure.csv", ranks, list(zip(*structure[1], strict=True))))
    numbers: dict[str, Any] = {
        pairing: {
            "outputs": list(coupling.outputs),
            "positions": coupling.positions.tolist(),
            "omega": coupling.omega.tolist(),
            "singular_values": coupling.singular_values.tolist(),
            "condition_number": coupling.condition_number.tolist(),
        }
        for pairing, coupling in couplings.items()
    }
    numbers["structure"] = [
        {
            "position": position,
            "measured": list(measured),
            "controllability_rank": s.controllability_rank,
            "controllability_condition": s.controllability_condition,
            "observability_rank": s.observability_rank,
            "observability_condition": s.observability_condition,
            "hankel_singular_values": s.hankel_singular_values.tolist(),
        }
        for position, measured, s in entries
    ]
    text = (
        _printed(f"Singular values ({caption})", svd_table(couplings))
        + "\n\n"
        + _printed("Controllability and observability (states scaled by v, p_s)", structure)
    )
    return text, numbers, outputs


def _steps(
    args: argparse.Namespace,
    system: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
) -> Findings:
    if args.stages < 1:
        raise CommandLineError(f"--stages {args.stages}: need at least 1")
    results = [
        step_comparison(
            operating_point_for(system, dataclasses.replace(chosen, position=float(x))),
            valve=args.valve,
            step=args.step,
            stages=args.stages,
            stage_duration=args.stage_duration,
        )
        for x in positions
    ]
    outputs: list[Writer] = []
    for index, result in enumerate(results, start=1):
        caption = describe_operating_point(result.operating_point)
        outputs += [
            _figure(functools.partial(step_figure, result), f"steps_{index}", caption),
            _csv(f"steps_{index}.csv", *step_series(result)),
        ]
    numbers = {
        "valve": args.valve,
        "step": args.step,
        "positions": [
            {
                "position": result.operating_point.position,
                "stage_ends": result.stage_ends.tolist(),
                "velocity_deviation": result.deviations()[:, 0].tolist(),
                "piston_pressure_deviation": result.deviations()[:, 1].tolist(),
                "rod_pressure_deviation": result.deviations()[:, 2].tolist(),
            }
            for result in results
        ],
    }
    title = (
        f"Step of {args.valve} by {args.step:g} in {args.stages} stage(s): "
        f"|linear - nonlinear| at each stage end ({describe_condition(system, chosen)})"
    )
    return _printed(title, step_table(results, positions=True)), numbers, outputs
