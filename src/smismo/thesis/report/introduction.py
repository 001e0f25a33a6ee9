"""The report's opening (what it is, what produced it, the system) and its closing section."""

from __future__ import annotations

from datetime import UTC, datetime
from importlib.metadata import version

from smismo.config import Identification, IdentifiedParameter
from smismo.report.describe import describe_condition
from smismo.report.document import Heading, Paragraph, Report, Table
from smismo.thesis.outline import THESIS_CONTROLLERS
from smismo.thesis.study import ThesisStudy
from smismo.units import BAR, LITRE_PER_MINUTE

__all__ = ["THESIS_SCENARIOS", "introduction", "listed", "rerunning", "shortened"]


THESIS_SCENARIOS = ("linear", "horizontal", "vertical")
"""The comparisons on the thesis' own scenarios, which ``quick`` shortens."""


def shortened(study: ThesisStudy) -> str:
    """What ``quick`` changed, from the study itself (``""`` for a full study)."""
    if not study.quick:
        return ""
    durations = sorted(
        {study.scenarios[name].duration for name in THESIS_SCENARIOS if name in study.scenarios}
    )
    return (
        "coarser sweeps, the thesis' scenarios cut to "
        + " and ".join(f"{d:g} s" for d in durations)
        + f", {study.ranking_samples} Monte Carlo draws per mounting, the real axis "
        "(section 9) without the predictive controllers"
    )


def listed(items: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def introduction(report: Report, study: ThesisStudy, command: str) -> None:
    """What the report is and what produced it, and the system table."""
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    system = (
        "the thesis' system (the default preset)"
        if study.is_thesis_system
        else "a user-configured system"
    )
    report.add(
        Paragraph(
            "This report reruns the study of the master's thesis *Comparison of Controllers for a "
            "Separate Meter-In Separate Meter-Out System* (Aalborg University, 2020) on "
            f"{system}: operating points, the linear model and its validation, the modes and "
            f"couplings along the stroke, and the {len(THESIS_CONTROLLERS)} controllers on the "
            "linear model and on the nonlinear plant. Each of smismo's numbers stands beside "
            "the thesis' printed one where the thesis has one; where they differ the paragraph "
            "under the table says why."
        )
    )
    report.add(
        Paragraph(
            f"Produced by smismo {version('smismo')} on {stamp} with `{command}`"
            + (f" (quick: {shortened(study)})" if study.quick else "")
            + ". `manifest.json` records the parameters, scenarios and seeds; `data/` holds every "
            "table and time series as CSV and all of them in `smismo_thesis.mat`."
        )
    )
    s = study.system
    report.add(
        Table(
            name="system",
            caption="The system",
            header=("parameter", "value"),
            rows=(
                (
                    "piston / rod diameter, stroke",
                    f"{1e3 * s.cylinder.piston_diameter:g} / {1e3 * s.cylinder.rod_diameter:g} mm, "
                    f"{s.cylinder.stroke:g} m",
                ),
                (
                    "mass, viscous / Coulomb friction",
                    f"{s.load.mass:g} kg, {s.load.viscous_friction:g} N s/m / "
                    f"{s.load.coulomb_friction:g} N",
                ),
                (
                    "supply / tank pressure",
                    f"{s.supply.supply_pressure / BAR:g} / {s.supply.tank_pressure / BAR:g} bar",
                ),
                (
                    "valves (nominal flow at pressure drop)",
                    f"{s.piston_valve.nominal_flow / LITRE_PER_MINUTE:g} l/min at "
                    f"{s.piston_valve.nominal_pressure_drop / BAR:g} bar",
                ),
                (
                    "oil bulk modulus, air content",
                    f"{s.fluid.bulk_modulus / 1e9:g} GPa, {100 * s.fluid.air_content:g} %",
                ),
                ("linearisation point", describe_condition(s, study.condition)),
            ),
        )
    )
    if study.identified is not None:
        identified(report, study.identified)


def _identified_row(item: IdentifiedParameter) -> tuple[str, ...]:
    verdict = "yes" if item.determined else "no"
    return (item.key, f"{item.value:.6g}", f"{item.std:.3g}", item.unit, verdict)


def identified(report: Report, found: Identification) -> None:
    """The parameters fitted to a record, with their uncertainty."""
    unknown = [item.key for item in found.parameters if not item.determined]
    report.add(
        Paragraph(
            f"The system was identified from the record `{found.data}` (`smismo identify`): "
            f"{len(found.parameters)} parameters fitted to it, with their standard errors "
            "below. "
            + (
                f"**The record did not determine {listed(unknown)}**: "
                "their values are where the fit left them, not known values."
                if unknown
                else "The record determined every one of them."
            )
        )
    )
    report.add(
        Table(
            name="identified",
            caption="The fitted parameters (smismo identify)",
            header=("parameter", "estimate", "standard error", "unit", "determined"),
            rows=tuple(_identified_row(item) for item in found.parameters),
        )
    )


def rerunning(report: Report, number: int) -> None:
    """The closing section: how to rerun the study."""
    report.add(Heading(f"{number} Rerunning this study"))
    report.add(
        Paragraph(
            "`smismo reproduce --config config.toml --out DIR` with the `config.toml` of this "
            "folder reruns it; `scenario_*.toml` are the scenarios, for "
            "`smismo compare --scenario FILE`. The same seeds give bit-identical results."
        )
    )
