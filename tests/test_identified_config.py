"""A fitted configuration carries its identification, and the report names it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from smismo.cli import main
from smismo.config import (
    Configuration,
    Identification,
    IdentifiedParameter,
    dumps_config,
    load_config,
    loads_config,
)
from smismo.errors import ConfigError
from smismo.report.document import Paragraph, Report, Table
from smismo.thesis.report.introduction import identified

FOUND = Identification(
    data='bench "A" 2026-12.csv',
    parameters=(
        IdentifiedParameter("load.viscous_friction", 55_012.5, 48.2, "N s/m", True),
        IdentifiedParameter("fluid.air_content", 4.7e-7, 5.7e-5, "-", False),
    ),
)


def test_the_identification_reads_back_as_written() -> None:
    config = Configuration(identified=FOUND)
    assert loads_config(dumps_config(config)) == config
    assert "[identified]" not in dumps_config(Configuration())  # absent unless identified


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ('[identified]\ndata = "x"\n', "table of parameters"),
        ('[identified]\ndata = "x"\nsource = 1\n[identified.parameters]\n"a.b" = {value = 1.0, '
         'std = 1.0, unit = "-", determined = true}\n', "unknown key 'source'"),
        ('[identified]\ndata = "x"\n[identified.parameters]\n"a.b" = {value = 1.0}\n',
         "needs exactly"),
        ('[identified]\ndata = "x"\n[identified.parameters]\n"a.b" = {value = "big", '
         'std = 1.0, unit = "-", determined = true}\n', "is not a number"),
    ],
)  # fmt: skip
def test_a_broken_identification_is_refused(section: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        loads_config(section)


def test_the_report_names_the_fitted_parameters_and_their_uncertainty() -> None:
    report = Report()
    identified(report, FOUND)
    paragraph, table = report.blocks
    assert isinstance(paragraph, Paragraph) and isinstance(table, Table)
    assert FOUND.data in paragraph.text and "did not determine fluid.air_content" in paragraph.text
    assert table.rows[0] == ("load.viscous_friction", "55012.5", "48.2", "N s/m", "yes")
    assert table.rows[1][-1] == "no"


def test_reproduce_hands_the_identification_to_the_study(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from smismo.thesis import cli as reproduce

    seen: dict[str, Any] = {}

    def study(*arguments: Any, **options: Any) -> str:
        seen.update(options)
        return "study"

    monkeypatch.setattr(reproduce, "run_thesis_study", study)
    monkeypatch.setattr(reproduce, "write_report", lambda *a, **k: None)
    path = tmp_path / "fitted.toml"
    path.write_text(dumps_config(Configuration(identified=FOUND)))
    assert load_config(path).identified == FOUND
    assert main(["reproduce", "--quick", "--quiet", "--config", str(path),
                 "--out", str(tmp_path / "report")]) == 0  # fmt: skip
    assert seen["identified"] == FOUND
