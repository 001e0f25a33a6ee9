#!/usr/bin/env python3
"""Hashes of smismo's results, to show that a change leaves every number bit-identical.

    python tools/result_hashes.py OUT.txt [--skip-reproduce] [--skip-study] [--rows]

Runs, in this process and through the command line's own ``main``:

- ``smismo simulate --json --out`` for every controller, horizontal and vertical, with
  and without anti-windup where it applies, and on the linear model: the SHA-256 of the
  printed metrics and of the time series CSV (predictive controllers' step-time tables
  are wall-clock measurements and left out);
- ``smismo study montecarlo --controllers all --samples 8 --seed 7``: its ``results.csv``;
- ``smismo reproduce --quick``: every ``data/*.csv`` except the timings.

One line ``<sha256>  <what>`` per result; compare two files with ``diff``. With ``--rows``
the tables (the study's and the report's CSV files) get one line per row instead, named
by the file, the row's number and its first cell: where a change moves some rows on
purpose (one controller's, say), the diff shows that every other row stayed put.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import sys
import tempfile
from pathlib import Path

from smismo.cli import main

CONTROLLERS = (
    "fsf", "fsf-i", "lqr", "lqi", "lqg-i", "hinf", "lqi-gs", "lqg-i-gs", "mpc", "mpc-kf",
)  # fmt: skip
"""Every controller the command line runs by name (listed here on purpose: the hashes
must not depend on the code they check)."""
WITHOUT_INTEGRATORS = ("fsf", "lqr")
TIMINGS = ("timings", "step_time")
"""Data files that hold wall-clock measurements."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _run(argv: list[str]) -> bytes:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = main(argv)
    if status != 0:
        raise SystemExit(f"smismo {' '.join(argv)} failed with status {status}")
    return out.getvalue().encode()


def simulate_hashes(folder: Path) -> list[str]:
    lines = []
    cases: list[tuple[str, list[str]]] = []
    for name in CONTROLLERS:
        for mounting in ("horizontal", "vertical"):
            settings = ["off"] if name in WITHOUT_INTEGRATORS else ["off", "on"]
            for aw in settings:
                flags = ["--vertical"] if mounting == "vertical" else []
                cases.append((f"{name} {mounting} aw={aw}", [*flags, "--anti-windup", aw]))
        cases.append((f"{name} linear", ["--plant", "linear"]))
    for label, flags in cases:
        name = label.split()[0]
        out = folder / label.replace(" ", "_").replace("=", "")
        printed = _run(["simulate", "--controller", name, *flags, "--json", "--quiet",
                        "--out", str(out)])  # fmt: skip
        lines.append(f"{_sha(printed)}  simulate {label}: metrics")
        for series in sorted(out.glob("timeseries_*.csv")):
            lines.append(f"{_sha(series.read_bytes())}  simulate {label}: {series.name}")
        print(label, file=sys.stderr, flush=True)
    return lines


def _table_hashes(path: Path, what: str, rows: bool) -> list[str]:
    """One line for the file, or with ``rows`` one per row (its number and first cell)."""
    data = path.read_bytes()
    if not rows:
        return [f"{_sha(data)}  {what}"]
    lines = data.decode().splitlines()
    return [
        f"{_sha(line.encode())}  {what} row {number}: {line.split(',', 1)[0]}"
        for number, line in enumerate(lines)
    ]


def study_hashes(folder: Path, rows: bool = False) -> list[str]:
    out = folder / "mc"
    _run(["study", "montecarlo", "--controllers", "all", "--samples", "8", "--seed", "7",
          "--out", str(out), "--quiet"])  # fmt: skip
    return _table_hashes(out / "results.csv", "study montecarlo all 8 seed 7", rows)


def reproduce_hashes(folder: Path, rows: bool = False) -> list[str]:
    out = folder / "report"
    _run(["reproduce", "--quick", "--out", str(out)])
    return [
        line
        for path in sorted((out / "data").glob("*.csv"))
        if not any(word in path.name for word in TIMINGS)
        for line in _table_hashes(path, f"reproduce --quick: {path.name}", rows)
    ]


def main_script() -> None:
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    target = Path(sys.argv[1])
    flags = set(sys.argv[2:])
    with tempfile.TemporaryDirectory(prefix="smismo-hashes-") as scratch:
        folder = Path(scratch)
        lines = simulate_hashes(folder)
        rows = "--rows" in flags
        if "--skip-study" not in flags:
            lines += study_hashes(folder, rows)
        if "--skip-reproduce" not in flags:
            lines += reproduce_hashes(folder, rows)
    target.write_text("\n".join(lines) + "\n")
    print(f"{len(lines)} hashes in {target}", file=sys.stderr)


if __name__ == "__main__":
    main_script()
