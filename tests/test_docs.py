"""The documentation site builds with warnings as errors, every page's examples run."""

from __future__ import annotations

import csv
import html
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from shared_run import QUICK_REPORT, made_folder

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
def test_the_site_builds_strictly_with_its_examples_run(
    tmp_path: Path, shared_folder: Path, request: pytest.FixtureRequest
) -> None:
    """mkdocs --strict: a broken link, a docstring griffe cannot read or an example that
    fails or prints what its page does not say stops the build. The thesis page's tables
    are the quick report's data files: the build starts at once and waits for the report
    when it reaches the page, while this worker or another makes it."""
    site = tmp_path / "site"
    report = made_folder(shared_folder, QUICK_REPORT)
    build = subprocess.Popen(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site),
         "--config-file", str(ROOT / "mkdocs.yml")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1", "SMISMO_REPORT": str(report),
             "SMISMO_REPORT_WAIT": "900"},
    )  # fmt: skip
    try:
        quick_report = request.getfixturevalue("quick_report")
        assert quick_report == report
        _, stderr = build.communicate(timeout=900)
    finally:
        build.kill()
    assert build.returncode == 0, stderr[-3000:]
    page = (site / "guide" / "operating-points" / "index.html").read_text()
    assert "smismo: error: operating point unreachable" in page  # the command's own output
    assert "natural_frequency" in page
    api = (site / "api" / "index.html").read_text()
    assert 'id="smismo.find_operating_point"' in api and "__getattr__" not in api
    assert not (site / "hooks").exists()
    tutorial = (site / "tutorial" / "index.html").read_text()  # config to PLC block, run
    assert "smismo_controller.st" in tutorial and "file:" in tutorial
    benchmarks = (site / "benchmarks" / "index.html").read_text()  # the recorded output
    machine = json.loads((ROOT / "benchmarks" / "results" / "machine.json").read_text())
    assert machine["cpu"] in benchmarks and "$ python benchmarks/bench_plant.py" in benchmarks
    thesis = (site / "thesis" / "index.html").read_text()
    marked = re.findall(
        r"<!-- report-table: ([\w-]+) -->", (ROOT / "docs" / "thesis.md").read_text()
    )
    tables = _tables(thesis)
    assert len(marked) == len(tables) >= 9  # the page's tables are the marked ones, in order
    for name, shown in zip(marked, tables, strict=True):
        with (quick_report / "data" / f"{name}.csv").open(newline="") as stream:
            assert shown == list(csv.reader(stream)), name


def _tables(page: str) -> list[list[list[str]]]:
    """The text of each cell of each table of ``page``, in order, unescaped."""
    return [
        [
            [
                html.unescape(re.sub(r"<[^>]+>", "", cell)).strip()
                for cell in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row, re.DOTALL)
            ]
            for row in re.findall(r"<tr>(.*?)</tr>", table, re.DOTALL)
        ]
        for table in re.findall(r"<table>(.*?)</table>", page, re.DOTALL)
    ]
