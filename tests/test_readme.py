"""The README's examples run as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from smismo.cli import main

README = (Path(__file__).parents[1] / "README.md").read_text()


def test_python_examples_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)
    assert blocks
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)


def test_console_example_is_what_the_command_prints(capsys: pytest.CaptureFixture[str]) -> None:
    match = re.search(r"```console\n\$ smismo (.*?)\n(.*?)\n```", README, flags=re.DOTALL)
    assert match is not None
    assert main(match.group(1).split()) == 2
    assert capsys.readouterr().err.strip() == match.group(2).strip()


_RUN_GROUP = """
import sys
from smismo.cli import main

for command in sys.argv[1:]:
    if main(command.split()[1:]) != 0:
        sys.exit(f"failed: {command}")
"""
"""Runs a group of README commands in order, in one process (they build on each other)."""


@pytest.mark.slow
def test_command_examples_succeed(tmp_path: Path) -> None:
    """Every command of the README's ``sh`` blocks, each block's in order, two blocks at a
    time (the machine has two cores)."""
    (tmp_path / "out").mkdir()
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.DOTALL)
    groups = [
        [line.split("  #")[0].strip() for line in block.splitlines() if line.startswith("smismo ")]
        for block in blocks
    ]
    groups = [group for group in groups if group]
    assert sum(map(len, groups)) > 10
    lanes: list[list[str]] = [[], []]
    for group in sorted(groups, key=len, reverse=True):  # balance the two processes
        min(lanes, key=len).extend(group)
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", _RUN_GROUP, *lane],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for lane in lanes
        if lane
    ]
    for process in processes:
        _, err = process.communicate(timeout=600)
        assert process.returncode == 0, err.strip().splitlines()[-1:]
