"""Section 4 of the report: coupling and singular values (thesis 6.2)."""

from __future__ import annotations

from smismo.analysis import CouplingMap
from smismo.analysis.stroke import CHOSEN_FRACTIONS
from smismo.report.analysis_figures import rga_figure, rga_map_figure, svd_figure
from smismo.report.analysis_tables import coupling_series, coupling_table, structure_table
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.thesis.numbers import THESIS
from smismo.thesis.study import ThesisStudy

__all__ = ["coupling", "thesis_statements"]


def thesis_statements() -> dict[tuple[str, int], str]:
    """What thesis 6.2.1 says of each pairing at the chosen positions (0, 1, 2)."""
    quoted = THESIS["coupling"]
    start = quoted["secondary_peak_at_start"]
    end = f"crossing near {quoted['crossing_at_end']} rad/s"
    return {
        ("secondary", 0): f"peak > {start['rga_number_above']} near {start['frequency']} rad/s",
        ("primary", 1): f"peak < {quoted['primary_peak_at_middle_below']}, crossing near "
        f"{quoted['primary_crossing_at_middle']} rad/s",
        ("secondary", 1): f"peak about {quoted['secondary_peak_at_middle']}, decoupled to about "
        f"{quoted['secondary_crossing_at_middle']} rad/s",
        ("primary", 2): end,
        ("secondary", 2): end,
    }


def coupling(report: Report, study: ThesisStudy) -> None:
    """Append section 4."""
    report.add(Heading("4 Coupling and singular values (thesis 6.2)"))
    if not study.couplings.ok:
        report.add(Paragraph(f"Not computed: {study.couplings.error}"))
        return
    couplings: dict[str, CouplingMap] = study.couplings.value
    header, rows = coupling_table(couplings, thesis_statements() if study.is_thesis_system else {})
    first = next(iter(couplings.values()))
    report.add(
        Table(
            name="rga",
            caption=f"RGA number of the valve-to-output plant: at {first.omega[0]:g} rad/s, its "
            "peak, and where |λ11| and |λ12| first cross",
            header=header,
            rows=tuple(rows),
        )
    )
    if study.is_thesis_system:
        report.add(
            Paragraph(
                "The numbers the thesis quotes come out here too (right-hand column), and so do "
                "its observations: the coupling depends on the piston position more than on "
                "anything else, is weakest at the start of the stroke, grows with the load at "
                "low frequency, and is stronger moving inwards and at low speed (checked in "
                "`tests/test_analysis.py`)."
            )
        )
    fractions = ", ".join(f"{100 * f:g}" for f in CHOSEN_FRACTIONS)
    report.figure(
        "rga",
        f"Relative gain array over frequency at {fractions} % of the stroke; "
        "solid: primary [v, p_r], dashed: secondary [v, p_p]",
        lambda: rga_figure(list(couplings.values())),
    )
    if study.coupling_map.ok:
        sweep = study.coupling_map.value
        report.figure(
            "rga_map",
            "RGA number of the primary pairing over position and frequency",
            lambda: rga_map_figure(sweep),
        )
    report.figure(
        "svd",
        "Singular values and condition number, outputs scaled by |v| and p_s "
        "(thesis figure 6.29 is in SI units)",
        lambda: svd_figure(list(couplings.values())),
    )
    for pairing, coupled in couplings.items():
        report.series[f"rga_{pairing}"] = coupling_series(coupled)
    if study.structure.ok:
        header, rows = structure_table(
            [(None, measured, properties) for measured, properties in study.structure.value]
        )
        report.add(
            Table(
                name="structure",
                caption="Controllability and observability at the linearisation point "
                "(states scaled by |v|, p_s)",
                header=header,
                rows=tuple(rows),
            )
        )
