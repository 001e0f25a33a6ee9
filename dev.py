#!/usr/bin/env python3
"""Set up and run smismo from a fresh checkout, with nothing but Python 3.11+.

    python3 dev.py run            # the main job: the thesis study, into report/ (smismo reproduce)
    python3 dev.py test           # the checks: ruff, mypy and the whole test suite (what CI runs)
    python3 dev.py test --fast    # the same without the long end-to-end tests, for the edit loop
    python3 dev.py docs           # the documentation site, into site/ (its examples run)
    python3 dev.py test --latest  # the same checks on the newest releases, in .venv-latest/
    python3 dev.py lock           # resolve the newest releases into the lock file again
    python3 dev.py lock --keep    # the same, keeping the locked versions that still fit

``run`` and ``test`` make the virtual environment ``.venv`` and install into it exactly the
versions of ``requirements-dev.lock`` (hash-checked), then smismo itself in editable mode;
they reinstall only when the lock or ``pyproject.toml`` changed. Users who ``pip install
smismo`` get the version ranges of ``pyproject.toml``; the lock is for development and CI.
Other arguments of ``test`` go to pytest.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
LOCK = ROOT / "requirements-dev.lock"
MAIN_JOB = ["smismo", "reproduce"]
TOOLS = ["pip", "setuptools>=77", "uv"]
"""Locked beside the test extras: the installer, the build backend and the locking tool."""
WORKERS = 2
"""pytest-xdist workers: one per core of the 2-core machines smismo is tested on."""


class Environment:
    """A virtual environment of this checkout: ``.venv`` (locked) or ``.venv-latest``."""

    def __init__(self, name: str) -> None:
        self.root = ROOT / name
        self.bin = self.root / ("Scripts" if os.name == "nt" else "bin")
        self.stamp = self.root / ".smismo-installed"

    def tool(self, name: str) -> str:
        return str(self.bin / name)

    def pip_install(self) -> list[str]:
        """The start of a quiet ``pip install`` into this environment."""
        return [
            self.tool("python"),
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ]

    def variables(self) -> dict[str, str]:
        """The environment of its commands: numba's compiled kernels kept in the venv.

        Every process of a run (pytest's workers, the commands and study workers they
        start) reads and writes that one cache, so a kernel compiles once for all of them,
        and a clean checkout beside the venv finds its kernels compiled (numba recompiles
        what a changed source file holds).
        """
        return {"NUMBA_CACHE_DIR": str(self.cache), **os.environ}

    @property
    def cache(self) -> Path:
        return self.root / "numba-cache"

    def drop_stale_cache(self) -> None:
        """Empty numba's cache when a module of smismo was added, moved or removed.

        numba keeps a changed file's kernels apart by its time stamp, but it reads its
        index, whose types name their modules, before that check: a kernel cached with a
        type of a module that has moved stops the import that loads it.
        """
        modules = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "src").rglob("*.py"))
        layout = hashlib.sha256("\n".join(modules).encode()).hexdigest()
        stamp = self.cache / ".smismo-layout"
        if stamp.exists() and stamp.read_text() == layout:
            return
        shutil.rmtree(self.cache, ignore_errors=True)
        self.cache.mkdir(parents=True)
        stamp.write_text(layout)

    def test_variables(self) -> dict[str, str]:
        """:meth:`variables`, and one thread for BLAS and OpenMP in each process.

        The suite runs one pytest worker per core, and the commands and study workers the
        tests start run beside them: threads of their own would only spin against each
        other.
        """
        return {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **self.variables()}


def _run(command: list[str], variables: dict[str, str] | None = None) -> None:
    print("+", " ".join(command), flush=True)
    completed = subprocess.run(command, cwd=ROOT, env=variables, check=False)
    if completed.returncode != 0:
        raise SystemExit(completed.returncode)


def _create(environment: Environment) -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py runs on whatever python3 is
        raise SystemExit(f"smismo needs Python 3.11 or newer; this is {sys.version.split()[0]}")
    if not (environment.bin / "python").exists():
        print(f"creating the virtual environment {environment.root}", flush=True)
        venv.create(environment.root, with_pip=True)


def ensure_environment(environment: Environment) -> None:
    """``.venv`` with the lock's versions, hash-checked, and smismo in editable mode."""
    _create(environment)
    environment.drop_stale_cache()
    if not LOCK.exists():
        raise SystemExit(f"{LOCK.name} is missing: python3 dev.py lock writes it")
    sources = (LOCK.read_bytes(), (ROOT / "pyproject.toml").read_bytes())
    digest = hashlib.sha256(b"\0".join(sources)).hexdigest()
    if environment.stamp.exists() and environment.stamp.read_text() == digest:
        return
    environment.stamp.unlink(missing_ok=True)
    pip = environment.pip_install()
    _run([*pip, "--require-hashes", "--no-deps", "-r", str(LOCK)])
    _run([*pip, "--no-deps", "--no-build-isolation", "-e", str(ROOT)])
    _run([environment.tool("python"), "-m", "pip", "check"])
    environment.stamp.write_text(digest)


def ensure_latest(environment: Environment) -> None:
    """``.venv-latest`` with the newest releases that ``pyproject.toml`` allows, every time."""
    _create(environment)
    environment.drop_stale_cache()
    pip = environment.pip_install()
    _run([*pip, "--upgrade", "pip"])
    _run([*pip, "--upgrade", "--upgrade-strategy", "eager", "-e", f"{ROOT}[test]"])


def lock(extra: list[str]) -> None:
    """Resolve the test extras and the tools into ``requirements-dev.lock`` with hashes.

    One version of each package for every Python smismo supports and every platform
    (``--universal``, fewest versions): the versions the suite is run with here. The
    newest releases, or with ``--keep`` the lock's own versions wherever they still fit
    (for a dependency added to ``pyproject.toml``).
    """
    keep = "--keep" in extra
    extra = [argument for argument in extra if argument != "--keep"]
    environment = Environment(".venv")
    _create(environment)
    uv = environment.tool("uv")
    if not Path(uv).exists():
        _run([*environment.pip_install(), "uv"])
    with tempfile.TemporaryDirectory() as folder:
        tools = Path(folder) / "tools.in"
        tools.write_text("\n".join(TOOLS) + "\n")
        staged = LOCK.with_name(LOCK.name + ".new")
        if keep:  # uv prefers the versions of the file it writes
            shutil.copyfile(LOCK, staged)
        command = [uv, "pip", "compile", "pyproject.toml", str(tools), "--extra", "test"]
        command += ["--universal", "--fork-strategy", "fewest", "--generate-hashes"]
        command += [] if keep else ["--upgrade"]
        command += ["--no-header", "--quiet", "-o", str(staged), *extra]
        _run(command)
    text = staged.read_text().replace(str(tools), "dev.py (TOOLS)")
    staged.write_text(
        "# The development and CI environment: python3 dev.py lock refreshes it.\n" + text
    )
    staged.replace(LOCK)
    print(f"wrote {LOCK.name}; python3 dev.py test installs and checks it", flush=True)


def run(extra: list[str]) -> None:
    environment = Environment(".venv")
    ensure_environment(environment)
    _run([environment.tool(MAIN_JOB[0]), *MAIN_JOB[1:], *extra], environment.variables())


def docs(extra: list[str]) -> None:
    """Build the documentation site into ``site/``, warnings as errors (``dev.py test`` too)."""
    environment = Environment(".venv")
    ensure_environment(environment)
    command = [environment.tool("python"), "-m", "mkdocs", "build", "--strict", *extra]
    _run(command, {"NO_MKDOCS_2_WARNING": "1", **environment.variables()})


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
    """Ruff, mypy and pytest on both cores; ``--fast`` leaves out the ``slow`` tests."""
    latest = "--latest" in extra
    fast = "--fast" in extra
    extra = [word for word in extra if word not in ("--latest", "--fast")]
    environment = Environment(".venv-latest" if latest else ".venv")
    (ensure_latest if latest else ensure_environment)(environment)
    ensure_compiler()
    ensure_browser()
    checked = ["src", "tests", "benchmarks", "examples", "tools", "docs", "dev.py"]
    _run([environment.tool("ruff"), "check", *checked])
    _run([environment.tool("ruff"), "format", "--check", *checked])
    _run([environment.tool("mypy"), "--cache-dir", str(environment.root / "mypy-cache")])
    selection = ["-m", "not slow"] if fast else []
    pytest = [environment.tool("python"), "-m", "pytest", "-q", "-n", str(WORKERS)]
    pytest += ["--maxschedchunk", "1"]  # the longest tests come first: hand them out one by one
    _run([*pytest, *selection, *extra], environment.test_variables())


def main() -> None:
    commands = {"run": run, "test": test, "docs": docs, "lock": lock}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        usage = "{run|test [--fast] [--latest]|docs|lock [--keep]}"
        raise SystemExit(f"usage: python3 {Path(__file__).name} {usage} [...]")
    commands[sys.argv[1]](sys.argv[2:])


if __name__ == "__main__":
    main()
