"""Section 3 of the report: poles along the stroke (thesis 6.1) and the design model's."""

from __future__ import annotations

import numpy as np

from smismo.analysis.stroke import CHOSEN_FRACTIONS
from smismo.report.analysis_figures import modes_figure, pole_zero_figure
from smismo.report.analysis_tables import modes_series, modes_table, number
from smismo.report.describe import describe_condition
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.thesis.numbers import THESIS
from smismo.thesis.study import ThesisStudy

__all__ = ["modes"]


def modes(report: Report, study: ThesisStudy) -> None:
    """Append section 3."""
    report.add(Heading("3 Poles along the stroke (thesis 6.1)"))
    report.add(
        Paragraph(
            "As in the thesis' chapter 6 the analysis uses the constant bulk modulus of the oil "
            "(air content 0); the controllers of chapter 7 are designed on the model with "
            f"{100 * study.system.fluid.air_content:g} % air."
        )
    )
    chosen = study.chosen_modes
    quoted = {float(k): v for k, v in THESIS["poles"]["air_0_complex_pole_frequency"].items()}
    if chosen.ok:
        header, rows = modes_table([chosen.value], quoted if study.is_thesis_system else {})
        fractions = ", ".join(f"{100 * f:g}" for f in CHOSEN_FRACTIONS)
        report.add(
            Table(
                name="modes_chosen_positions",
                caption=f"Poles at {fractions} % of the stroke: "
                + describe_condition(chosen.value.system, study.condition),
                header=header,
                rows=tuple(rows),
            )
        )
    if study.stroke_modes.ok:
        results = study.stroke_modes.value
        velocities = ", ".join(f"{r.condition.velocity:g}" for r in results)
        report.figure(
            "modes",
            f"Natural frequency and damping along the stroke at {velocities} m/s (thesis "
            "figure 6.2); " + describe_condition(results[0].system, results[0].condition),
            lambda: modes_figure(results, [f"v = {r.condition.velocity:g} m/s" for r in results]),
        )
        report.series["modes_along_stroke"] = modes_series(results)
    else:
        report.add(Paragraph(f"Modes not computed: {study.stroke_modes.error}"))
    if study.pole_zero.ok:
        maps = study.pole_zero.value
        report.figure(
            "pole_zero",
            "Poles and channel zeros at "
            + ", ".join(f"{100 * f:g}" for f in CHOSEN_FRACTIONS)
            + " % of the stroke",
            lambda: pole_zero_figure(maps),
        )
    design = study.design_modes
    real_gap = pair_gap = None
    if design.ok:
        expected = THESIS["poles"]["air_1_percent_linearisation_point"]
        poles = design.value.poles
        real = poles[np.abs(poles.imag) < 1e-9]
        pair = poles[poles.imag > 0]
        rows = [
            (
                "smismo",
                number(real[0].real, 4) if real.size else "n/a",
                f"{pair[0].real:.3f} ± {pair[0].imag:.2f}j" if pair.size else "n/a",
            )
        ]
        if study.is_thesis_system:
            rows.append(
                (
                    "thesis",
                    f"{expected['real']}",
                    f"{expected['complex'][0]} ± {expected['complex'][1]}j",
                )
            )
            if real.size and pair.size:
                real_gap = abs(real[0].real / expected["real"] - 1.0)
                pair_gap = abs(abs(pair[0]) / abs(complex(*expected["complex"])) - 1.0)
        report.add(
            Table(
                name="design_model_poles",
                caption="Open-loop poles of the design model at the linearisation point, "
                f"{100 * study.system.fluid.air_content:g} % air (thesis 7.3.2)",
                header=("", "real pole [rad/s]", "complex pair [rad/s]"),
                rows=tuple(rows),
            )
        )
    if study.is_thesis_system and chosen.ok:
        report.add(Paragraph(_modes_text(study, quoted, real_gap, pair_gap)))


def _modes_text(
    study: ThesisStudy,
    quoted: dict[float, float],
    real_gap: float | None,
    pair_gap: float | None,
) -> str:
    """What the chosen positions' modes show, and how close they are to the thesis'."""
    result = study.chosen_modes.value
    frequency, _ = result.complex_pair()
    start, middle, end = frequency[0], frequency[len(frequency) // 2], frequency[-1]
    if start > middle < end:
        shape = (
            "The complex pair follows the thesis' bathtub: fast near the cap end where the "
            f"piston chamber is small ({start:.4g} rad/s), slowest near mid-stroke "
            f"({middle:.4g} rad/s), faster again near the end ({end:.4g} rad/s)"
        )
    else:
        shape = (
            f"The complex pair runs {start:.4g}, {middle:.4g} and {end:.4g} rad/s at the "
            "chosen positions: not the thesis' bathtub"
        )
    matched = []
    for x, value in quoted.items():
        index = int(np.argmin(np.abs(result.positions - x)))
        if abs(result.positions[index] - x) < 2e-3:
            matched.append((x, value, abs(frequency[index] / value - 1.0)))
    text = shape + "."
    if matched:
        text += (
            " The thesis' "
            + " and ".join(f"{value:g}" for _, value, _ in matched)
            + " rad/s at "
            + " and ".join(f"{x:g}" for x, _, _ in matched)
            + f" m are reproduced to {100 * max(gap for *_, gap in matched):.1f} %."
        )
    if real_gap is not None and pair_gap is not None:
        text += (
            f" The design model's poles agree with the thesis' to {100 * real_gap:.1f} % "
            f"(real) and {100 * pair_gap:.1f} % (the pair's magnitude)."
        )
    return text
