"""The folder an identification writes: fitted configuration, numbers, figures, summary.

- ``fitted.toml``: the base configuration with the fitted values (usable as ``--config``
  by every command), the fit in comments at its top;
- ``fit.json``: ``{"parameters": {KEY: {"value", "std", "unit", "initial", "determined",
  "reason"}}, "correlation", "fit_percent", "validation_fit_percent", "noise", ...}``, SI;
- ``figures/``: measured against fitted, residuals, the correlation of the estimates
  (PNG and SVG), and the validation record's prediction when there is one;
- ``data/``: the parameters and the fit as CSV, and the measured and fitted time series;
- ``summary.md`` and ``summary.html`` (self-contained): one page.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smismo._atomic import write_text_atomic
from smismo.config import Configuration, Identification, IdentifiedParameter, dumps_config
from smismo.identify.fit import SIGNALS, FitResult
from smismo.identify.records import Record
from smismo.report.document import Block, Figure, Heading, Paragraph, Table, to_html, to_markdown
from smismo.report.identify_figures import correlation_figure, fit_figure, residual_figure
from smismo.report.output import save_figure, write_csv

__all__ = ["Identified", "fit_document", "write_identification"]

_SI = {"x_p": "m", "v": "m/s", "p_p": "Pa", "p_r": "Pa"}


@dataclass(frozen=True, slots=True)
class Identified:
    """What one identification produced, to be written."""

    base: Configuration
    result: FitResult
    record: Record
    data: str
    seconds: float
    validation: Record | None = None
    validation_model: NDArray[np.float64] | None = None
    validation_fit_percent: dict[str, float] | None = None


def _number(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def fit_document(identified: Identified) -> dict[str, Any]:
    """``fit.json`` as plain data (SI units)."""
    result = identified.result
    parameters = {
        item.key: {
            "value": float(value),
            "std": _number(float(std)),
            "unit": item.unit,
            "initial": item.initial,
            "determined": not reason,
            "reason": reason,
        }
        for item, value, std, reason in zip(
            result.parameters, result.values, result.std, result.determined, strict=True
        )
    }
    return {
        "parameters": parameters,
        "correlation": [[_number(float(v)) for v in row] for row in result.correlation],
        "fit_percent": {k: _number(v) for k, v in result.fit_percent.items()},
        "validation_fit_percent": None
        if identified.validation_fit_percent is None
        else {k: _number(v) for k, v in identified.validation_fit_percent.items()},
        "noise": {k: {"rms": v, "unit": _SI[k]} for k, v in result.noise.items()},
        "data": identified.data,
        "samples": identified.record.samples,
        "duration": identified.record.duration,
        "evaluations": result.evaluations,
        "seconds": identified.seconds,
    }


def _fitted_toml(identified: Identified) -> str:
    result = identified.result
    lines = [f"# Fitted by smismo identify to {identified.data} ({identified.record.samples} "
             f"samples, {identified.record.duration:g} s):"]  # fmt: skip
    for item, value, std, reason in zip(
        result.parameters, result.values, result.std, result.determined, strict=True
    ):
        status = f"NOT DETERMINED: {reason}" if reason else "determined"
        lines.append(f"#   {item.key} = {value:.6g} +- {std:.3g} {item.unit} ({status})")
    found = Identification(
        data=identified.data,
        parameters=tuple(
            IdentifiedParameter(item.key, float(value), float(std), item.unit, not reason)
            for item, value, std, reason in zip(
                result.parameters, result.values, result.std, result.determined, strict=True
            )
        ),
    )
    configuration = Configuration(
        system=result.system, operating_point=identified.base.operating_point, identified=found
    )
    return "\n".join(lines) + "\n" + dumps_config(configuration)


def _parameter_rows(result: FitResult) -> list[list[str]]:
    rows = []
    for item, value, std, reason in zip(
        result.parameters, result.values, result.std, result.determined, strict=True
    ):
        relative = f"{100 * std / abs(value):.2g}" if value != 0 and math.isfinite(std) else "-"
        rows.append([item.key, f"{item.initial:.6g}", f"{value:.6g}", f"{std:.3g}", relative,
                     item.unit, "yes" if not reason else f"no: {reason}"])  # fmt: skip
    return rows


def _fit_rows(identified: Identified) -> list[list[str]]:
    result = identified.result
    rows = []
    for name in SIGNALS:
        if name not in result.fit_percent:
            continue
        validation = (identified.validation_fit_percent or {}).get(name, math.nan)
        rows.append([name, f"{result.fit_percent[name]:.2f}",
                     "-" if not math.isfinite(validation) else f"{validation:.2f}",
                     f"{result.noise[name]:.3g}", _SI[name]])  # fmt: skip
    return rows


def write_identification(folder: Path, identified: Identified) -> None:
    """Write everything of the module notes into ``folder`` (which exists and is empty)."""
    result = identified.result
    (folder / "figures").mkdir()
    (folder / "data").mkdir()
    write_text_atomic(folder / "fitted.toml", _fitted_toml(identified))
    write_text_atomic(folder / "fit.json", json.dumps(fit_document(identified), indent=1) + "\n")
    parameter_header = (
        "parameter", "initial", "estimate", "standard error", "standard error [%]", "unit",
        "determined by the data",
    )  # fmt: skip
    fit_header = ("signal", "fit [%]", "validation fit [%]", "residual rms", "unit")
    tables = [
        Table("parameters", "the fitted parameters (SI units)", parameter_header,
              tuple(tuple(r) for r in _parameter_rows(result))),
        Table("fit", "fit per signal, 100 (1 - |y - y_model| / |y - mean y|)", fit_header,
              tuple(tuple(r) for r in _fit_rows(identified))),
    ]  # fmt: skip
    for table in tables:
        columns: list[Any] = list(zip(*table.rows, strict=True))
        write_csv(folder / "data" / f"{table.name}.csv", table.header, columns)
    series_header = ["time [s]"]
    series = [identified.record.time]
    measured = identified.record.measured()
    for index, name in enumerate(SIGNALS):
        series_header += [f"{name} measured [{_SI[name]}]", f"{name} model [{_SI[name]}]"]
        series += [measured[:, index], identified.result.model[:, index]]
    write_csv(folder / "data" / "timeseries.csv", series_header, series)
    figures = {
        "fit": (fit_figure(identified.record, identified.result.model, "measured and fitted model"),
                "each measured signal and the fitted model replayed from the same commands"),
        "residuals": (residual_figure(identified.record, identified.result.model),
                      "measured minus model"),
        "correlation": (correlation_figure(result), "correlation of the estimates"),
    }  # fmt: skip
    if identified.validation is not None and identified.validation_model is not None:
        figures["validation"] = (
            fit_figure(identified.validation, identified.validation_model,
                       "validation record and the fitted model's prediction"),
            "a record the fit did not see, predicted by the fitted model",
        )  # fmt: skip
    for stem, (figure, _) in figures.items():
        save_figure(figure, folder / "figures", stem)
    images = {stem: (folder / "figures" / f"{stem}.png").read_bytes() for stem in figures}
    blocks = _summary(identified, tables, {stem: caption for stem, (_, caption) in figures.items()})
    title = f"Identification of {Path(identified.data).name}"
    write_text_atomic(folder / "summary.md", to_markdown(title, blocks))
    write_text_atomic(folder / "summary.html", to_html(title, blocks, images))


def _summary(identified: Identified, tables: list[Table], captions: dict[str, str]) -> list[Block]:
    result = identified.result
    undetermined = [item.key for item, reason in zip(result.parameters, result.determined,
                                                      strict=True) if reason]  # fmt: skip
    verdict = (
        "Every fitted parameter is determined by the data."
        if not undetermined
        else f"**Not determined by the data: {', '.join(undetermined)}** (see the table; "
        "their values in `fitted.toml` are where the fit left them, not known values)."
    )
    blocks: list[Block] = [
        Paragraph(
            f"Record `{identified.data}`: {identified.record.samples} samples over "
            f"{identified.record.duration:g} s, replayed in shooting segments from the "
            f"logged valve commands; {result.evaluations} replays in "
            f"{identified.seconds:.1f} s. {verdict} `fitted.toml` is usable as `--config` "
            "by every smismo command."
        ),
        Heading("Parameters"),
        tables[0],
        Heading("Fit"),
        tables[1],
    ]
    for stem, caption in captions.items():
        blocks.append(Figure(stem, caption))
    return blocks
