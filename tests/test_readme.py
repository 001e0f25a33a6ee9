"""The README's examples run as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = (Path(__file__).parents[1] / "README.md").read_text()


def test_python_examples_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)
    assert blocks
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)


_RUN_GROUP = """
import sys
from smismo.cli import main

for command in sys.argv[1:]:
    if main(command.split()[1:]) != 0:
        sys.exit(f"failed: {command}")
"""
"""Runs a group of README commands in order, in one process (they build on each other)."""


_COST = {
    "study": 10.0, "compare": 6.0, "analyse": 2.0, "simulate": 1.0, "export": 1.0,
    "identify": 8.0, "experiment": 2.0,
}  # fmt: skip
"""Rough seconds a command takes, by its subcommand (others: a fraction of a second)."""


def _units(commands: list[str]) -> list[list[str]]:
    """Commands in runs that must keep their order: one that writes a file with those after
    it that read it; every other command alone."""
    units: list[list[str]] = []
    for command in commands:
        written = [w for earlier in (units[-1] if units else []) for w in _written(earlier)]
        if any(word.startswith(w) for w in written for word in command.split()):
            units[-1].append(command)
            continue
        units.append([command])
    return units


_WRITES = {"export": ("--out",), "experiment": ("--out", "--record"), "identify": ("--out",)}
"""Besides ``--write``, the flags that name what a command writes for later ones."""


def _written(command: str) -> list[str]:
    """What a command writes for the next to read: ``--write FILE``, an export's folder..."""
    words = command.split()
    flags = ("--write", *_WRITES.get(words[1], ()))
    return [words[words.index(flag) + 1] for flag in flags if flag in words]


def _cost(unit: list[str]) -> float:
    return sum(_COST.get(command.split()[1], 0.2) for command in unit)


@pytest.mark.slow
def test_command_examples_succeed(tmp_path: Path) -> None:
    """Every command of the README's ``sh`` blocks, two processes at a time (two cores)."""
    (tmp_path / "out").mkdir()
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.DOTALL)
    commands = [
        line.split("  #")[0].strip()
        for block in blocks
        for line in block.splitlines()
        if line.startswith("smismo ")
    ]
    assert commands
    lanes: list[list[str]] = [[], []]
    for unit in sorted(_units(commands), key=_cost, reverse=True):
        min(lanes, key=lambda lane: sum(_cost([c]) for c in lane)).extend(unit)
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", _RUN_GROUP, *lane],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for lane in lanes
    ]
    for process in processes:
        _, err = process.communicate(timeout=600)
        assert process.returncode == 0, err.strip().splitlines()[-1:]
