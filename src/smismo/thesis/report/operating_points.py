"""Section 1 of the report: operating points (thesis chapters 4, 6 and appendix A)."""

from __future__ import annotations

from typing import Any

from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.thesis.numbers import THESIS
from smismo.thesis.study import ThesisStudy
from smismo.trim import OperatingPoint
from smismo.units import BAR, KILONEWTON

__all__ = ["implied_weight_force", "operating_points"]


def _diff(ours: float, thesis: float, digits: int = 2) -> str:
    return f"{ours - thesis:+.{digits}f}"


def implied_weight_force(row: dict[str, Any], op: OperatingPoint) -> float:
    """The weight force [N] the thesis' vertical steady state implies: its force balance.

    ``A_p p_p - A_r p_r - B_v v - F_c sign(v) - F_ext`` with the thesis' printed pressures
    and ``op``'s areas, friction, velocity and load.
    """
    cylinder, load = op.system.cylinder, op.system.load
    friction = load.viscous_friction * op.velocity + load.coulomb_friction * (
        1.0 if op.velocity > 0 else -1.0
    )
    return float(
        cylinder.piston_area * row["p_p"] * BAR
        - cylinder.rod_area * row["p_r"] * BAR
        - friction
        - op.external_force
    )


def operating_points(report: Report, study: ThesisStudy) -> None:
    """Append section 1: every case of the thesis' tables, and Table 4.1."""
    report.add(Heading("1 Operating points (thesis chapters 4, 6 and appendix A)"))
    rows: list[tuple[str, ...]] = []
    worst_pressure, worst_relative, worst_opening, unreachable = 0.0, 0.0, 0.0, 0
    vertical: list[tuple[dict[str, Any], OperatingPoint]] = []
    for row, outcome in study.operating_points:
        conditions = (
            row["case"],
            f"{row['v']:g}",
            f"{row['F_ext']:g}",
            "vertical" if row["vertical"] else "horizontal",
            f"{row['given']} = {row[row['given']]:g}",
        )
        if not outcome.ok:
            unreachable += 1
            rows.append((*conditions, "unreachable", "", "", "", outcome.error or ""))
            continue
        op = outcome.value
        p_p, p_r = op.piston_pressure / BAR, op.rod_pressure / BAR
        cells = [f"{p_p:.2f}", f"{p_r:.2f}", f"{op.piston_opening:.3f}", f"{op.rod_opening:.3f}"]
        if study.is_thesis_system:
            cells = [
                f"{p_p:.2f} ({row['p_p']:g}, {_diff(p_p, row['p_p'])})",
                f"{p_r:.2f} ({row['p_r']:g}, {_diff(p_r, row['p_r'])})",
                f"{op.piston_opening:.3f} ({row['x_vp']:g}, "
                f"{_diff(op.piston_opening, row['x_vp'], 3)})",
                f"{op.rod_opening:.3f} ({row['x_vr']:g}, {_diff(op.rod_opening, row['x_vr'], 3)})",
            ]
            if row["vertical"]:
                vertical.append((row, op))
            else:
                for ours, printed in ((p_p, row["p_p"]), (p_r, row["p_r"])):
                    worst_pressure = max(worst_pressure, abs(ours - printed))
                    worst_relative = max(worst_relative, abs(ours / printed - 1.0))
            worst_opening = max(
                worst_opening,
                abs(op.piston_opening - row["x_vp"]),
                abs(op.rod_opening - row["x_vr"]),
            )
        rows.append((*conditions, *cells, ""))
    note = " (thesis, difference)" if study.is_thesis_system else ""
    report.add(
        Table(
            name="operating_points",
            caption=f"Steady states at the thesis' conditions{note}; mid-stroke",
            header=(
                "case",
                "v [m/s]",
                "F_ext [kN]",
                "mounting",
                "given [bar]",
                "p_p [bar]",
                "p_r [bar]",
                "x_vp [-]",
                "x_vr [-]",
                "remark",
            ),
            rows=tuple(rows),
        )
    )
    if study.is_thesis_system:
        report.add(Paragraph(_agreement(worst_pressure, worst_relative, worst_opening, vertical)))
    elif unreachable:
        report.add(
            Paragraph(
                f"{unreachable} of the thesis' conditions cannot be held by this system; the "
                "remark says which limit is hit and by how much."
            )
        )
    _table_4_1(report, study)
    message = study.unreachable.value
    report.add(
        Paragraph(
            f"At 270 kN the thesis finds 0.05 m/s out of reach; smismo says: `{message}`"
            if message
            else "This system can move at 0.05 m/s against 270 kN (the thesis' system cannot)."
        )
    )


def _agreement(
    pressure: float,
    relative: float,
    opening: float,
    vertical: list[tuple[dict[str, Any], OperatingPoint]],
) -> str:
    text = (
        f"Every horizontal case reproduces the thesis to {pressure:.2f} bar "
        f"({100 * relative:.2f} % of the pressure) and every opening to {opening:.4f}."
    )
    for row, op in vertical:
        gap = op.piston_pressure / BAR - row["p_p"]
        implied = implied_weight_force(row, op)
        weight = op.system.load.mass * op.system.load.gravity
        text += (
            f" The vertical case is {abs(gap):.1f} bar {'low' if gap < 0 else 'high'}: the "
            f"thesis' vertical numbers imply a weight force of {implied / KILONEWTON:.1f} kN, "
            f"where {op.system.load.mass:g} kg x {op.system.load.gravity:g} m/s^2 is "
            f"{weight / KILONEWTON:.1f} kN."
        )
    return text


def _table_4_1(report: Report, study: ThesisStudy) -> None:
    t41 = study.table_4_1
    expected = THESIS["table_4_1"]
    if not t41.ok:
        report.add(Paragraph(f"Thesis Table 4.1 (both valves fully open): {t41.error}"))
        return
    op = t41.value
    ours = (
        f"{op.piston_pressure / BAR:.2f}",
        f"{op.rod_pressure / BAR:.2f}",
        f"{op.piston_flow:.3g}",
        f"{op.rod_flow:.3g}",
        f"{op.velocity:.3f}",
    )
    rows = [("smismo", *ours)]
    if study.is_thesis_system:
        rows.append(
            (
                "thesis",
                f"{expected['p_p']}",
                f"{expected['p_r']}",
                f"{expected['Q_p']:.3g}",
                f"{expected['Q_r']:.3g}",
                f"{expected['v']}",
            )
        )
    report.add(
        Table(
            name="table_4_1",
            caption="Both valves fully open, no friction, no load, horizontal (thesis Table 4.1)",
            header=("", "p_p [bar]", "p_r [bar]", "Q_p [m^3/s]", "Q_r [m^3/s]", "v [m/s]"),
            rows=tuple(rows),
        )
    )
