"""Puts tables of ``smismo reproduce``'s own data files into the pages, in the build.

A line ``<!-- report-table: NAME -->`` becomes the table of the report's ``data/NAME.csv``,
and ``<!-- report-run -->`` a sentence naming the run the tables come from: no number on
a page is typed by hand. The report is, in this order, the folder ``$SMISMO_REPORT``
names, the main job's ``report/`` of this checkout (``python3 dev.py run``), or a
``smismo reproduce --quick`` run here, into a temporary folder, when the build starts.
With ``$SMISMO_REPORT_WAIT`` seconds, a named report that is not there yet is waited for
until a page needs it (the test suite builds the site while its quick report is made).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import re
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

ROOT = Path(__file__).parents[2]
_TABLE = re.compile(r"^<!-- report-table: ([\w-]+) -->[ \t]*$", re.MULTILINE)
_RUN = re.compile(r"^<!-- report-run -->[ \t]*$", re.MULTILINE)
_REPORT: Path | None = None
_MADE: Path | None = None


def _complete(folder: Path) -> bool:
    return (folder / "manifest.json").is_file() and (folder / "data").is_dir()


def on_config(config: Any) -> Any:
    """Find the report, or make a quick one."""
    global _REPORT, _MADE
    named = os.environ.get("SMISMO_REPORT")
    if named:
        _REPORT = Path(named)
        if float(os.environ.get("SMISMO_REPORT_WAIT", "0")) <= 0:
            _report()
    elif _complete(ROOT / "report"):
        _REPORT = ROOT / "report"
    else:
        from smismo.cli import main

        _MADE = Path(tempfile.mkdtemp(prefix="smismo-docs-report-"))
        _REPORT = _MADE / "report"
        with contextlib.redirect_stdout(io.StringIO()):
            if main(["reproduce", "--quick", "--quiet", "--out", str(_REPORT)]) != 0:
                raise PluginError("smismo reproduce --quick failed")
    return config


def _report() -> Path:
    """The report, waited for as ``$SMISMO_REPORT_WAIT`` allows (it appears in one move)."""
    assert _REPORT is not None
    deadline = time.monotonic() + float(os.environ.get("SMISMO_REPORT_WAIT", "0"))
    while not _complete(_REPORT):
        if time.monotonic() >= deadline:
            raise PluginError(f"{_REPORT} is not a folder smismo reproduce wrote")
        time.sleep(0.2)
    return _REPORT


def on_post_build(config: Any) -> None:
    """Remove a report made for this build."""
    if _MADE is not None:
        shutil.rmtree(_MADE, ignore_errors=True)


_MARKDOWN = "\\`*_[]>|"
"""Characters Markdown would read as markup in a table cell (``<`` goes as ``&lt;``)."""


def _cell(text: str) -> str:
    """``text`` as a table cell shows it, each character of :data:`_MARKDOWN` escaped."""
    text = text.replace("&", "&amp;").replace("<", "&lt;")
    for character in _MARKDOWN:
        text = text.replace(character, "\\" + character)
    return text.replace("\n", " ") or " "


def markdown_table(path: Path) -> str:
    """The CSV file ``path`` (header row first) as a Markdown table."""
    with path.open(newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], rows[1:]
    lines = ["| " + " | ".join(_cell(c) for c in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


def _run_sentence(report: Path) -> str:
    manifest = json.loads((report / "manifest.json").read_text(encoding="utf-8"))
    kind = (
        "`smismo reproduce --quick` (coarser sweeps, 10 s scenarios, one or two Monte Carlo draws)"
        if manifest.get("quick")
        else "`smismo reproduce`"
    )
    packages = manifest.get("packages", {})
    return (
        f"The tables below are the data files of {kind}: smismo {packages.get('smismo', '?')}, "
        f"Python {manifest.get('python', '?')}, produced {manifest.get('produced', '?')}."
    )


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """The page with each marked table filled in from the report's data."""
    if _REPORT is None or not (_TABLE.search(markdown) or _RUN.search(markdown)):
        return markdown
    report = _report()

    def table(match: re.Match[str]) -> str:
        path = report / "data" / f"{match.group(1)}.csv"
        if not path.is_file():
            raise PluginError(f"{page.file.src_uri}: the report has no data/{path.name}")
        return markdown_table(path)

    return _RUN.sub(lambda _: _run_sentence(report), _TABLE.sub(table, markdown))
