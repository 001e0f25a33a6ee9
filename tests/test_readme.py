"""The README's examples run as written."""

from __future__ import annotations

import re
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


@pytest.mark.slow
def test_command_examples_succeed(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.DOTALL)
    commands = [
        line.split("  #")[0].split()
        for block in blocks
        for line in block.splitlines()
        if line.startswith("smismo ")
    ]
    assert len(commands) > 10
    for command in commands:
        assert main(command[1:]) == 0, " ".join(command)
    capsys.readouterr()
