"""``smismo analyse modes|steps|rga|svd``: the thesis' system analysis (chapter 6).

Each writes PNG and SVG figures and CSV tables into ``--out DIR`` and prints a short
table (or, with ``--json``, the numbers) on stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smismo.analysis import (
    PAIRINGS,
    CouplingMap,
    coupling_along_stroke,
    modes_along_stroke,
    pole_zero_map,
    step_comparison,
    structural_properties,
)
from smismo.analysis.stroke import checked_positions
from smismo.analysis.structure import characteristic_scale
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.format import table
from smismo.cli.operating import add_operating_point_arguments, condition
from smismo.errors import UnitError
from smismo.params import OperatingCondition, SystemParameters
from smismo.report import prepare_folder, save_figure, write_csv
from smismo.report.analysis_figures import (
    modes_figure,
    pole_zero_figure,
    rga_figure,
    rga_map_figure,
    step_figure,
    svd_figure,
)
from smismo.report.describe import describe_condition, describe_operating_point
from smismo.trim import OperatingPoint, operating_point_for
from smismo.units import BAR, parse_quantity

__all__ = ["add_analyse_command"]

_THESIS_FRACTIONS = (0.1, 0.5, 0.9)
"""Default chosen positions: 10, 50 and 90 % of the stroke (0.185, 0.928, 1.67 m)."""


def add_analyse_command(commands: Any) -> None:
    """Register ``analyse`` and its four analyses on the sub-command parser."""
    parser = commands.add_parser("analyse", aliases=["analyze"], help="system analysis (ch. 6)")
    kinds = parser.add_subparsers(dest="analysis", metavar="ANALYSIS", required=True)
    for name, run, summary in (
        ("modes", _modes, "poles, damping and natural frequency along the stroke"),
        ("steps", _steps, "valve steps, linear against nonlinear model"),
        ("rga", _rga, "relative gain array over frequency and position"),
        ("svd", _svd, "singular values, condition number, controllability"),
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
        _ANALYSIS_OPTIONS[name](group)
        sub.set_defaults(run=_runner(run))


def _stroke_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--count", type=int, default=200, metavar="N", help="positions of the stroke sweep"
    )


def _frequency_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--frequencies",
        default="0.1:1000:500",
        metavar="LOW:HIGH[:N]",
        help="log-spaced frequencies [rad/s] (default 0.1:1000:500)",
    )
    group.add_argument(
        "--pairing",
        choices=[*PAIRINGS, "both"],
        default="both",
        help="outputs: primary [v, p_r], secondary [v, p_p], or both (default)",
    )


def _modes_options(group: argparse._ArgumentGroup) -> None:
    _stroke_options(group)
    group.add_argument(
        "--velocities",
        metavar="LIST",
        help="velocities to compare, comma separated [m/s] (default: the operating point's)",
    )


def _rga_options(group: argparse._ArgumentGroup) -> None:
    _frequency_options(group)
    _stroke_options(group)


def _svd_options(group: argparse._ArgumentGroup) -> None:
    _frequency_options(group)
    group.add_argument(
        "--unscaled",
        action="store_true",
        help="SVD of the plant in SI units, as the thesis (default: outputs scaled by |v| "
        "and p_s, so the condition number does not just reflect m/s against Pa)",
    )


def _steps_options(group: argparse._ArgumentGroup) -> None:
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


_ANALYSIS_OPTIONS: dict[str, Callable[[argparse._ArgumentGroup], None]] = {
    "modes": _modes_options,
    "steps": _steps_options,
    "rga": _rga_options,
    "svd": _svd_options,
}

_Analysis = Callable[
    [argparse.Namespace, SystemParameters, OperatingCondition, np.ndarray, Path],
    tuple[str, dict[str, Any]],
]


def _runner(analysis: _Analysis) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        plant, chosen = condition(args)
        positions = checked_positions(plant, _positions(args.positions, plant))
        if hasattr(args, "frequencies"):
            _frequencies(args.frequencies)  # reject a bad range before writing anything
        folder = prepare_folder(args.out)
        text, numbers = analysis(args, plant, chosen, positions, folder)
        print(json.dumps(numbers, indent=1) if args.json else text)
        return 0

    return run


def _positions(text: str | None, system: SystemParameters) -> np.ndarray:
    stroke = system.cylinder.stroke
    if text is None:
        return np.array(_THESIS_FRACTIONS) * stroke
    values = []
    for token in filter(None, (part.strip() for part in text.split(","))):
        if token.endswith("%"):
            values.append(parse_quantity(token, "fraction") * stroke)
        else:
            values.append(parse_quantity(token, "length"))
    if not values:
        raise CommandLineError("--positions: give at least one position")
    return np.array(values)


def _list(text: str, dimension: str, flag: str) -> list[float]:
    try:
        values = [parse_quantity(part, dimension) for part in text.split(",") if part.strip()]
    except UnitError as error:
        raise CommandLineError(f"{flag}: {error}") from None
    if not values:
        raise CommandLineError(f"{flag}: give at least one value")
    return values


def _frequencies(text: str) -> np.ndarray:
    parts = text.split(":")
    try:
        low, high = parse_quantity(parts[0], "frequency"), parse_quantity(parts[1], "frequency")
        count = int(parts[2]) if len(parts) > 2 else 500
    except (IndexError, ValueError):
        raise CommandLineError(
            f"--frequencies {text!r}: expected LOW:HIGH[:N] in rad/s, e.g. 0.1:1000:500"
        ) from None
    if len(parts) > 3 or not 0.0 < low < high or count < 1:
        raise CommandLineError(
            f"--frequencies {text!r}: empty frequency range; need 0 < LOW < HIGH and N >= 1"
        )
    return np.logspace(np.log10(low), np.log10(high), count)


def _f(value: float) -> str:
    return f"{value:.3g}" if np.isfinite(value) else "none"


def _pairings(choice: str) -> list[str]:
    return list(PAIRINGS) if choice == "both" else [choice]


def _count(args: argparse.Namespace) -> int:
    if args.count < 2:
        raise CommandLineError(f"--count {args.count}: need at least 2 positions")
    return int(args.count)


# --- the four analyses -----------------------------------------------------------------


def _modes(
    args: argparse.Namespace,
    plant: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    folder: Path,
) -> tuple[str, dict[str, Any]]:
    velocities = (
        _list(args.velocities, "velocity", "--velocities") if args.velocities else [chosen.velocity]
    )
    results = [
        modes_along_stroke(plant, dataclasses.replace(chosen, velocity=v), count=_count(args))
        for v in velocities
    ]
    labels = [f"v = {v:g} m/s" for v in velocities]
    save_figure(modes_figure(results, labels), folder, "modes", describe_condition(plant, chosen))
    maps = [
        pole_zero_map(operating_point_for(plant, dataclasses.replace(chosen, position=float(x))))
        for x in positions
    ]
    save_figure(pole_zero_figure(maps), folder, "pole_zero", describe_condition(plant, chosen))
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
                row += [
                    pole.real,
                    pole.imag,
                    result.modes.damping[i, k],
                    result.modes.natural_frequency[i, k],
                ]
            for column, value in zip(columns, row, strict=True):
                column.append(value)
    write_csv(folder / "modes.csv", header, columns)
    _write_pole_zero_csv(folder / "pole_zero.csv", maps)
    rows = []
    for velocity in velocities:
        chosen_modes = modes_along_stroke(
            plant, dataclasses.replace(chosen, velocity=velocity), positions
        )
        frequency, damping = chosen_modes.complex_pair()
        real = chosen_modes.real_pole()
        for i, x in enumerate(chosen_modes.positions):
            rows.append(
                (
                    f"{velocity:g}",
                    f"{x:.3f}",
                    f"{real[i]:.4g}",
                    f"{frequency[i]:.4g}",
                    f"{damping[i]:.3f}",
                )
            )
    text = (
        f"Modes along the stroke ({describe_condition(plant, chosen)})\n"
        + table(
            ("v [m/s]", "x_p [m]", "real pole [rad/s]", "complex ω_n [rad/s]", "complex ζ [-]"),
            rows,
        )
        + f"\nwrote {folder}/modes.(png|svg|csv), pole_zero.(png|svg|csv)"
    )
    numbers = {
        "velocities": velocities,
        "positions": results[0].positions.tolist(),
        "poles": [[[[p.real, p.imag] for p in row] for row in r.modes.poles] for r in results],
        "damping": [r.modes.damping.tolist() for r in results],
        "natural_frequency": [r.modes.natural_frequency.tolist() for r in results],
    }
    return text, numbers


def _write_pole_zero_csv(path: Path, maps: list[Any]) -> None:
    kinds, positions, channels, real, imag = [], [], [], [], []
    for pole_zero in maps:
        entries = [("pole", "", p) for p in pole_zero.poles]
        entries += [("invariant zero", ",".join(pole_zero.outputs), z) for z in pole_zero.zeros]
        for (output, valve), zeros in pole_zero.channel_zeros.items():
            entries += [("channel zero", f"{valve}->{output}", z) for z in zeros]
        for kind, channel, value in entries:
            kinds.append(kind)
            positions.append(pole_zero.operating_point.position)
            channels.append(channel)
            real.append(value.real)
            imag.append(value.imag)
    write_csv(
        path,
        ["x_p [m]", "kind", "channel", "real [rad/s]", "imag [rad/s]"],
        [positions, kinds, channels, real, imag],
    )


def _couplings(
    args: argparse.Namespace,
    plant: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    scale: Callable[[str], np.ndarray | None] | None = None,
) -> list[CouplingMap]:
    omega = _frequencies(args.frequencies)
    return [
        coupling_along_stroke(
            plant,
            chosen,
            positions,
            omega,
            outputs=pairing,
            output_scale=None if scale is None else scale(pairing),
        )
        for pairing in _pairings(args.pairing)
    ]


def _rga(
    args: argparse.Namespace,
    plant: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    folder: Path,
) -> tuple[str, dict[str, Any]]:
    couplings = _couplings(args, plant, chosen, positions)
    caption = describe_condition(plant, chosen)
    save_figure(rga_figure(couplings), folder, "rga", caption)
    rows: list[tuple[str, ...]] = []
    numbers: dict[str, Any] = {}
    stroke_positions = np.linspace(0.0, plant.cylinder.stroke, _count(args))
    for pairing, coupling in zip(_pairings(args.pairing), couplings, strict=True):
        sweep = coupling_along_stroke(
            plant, chosen, stroke_positions, coupling.omega, outputs=pairing
        )
        save_figure(rga_map_figure(sweep), folder, f"rga_map_{pairing}", caption)
        _write_frequency_csv(
            folder / f"rga_{pairing}.csv",
            coupling,
            {
                "|lambda_11| [-]": coupling.diagonal_gain,
                "|lambda_12| [-]": coupling.off_diagonal_gain,
                "RGA number [-]": coupling.rga_number,
            },
        )
        _write_frequency_csv(
            folder / f"rga_map_{pairing}.csv", sweep, {"RGA number [-]": sweep.rga_number}
        )
        for i, x in enumerate(coupling.positions):
            number = coupling.rga_number[i]
            peak = int(np.argmax(number))
            rows.append(
                (
                    f"{pairing} [{', '.join(coupling.outputs)}]",
                    f"{x:.3f}",
                    f"{number[0]:.3g}",
                    f"{number[peak]:.3g}",
                    f"{coupling.omega[peak]:.3g}",
                    _f(coupling.crossing_frequency(i)),
                )
            )
        numbers[pairing] = {
            "outputs": list(coupling.outputs),
            "positions": coupling.positions.tolist(),
            "omega": coupling.omega.tolist(),
            "rga_number": coupling.rga_number.tolist(),
            "lambda_11_abs": coupling.diagonal_gain.tolist(),
        }
    text = (
        f"Relative gain array ({caption})\n"
        + table(
            (
                "pairing",
                "x_p [m]",
                f"RGA no. at {couplings[0].omega[0]:.3g} rad/s",
                "peak RGA no.",
                "at [rad/s]",
                "|λ11| = |λ12| at [rad/s]",
            ),
            rows,
        )
        + f"\nwrote {folder}/rga.(png|svg), rga_map_*.(png|svg|csv), rga_*.csv"
    )
    return text, numbers


def _write_frequency_csv(path: Path, coupling: CouplingMap, values: dict[str, np.ndarray]) -> None:
    n, m = coupling.positions.size, coupling.omega.size
    columns = [np.repeat(coupling.positions, m), np.tile(coupling.omega, n)]
    columns += [np.asarray(v).reshape(-1) for v in values.values()]
    write_csv(path, ["x_p [m]", "omega [rad/s]", *values], columns)


def _svd(
    args: argparse.Namespace,
    plant: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    folder: Path,
) -> tuple[str, dict[str, Any]]:
    points = [
        operating_point_for(plant, dataclasses.replace(chosen, position=float(x)))
        for x in positions
    ]

    def scale(pairing: str) -> np.ndarray:
        return characteristic_scale(points[0], PAIRINGS[pairing])

    couplings = _couplings(args, plant, chosen, positions, None if args.unscaled else scale)
    scaling = (
        "outputs in SI units (m/s, Pa)"
        if args.unscaled
        else f"outputs scaled by |v| = {scale('primary')[0]:g} m/s and p_s = "
        f"{scale('primary')[1] / BAR:g} bar"
    )
    caption = f"{describe_condition(plant, chosen)}; {scaling}"
    save_figure(svd_figure(couplings), folder, "svd", caption)
    rows: list[tuple[str, ...]] = []
    numbers: dict[str, Any] = {}
    unit = "SI per unit opening" if args.unscaled else "-"
    for pairing, coupling in zip(_pairings(args.pairing), couplings, strict=True):
        _write_frequency_csv(
            folder / f"svd_{pairing}.csv",
            coupling,
            {
                f"sigma_max [{unit}]": coupling.singular_values[..., 0],
                f"sigma_min [{unit}]": coupling.singular_values[..., -1],
                "condition number [-]": coupling.condition_number,
            },
        )
        for i, x in enumerate(coupling.positions):
            gamma = coupling.condition_number[i]
            rows.append(
                (
                    f"{pairing} [{', '.join(coupling.outputs)}]",
                    f"{x:.3f}",
                    f"{gamma[0]:.4g}",
                    f"{gamma.max():.4g}",
                    f"{coupling.omega[int(np.argmax(gamma))]:.3g}",
                )
            )
        numbers[pairing] = {
            "outputs": list(coupling.outputs),
            "positions": coupling.positions.tolist(),
            "omega": coupling.omega.tolist(),
            "singular_values": coupling.singular_values.tolist(),
            "condition_number": coupling.condition_number.tolist(),
        }
    structure_rows, structure_numbers = _structure(points)
    write_csv(
        folder / "structure.csv",
        [
            "x_p [m]",
            "measured",
            "controllability rank [-]",
            "controllability condition [-]",
            "observability rank [-]",
            "observability condition [-]",
        ],
        list(zip(*structure_rows, strict=True)),
    )
    numbers["structure"] = structure_numbers
    text = (
        f"Singular values ({caption})\n"
        + table(
            (
                "pairing",
                "x_p [m]",
                f"γ at {couplings[0].omega[0]:.3g} rad/s",
                "max γ",
                "at [rad/s]",
            ),
            rows,
        )
        + "\n\nControllability and observability (states scaled by v, p_s)\n"
        + table(
            ("x_p [m]", "measured", "ctrb rank", "ctrb cond.", "obsv rank", "obsv cond."),
            [tuple(str(c) for c in row) for row in structure_rows],
        )
        + f"\nwrote {folder}/svd.(png|svg), svd_*.csv, structure.csv"
    )
    return text, numbers


def _structure(points: list[OperatingPoint]) -> tuple[list[tuple[Any, ...]], list[dict[str, Any]]]:
    rows, numbers = [], []
    for op in points:
        for measured in (("v", "p_p", "p_r"), ("v", "p_r")):
            result = structural_properties(op, measured)
            rows.append(
                (
                    f"{op.position:.3f}",
                    " ".join(measured),
                    result.controllability_rank,
                    f"{result.controllability_condition:.3g}",
                    result.observability_rank,
                    f"{result.observability_condition:.3g}",
                )
            )
            numbers.append(
                {
                    "position": op.position,
                    "measured": list(measured),
                    "controllability_rank": result.controllability_rank,
                    "controllability_condition": result.controllability_condition,
                    "observability_rank": result.observability_rank,
                    "observability_condition": result.observability_condition,
                    "hankel_singular_values": result.hankel_singular_values.tolist(),
                }
            )
    return rows, numbers


def _steps(
    args: argparse.Namespace,
    plant: SystemParameters,
    chosen: OperatingCondition,
    positions: np.ndarray,
    folder: Path,
) -> tuple[str, dict[str, Any]]:
    if args.stages < 1:
        raise CommandLineError(f"--stages {args.stages}: need at least 1")
    rows, numbers = [], []
    for index, x in enumerate(positions, start=1):
        op = operating_point_for(plant, dataclasses.replace(chosen, position=float(x)))
        result = step_comparison(
            op,
            valve=args.valve,
            step=args.step,
            stages=args.stages,
            stage_duration=args.stage_duration,
        )
        stem = f"steps_{index}"
        save_figure(step_figure(result), folder, stem, describe_operating_point(op))
        run, linear = result.nonlinear, result.linear_state
        write_csv(
            folder / f"{stem}.csv",
            [
                "time [s]",
                "x_vp [-]",
                "x_vr [-]",
                "v nonlinear [m/s]",
                "v linear [m/s]",
                "p_p nonlinear [Pa]",
                "p_p linear [Pa]",
                "p_r nonlinear [Pa]",
                "p_r linear [Pa]",
            ],
            [
                run.time,
                run.command[:, 0],
                run.command[:, 1],
                run.velocity,
                linear[:, 1],
                run.piston_pressure,
                linear[:, 2],
                run.rod_pressure,
                linear[:, 3],
            ],
        )
        deviations = result.deviations()
        for stage, (dv, dpp, dpr) in enumerate(deviations, start=1):
            rows.append(
                (
                    f"{op.position:.3f}",
                    str(stage),
                    f"{1e3 * dv:.4f}",
                    f"{dpp / BAR:.3f}",
                    f"{dpr / BAR:.3f}",
                )
            )
        numbers.append(
            {
                "position": op.position,
                "stage_ends": result.stage_ends.tolist(),
                "velocity_deviation": deviations[:, 0].tolist(),
                "piston_pressure_deviation": deviations[:, 1].tolist(),
                "rod_pressure_deviation": deviations[:, 2].tolist(),
            }
        )
    text = (
        f"Step of {args.valve} by {args.step:g} in {args.stages} stage(s): "
        f"|linear - nonlinear| at each stage end ({describe_condition(plant, chosen)})\n"
        + table(("x_p [m]", "stage", "Δv [mm/s]", "Δp_p [bar]", "Δp_r [bar]"), rows)
        + f"\nwrote {folder}/steps_*.(png|svg|csv)"
    )
    return text, {"valve": args.valve, "step": args.step, "positions": numbers}
