"""Builds the benchmarks page from what ``benchmarks/record.py`` kept.

A line ``<!-- benchmark: NAME -->`` becomes the summary of ``benchmarks/NAME.py`` (the
first line of its docstring) and what it printed when it was last recorded
(``benchmarks/results/NAME.txt``); ``<!-- benchmark-machine -->`` becomes a table of the
machine, the date and the commit of the recording (``benchmarks/results/machine.json``).
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

BENCHMARKS = Path(__file__).parents[2] / "benchmarks"
_BENCHMARK = re.compile(r"^<!-- benchmark: ([\w-]+) -->[ \t]*$", re.MULTILINE)
_MACHINE = re.compile(r"^<!-- benchmark-machine -->[ \t]*$", re.MULTILINE)


def _summary(name: str) -> str:
    source = BENCHMARKS / f"{name}.py"
    if not source.is_file():
        raise PluginError(f"benchmarks/{name}.py does not exist")
    doc = ast.get_docstring(ast.parse(source.read_text(encoding="utf-8"))) or ""
    return doc.split("\n\n")[0].replace("\n", " ")


def _benchmark(match: re.Match[str]) -> str:
    name = match.group(1)
    recorded = BENCHMARKS / "results" / f"{name}.txt"
    if not recorded.is_file():
        raise PluginError(f"benchmarks/results/{name}.txt is missing: python benchmarks/record.py")
    output = recorded.read_text(encoding="utf-8").rstrip()
    return f"{_summary(name)}\n\n```text\n{output}\n```"


def _machine(_: re.Match[str]) -> str:
    path = BENCHMARKS / "results" / "machine.json"
    if not path.is_file():
        raise PluginError("benchmarks/results/machine.json is missing: python benchmarks/record.py")
    machine = json.loads(path.read_text(encoding="utf-8"))
    packages = ", ".join(f"{k} {v}" for k, v in machine.pop("packages", {}).items())
    rows = [*machine.items(), ("packages", packages)]
    return "\n".join(["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)])


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """The page with each benchmark's recorded output and the machine filled in."""
    return _MACHINE.sub(_machine, _BENCHMARK.sub(_benchmark, markdown))
