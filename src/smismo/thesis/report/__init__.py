"""The report of the thesis study: our numbers beside the thesis', figures, data, provenance.

:func:`build_report` turns a :class:`~smismo.thesis.study.ThesisStudy` into the blocks of
the report, one module per section (headings, paragraphs, tables, figures) and the data
behind them; :func:`write_report` writes it into a folder
(:mod:`smismo.thesis.report.writer`). Every number in the report's prose is computed from
the results it describes.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from smismo.report.document import Report
from smismo.thesis.report.beyond import beyond_the_thesis
from smismo.thesis.report.comparisons import comparison
from smismo.thesis.report.coupling import coupling
from smismo.thesis.report.introduction import introduction, rerunning
from smismo.thesis.report.metering_modes import metering_modes
from smismo.thesis.report.operating_points import operating_points
from smismo.thesis.report.poles import modes
from smismo.thesis.report.real_axis import on_a_real_axis
from smismo.thesis.report.validation import validation
from smismo.thesis.report.writer import write_report_files
from smismo.thesis.study import ThesisStudy

__all__ = ["TITLE", "Report", "build_report", "write_report"]

TITLE = "smismo: the SMISMO controller comparison of Aalborg University (2020), reproduced"


def build_report(study: ThesisStudy, command: str = "smismo reproduce") -> Report:
    """The report's blocks, figure builders and time series for ``study``."""
    report = Report()
    introduction(report, study, command)
    operating_points(report, study)
    validation(report, study)
    modes(report, study)
    coupling(report, study)
    comparison(report, study, "linear", 5, "Controllers on the linear model (thesis Table 7.4)")
    comparison(report, study, "horizontal", 6, "Nonlinear plant, horizontal (thesis Table 7.6)")
    comparison(report, study, "vertical", 7, "Nonlinear plant, vertical (thesis Table 7.8)")
    beyond_the_thesis(report, study)
    on_a_real_axis(report, study, 9)
    metering_modes(report, study, 10)
    rerunning(report, 11)
    return report


def write_report(
    study: ThesisStudy,
    folder: str | Path,
    *,
    command: str = "smismo reproduce",
    progress: Callable[[int, int, str], None] | None = None,
) -> Report:
    """Write the report of ``study`` into ``folder`` (which must exist and be empty).

    Every file is written atomically; for the whole folder see
    :func:`smismo._atomic.atomic_folder`.
    """
    report = build_report(study, command)
    write_report_files(report, study, Path(folder), title=TITLE, command=command,
                       progress=progress)  # fmt: skip
    return report
