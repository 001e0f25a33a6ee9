"""Tables of the system analysis (thesis chapter 6), one form for the report and the CLI.

Each function turns analysis results into ``(header, rows)`` of text cells, units in the
header, or into ``(header, columns)`` of numbers for a CSV file. ``smismo analyse`` prints
and writes them; the thesis report puts them in its sections and ``data/``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from smismo.analysis import CouplingMap, PoleZeroMap, StepComparison, StrokeModes
from smismo.analysis.structure import StructuralProperties
from smismo.units import BAR

__all__ = [
    "Rows",
    "Series",
    "coupling_series",
    "coupling_table",
    "modes_series",
    "modes_table",
    "number",
    "pole_zero_series",
    "step_series",
    "step_table",
    "structure_table",
    "svd_table",
]

Rows = tuple[tuple[str, ...], list[tuple[str, ...]]]
"""A table: its header and its rows of text."""
Series = tuple[list[str], list[NDArray[np.float64]]]
"""Columns of numbers and their header."""
MISSING = "n/a"
"""The cell of a number that could not be computed."""


def number(value: float | None, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits, or :data:`MISSING`."""
    return MISSING if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def modes_table(
    results: Sequence[StrokeModes], thesis: Mapping[float, float] | None = None
) -> Rows:
    """The real pole and the complex pair at each position of each result.

    Parameters
    ----------
    results : sequence of StrokeModes
        Modes at chosen positions, one result per velocity (a velocity column when
        there are several).
    thesis : mapping of float to float, optional
        The thesis' natural frequency [rad/s] by position [m], for a column of its own.
    """
    several = len(results) > 1
    header = (
        *(("v [m/s]",) if several else ()),
        "x_p [m]",
        "real pole [rad/s]",
        "complex pair ω_n [rad/s]",
        "complex pair ζ [-]",
        *(("thesis ω_n [rad/s]",) if thesis is not None else ()),
    )
    rows = []
    for result in results:
        frequency, damping = result.complex_pair()
        real = result.real_pole()
        for x, w, z, r in zip(result.positions, frequency, damping, real, strict=True):
            quoted: tuple[str, ...] = ()
            if thesis is not None:
                quoted = (next((f"{v}" for k, v in thesis.items() if abs(k - x) < 2e-3), ""),)
            velocity = (f"{result.condition.velocity:g}",) if several else ()
            rows.append((*velocity, f"{x:.3f}", f"{r:.3g}", f"{w:.4g}", f"{z:.3f}", *quoted))
    return header, rows


def modes_series(results: Sequence[StrokeModes]) -> Series:
    """The real pole and the complex pair along the stroke, columns per velocity."""
    header: list[str] = []
    columns: list[NDArray[np.float64]] = []
    for result in results:
        v = result.condition.velocity
        frequency, damping = result.complex_pair()
        header += [
            f"x_p at {v:g} m/s [m]",
            f"real pole at {v:g} m/s [rad/s]",
            f"complex ω_n at {v:g} m/s [rad/s]",
            f"complex ζ at {v:g} m/s [-]",
        ]
        columns += [result.positions, result.real_pole(), frequency, damping]
    return header, columns


def coupling_table(
    couplings: Mapping[str, CouplingMap], thesis: Mapping[tuple[str, int], str] | None = None
) -> Rows:
    """RGA number at the lowest frequency, its peak and where the relative gains cross.

    Parameters
    ----------
    couplings : mapping of str to CouplingMap
        By pairing name.
    thesis : mapping, optional
        The thesis' statement for ``(pairing, position index)``, for a column of its own.
    """
    first = next(iter(couplings.values()))
    header = (
        "pairing",
        "x_p [m]",
        f"RGA no. at {number(first.omega[0])} rad/s [-]",
        "peak RGA no. [-]",
        "peak at [rad/s]",
        "crossing at [rad/s]",
        *(("thesis (6.2.1)",) if thesis is not None else ()),
    )
    rows = []
    for pairing, coupling in couplings.items():
        for i, x in enumerate(coupling.positions):
            rga = coupling.rga_number[i]
            peak = int(np.argmax(rga))
            quoted = (thesis.get((pairing, i), ""),) if thesis is not None else ()
            rows.append(
                (
                    f"{pairing} [{', '.join(coupling.outputs)}]",
                    f"{x:.3f}",
                    number(rga[0]),
                    number(rga[peak]),
                    number(coupling.omega[peak]),
                    number(coupling.crossing_frequency(i)),
                    *quoted,
                )
            )
    return header, rows


def coupling_series(
    coupling: CouplingMap, *, keep: Sequence[str] | None = None, singular_unit: str = "-"
) -> Series:
    """Relative gains, RGA number, singular values and condition number over x_p and omega.

    Parameters
    ----------
    coupling : CouplingMap
    keep : sequence of str, optional
        The columns to keep besides x_p and omega, by their name without the unit
        (``"RGA number"``, ...); all by default.
    singular_unit : str
        The unit of the singular values (``-`` for scaled outputs).
    """
    n, m = coupling.positions.size, coupling.omega.size
    header = [
        "x_p [m]",
        "omega [rad/s]",
        "|lambda_11| [-]",
        "|lambda_12| [-]",
        "RGA number [-]",
        f"sigma_max [{singular_unit}]",
        f"sigma_min [{singular_unit}]",
        "condition number [-]",
    ]
    columns = [
        np.repeat(coupling.positions, m),
        np.tile(coupling.omega, n),
        coupling.diagonal_gain.ravel(),
        coupling.off_diagonal_gain.ravel(),
        coupling.rga_number.ravel(),
        coupling.singular_values[..., 0].ravel(),
        coupling.singular_values[..., -1].ravel(),
        coupling.condition_number.ravel(),
    ]
    if keep is None:
        return header, columns
    chosen = [0, 1, *(i for i, name in enumerate(header) if name.split(" [")[0] in keep)]
    return [header[i] for i in chosen], [columns[i] for i in chosen]


def svd_table(couplings: Mapping[str, CouplingMap]) -> Rows:
    """Condition number at the lowest frequency, its largest value and where."""
    first = next(iter(couplings.values()))
    header: tuple[str, ...] = (
        "pairing",
        "x_p [m]",
        f"γ at {number(first.omega[0])} rad/s [-]",
        "max γ [-]",
        "at [rad/s]",
    )
    rows: list[tuple[str, ...]] = []
    for pairing, coupling in couplings.items():
        for i, x in enumerate(coupling.positions):
            gamma = coupling.condition_number[i]
            rows.append(
                (
                    f"{pairing} [{', '.join(coupling.outputs)}]",
                    f"{x:.3f}",
                    number(gamma[0], 4),
                    number(gamma.max(), 4),
                    number(coupling.omega[int(np.argmax(gamma))]),
                )
            )
    return header, rows


def structure_table(
    entries: Sequence[tuple[float | None, tuple[str, ...], StructuralProperties]],
) -> Rows:
    """Controllability and observability: rank of the states and conditioning.

    ``entries`` hold ``(position [m] or None, measured outputs, properties)``; a position
    column appears where positions are given.
    """
    positioned = any(position is not None for position, _, _ in entries)
    header = (
        *(("x_p [m]",) if positioned else ()),
        "measured",
        "controllability rank",
        "condition [-]",
        "observability rank",
        "condition [-]",
    )
    rows = []
    for position, measured, s in entries:
        where = (f"{position:.3f}",) if positioned and position is not None else ()
        rows.append(
            (
                *where,
                " ".join(measured),
                f"{s.controllability_rank}/{len(s.states)}",
                number(s.controllability_condition),
                f"{s.observability_rank}/{len(s.states)}",
                number(s.observability_condition),
            )
        )
    return header, rows


def step_table(results: Sequence[StepComparison], *, positions: bool = False) -> Rows:
    """|linear - nonlinear| at the end of each stage of each valve-step comparison."""
    header = (
        *(("x_p [m]",) if positions else ()),
        "step",
        "x_vp [-]",
        "Δv [mm/s]",
        "Δp_p [bar]",
        "Δp_r [bar]",
    )
    rows = []
    for result in results:
        where = (f"{result.operating_point.position:.3f}",) if positions else ()
        deviations = result.deviations()
        for i, (t, (dv, dpp, dpr)) in enumerate(zip(result.stage_ends, deviations, strict=True)):
            command = result.nonlinear.command[np.searchsorted(result.time, t - 1e-9) - 1, 0]
            rows.append(
                (
                    *where,
                    str(i + 1),
                    f"{command:.4f}",
                    f"{1e3 * dv:.3f}",
                    f"{dpp / BAR:.3f}",
                    f"{dpr / BAR:.3f}",
                )
            )
    return header, rows


def step_series(result: StepComparison) -> Series:
    """Commands and both models' states over the valve-step comparison."""
    run, linear = result.nonlinear, result.linear_state
    return (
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


def pole_zero_series(maps: Sequence[PoleZeroMap]) -> tuple[list[str], list[list[object]]]:
    """Poles, invariant zeros and channel zeros at each position, one row each."""
    positions: list[object] = []
    kinds: list[object] = []
    channels: list[object] = []
    real: list[object] = []
    imag: list[object] = []
    for pole_zero in maps:
        entries = [("pole", "", p) for p in pole_zero.poles]
        entries += [("invariant zero", ",".join(pole_zero.outputs), z) for z in pole_zero.zeros]
        for (output, valve), zeros in pole_zero.channel_zeros.items():
            entries += [("channel zero", f"{valve}->{output}", z) for z in zeros]
        for kind, channel, value in entries:
            positions.append(pole_zero.operating_point.position)
            kinds.append(kind)
            channels.append(channel)
            real.append(value.real)
            imag.append(value.imag)
    return (
        ["x_p [m]", "kind", "channel", "real [rad/s]", "imag [rad/s]"],
        [positions, kinds, channels, real, imag],
    )
