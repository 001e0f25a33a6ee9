#!/usr/bin/env python3
"""Set up and run smismo from a fresh checkout, with nothing but Python 3.11+.

    python3 dev.py run     # the main job: the thesis study, into report/ (``smismo reproduce``)
    python3 dev.py test    # the checks: ruff, mypy and the test suite

Each command first makes the virtual environment ``.venv`` and installs smismo into it
(with its test extras), re-installing only when ``pyproject.toml`` changed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
STAMP = VENV / ".smismo-installed"
MAIN_JOB = ["smismo", "reproduce"]


def _run(command: list[str]) -> None:
    print("+", " ".join(command), flush=True)
    completed = subprocess.run(command, cwd=ROOT, check=False)
    if completed.returncode != 0:
        raise SystemExit(completed.returncode)


def ensure_environment() -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py runs on whatever python3 is
        raise SystemExit(f"smismo needs Python 3.11 or newer; this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        print(f"creating the virtual environment {VENV}", flush=True)
        venv.create(VENV, with_pip=True)
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text() == digest:
        return
    python = str(BIN / "python")
    _run([python, "-m", "pip", "install", "--quiet", "--upgrade", "pip"])
    _run([python, "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]"])
    STAMP.write_text(digest)


def run(extra: list[str]) -> None:
    _run([str(BIN / MAIN_JOB[0]), *MAIN_JOB[1:], *extra])


def _apt(*arguments: str) -> bool:
    command = ["apt-get", *arguments]
    print("+", " ".join(command), flush=True)
    environment = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    done = subprocess.run(command, env=environment, stdout=subprocess.DEVNULL, check=False)
    return done.returncode == 0


def ensure_browser() -> None:
    """Chromium for the HTML report test, from the system packages where it is missing.

    Without root or apt-get the test that needs it skips itself and says why.
    """
    if shutil.which("chromium") or shutil.which("chromium-browser"):
        return
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        print("chromium is missing and cannot be installed here; the browser test will skip")
        return
    install = ("install", "-y", "-q", "chromium")
    if not (_apt(*install) or (_apt("update", "-q") and _apt(*install))):
        print("chromium could not be installed; the browser test will skip")


def ensure_compiler() -> None:
    """A C compiler for the tests of the exported C and FMU, from the system packages.

    Without one those tests fail: the export's in-the-loop check needs a compiler.
    """
    if os.environ.get("CC") or any(shutil.which(name) for name in ("cc", "gcc", "clang")):
        return
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        print("no C compiler (cc, gcc, clang) and none can be installed here")
        return
    install = ("install", "-y", "-q", "gcc", "libc6-dev")
    if not (_apt(*install) or (_apt("update", "-q") and _apt(*install))):
        print("gcc could not be installed; the tests of the exported C will fail")


def test(extra: list[str]) -> None:
    ensure_compiler()
    ensure_browser()
    checked = ["src", "tests", "benchmarks", "examples", "tools", "dev.py"]
    _run([str(BIN / "ruff"), "check", *checked])
    _run([str(BIN / "ruff"), "format", "--check", *checked])
    _run([str(BIN / "mypy")])
    _run([str(BIN / "python"), "-m", "pytest", "-q", *extra])


def main() -> None:
    commands = {"run": run, "test": test}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        raise SystemExit(f"usage: python3 {Path(__file__).name} {{run|test}} [arguments...]")
    ensure_environment()
    commands[sys.argv[1]](sys.argv[2:])


if __name__ == "__main__":
    main()
