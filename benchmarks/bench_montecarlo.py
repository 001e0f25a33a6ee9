"""Wall time and peak memory of a large LQI Monte Carlo study, as a user runs it.

Run by hand: ``python benchmarks/bench_montecarlo.py [--samples N] [--engine local]``.
Runs ``smismo study montecarlo --controllers lqi --samples N`` (default 10 000 draws of
the default uncertain parameters, thesis-horizontal, 20 s at 1 kHz each) in a fresh
process, twice: the first run may compile or load the kernels, the second shows the
steady state. Reported: each run's wall time, draws per second, and the peak resident
memory of the command's process and of its largest worker process (``getrusage``).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(samples: int, engine: str, folder: Path) -> tuple[float, float]:
    """Wall time [s] and the largest child's peak resident memory [MiB] of one study."""
    command = [
        sys.executable, "-m", "smismo", "study", "montecarlo", "--controllers", "lqi",
        "--samples", str(samples), "--seed", "2026", "--scenario", "thesis-horizontal",
        "--engine", engine, "--out", str(folder), "--quiet",
    ]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(command, check=True)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return seconds, peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000, help="draws (default 10 000)")
    parser.add_argument("--engine", default="local", help="serial, local or dask (local)")
    options = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as folder:
        for attempt in ("first", "second"):
            out = Path(folder) / attempt
            seconds, peak = _run(options.samples, options.engine, out)
            rate = options.samples / seconds
            print(
                f"{attempt} run: {options.samples} draws in {seconds:.1f} s "
                f"({rate:.0f} draws/s), largest process so far {peak:.0f} MiB"
            )
    print("target: 10 000 draws in under 10 s")


if __name__ == "__main__":
    main()
