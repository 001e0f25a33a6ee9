"""Run the benchmarks and keep what they print, for the documentation's benchmarks page.

Run by hand: ``python benchmarks/record.py [NAME ...]`` (default: every benchmark of
:data:`RECORDED`, with its arguments). Each benchmark runs in a fresh process; what it
prints goes to ``benchmarks/results/NAME.txt`` (written whole or not at all) with the
command that produced it and the commit and date it was recorded at; a run of every
benchmark also writes ``benchmarks/results/machine.json``, the machine they ran on. The
site's benchmarks page is built from these files; a benchmark left out keeps its last
recorded output.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
RECORDED: dict[str, tuple[str, ...]] = {
    "bench_plant": (),
    "bench_closed_loop": (),
    "bench_batch": ("--runs", "256", "--rounds", "3"),
    "bench_axis": (),
    "bench_analysis": (),
    "bench_export": (),
    "bench_export_mpc": ("--rounds", "7"),
    "bench_mpc": (),
    "bench_predictive": ("--rounds", "3"),
    "bench_reproduce": ("--against", "ddb5898~1", "--rounds", "2", "--fresh", "1"),
    "bench_machine": (),
    "bench_serve": (),
    "bench_soak": (),
}
"""The benchmarks the page shows, with the arguments they are recorded with."""
PACKAGES = ("smismo", "numpy", "scipy", "control", "numba", "osqp", "matplotlib")


def _write(path: Path, text: str) -> None:
    staged = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    staged.write_text(text, encoding="utf-8")
    os.replace(staged, path)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def _package(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def _commit() -> str:
    """The checkout's commit, with ``+changes`` if its files differ from it."""

    def git(*arguments: str) -> str:
        done = subprocess.run(["git", *arguments], cwd=HERE, capture_output=True, text=True,
                              check=False)  # fmt: skip
        return done.stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    return commit + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def machine() -> dict[str, object]:
    """What the benchmarks ran on."""
    return {
        "recorded": datetime.now(UTC).isoformat(timespec="seconds"),
        "commit": _commit(),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "memory [GiB]": _memory_gib(),
        "system": platform.platform(),
        "python": platform.python_version(),
        "packages": {name: _package(name) for name in PACKAGES},
    }


def main(names: list[str]) -> int:
    unknown = [name for name in names if name not in RECORDED]
    if unknown:
        print(f"unknown benchmark {unknown[0]!r}: allowed {', '.join(RECORDED)}", file=sys.stderr)
        return 2
    RESULTS.mkdir(exist_ok=True)
    for name in names or list(RECORDED):
        command = [sys.executable, str(HERE / f"{name}.py"), *RECORDED[name]]
        shown = " ".join(["python", f"benchmarks/{name}.py", *RECORDED[name]])
        print(f"{shown} ...", flush=True)
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            print(done.stderr[-2000:], file=sys.stderr)
            print(f"{name} failed with status {done.returncode}; its results are kept",
                  file=sys.stderr)  # fmt: skip
            return 1
        when = datetime.now(UTC).isoformat(timespec="seconds")
        _write(RESULTS / f"{name}.txt", f"$ {shown}\n# commit {_commit()}, {when}\n{done.stdout}")
        print(f"  {time.perf_counter() - start:.0f} s", flush=True)
    if not names:
        _write(RESULTS / "machine.json", json.dumps(machine(), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
