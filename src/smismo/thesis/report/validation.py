"""Section 2 of the report: the linear model against the nonlinear one (thesis 5.3)."""

from __future__ import annotations

from smismo.report.analysis_figures import step_figure
from smismo.report.analysis_tables import step_table
from smismo.report.describe import describe_operating_point
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.thesis.numbers import THESIS
from smismo.thesis.study import ThesisStudy
from smismo.units import BAR, KILONEWTON

__all__ = ["validation"]


def validation(report: Report, study: ThesisStudy) -> None:
    """Append section 2: valve steps, linear against nonlinear model."""
    report.add(Heading("2 Linear against nonlinear model (thesis 5.3)"))
    outcome = study.validation
    if not outcome.ok:
        report.add(Paragraph(f"Not computed: {outcome.error}"))
        return
    result = outcome.value
    op = result.operating_point
    deviations = result.deviations()
    header, rows = step_table([result])
    report.add(
        Table(
            name="linear_validation",
            caption=f"|linear - nonlinear| at the end of each step of {result.valve} "
            f"(x_vr = {op.rod_opening:g}, {op.external_force / KILONEWTON:g} kN, "
            f"x_p = {op.position:.3g} m)",
            header=header,
            rows=tuple(rows),
        )
    )
    commands = result.nonlinear.command[:, 0 if result.valve == "x_vp" else 1]
    start, end = float(commands[0]), float(commands[-1])
    thesis = THESIS["linear_validation"]["final_pressure_deviation_bar"]
    stages = len(result.stage_ends)
    report.add(
        Paragraph(
            f"The {'piston' if result.valve == 'x_vp' else 'rod'}-side valve is stepped from "
            f"{start:g} to {end:g} in {stages} equal steps. As the thesis describes, both "
            "models start together and part as the openings move away from the "
            "linearisation point: after the last step the pressures differ by "
            f"{deviations[-1, 1] / BAR:.2f} and {deviations[-1, 2] / BAR:.2f} bar "
            f"(thesis: about {thesis['p_p']} bar on both) and the velocity by "
            f"{1e3 * deviations[-1, 0]:.3f} mm/s."
        )
    )
    report.figure(
        "validation_steps",
        "Valve steps from the fixed-opening steady state: linear (dashed) against nonlinear "
        "model. " + describe_operating_point(op),
        lambda: step_figure(result),
    )
    series = result.nonlinear
    report.series["series_linear_validation"] = (
        [
            "time [s]",
            "x_vp [-]",
            "v nonlinear [m/s]",
            "v linear [m/s]",
            "p_p nonlinear [Pa]",
            "p_p linear [Pa]",
            "p_r nonlinear [Pa]",
            "p_r linear [Pa]",
        ],
        [
            series.time,
            series.command[:, 0],
            series.velocity,
            result.linear_state[:, 1],
            series.piston_pressure,
            result.linear_state[:, 2],
            series.rod_pressure,
            result.linear_state[:, 3],
        ],
    )
