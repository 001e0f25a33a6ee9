"""``smismo reproduce`` end to end: once compiled, ``--quick``, and on a fresh install.

Run by hand: ``python benchmarks/bench_reproduce.py [--against REV] [--rounds N]
[--fresh N]``. Each run is ``python -m smismo reproduce --quiet`` in a process of its own,
into a temporary folder, with this checkout's ``src`` first on the path. With
``--against REV`` the same runs of commit ``REV`` (checked out into a temporary git
worktree) alternate with this checkout's, round by round, so that both meet the same
load; the peer of each figure is then the other tree in the same run.

- *once compiled*: with numba's cache of each tree filled by its fresh run (or by a
  first, unreported run with ``--fresh 0``);
- *fresh*: an empty numba cache (``NUMBA_CACHE_DIR`` a new folder), as on a new install;
  ``--fresh 0`` leaves these runs out.

Reports per tree and kind the median wall time [s] with its range, and the CPU time of
the run's processes (user + system, every child process included) [s]. The tree that
goes first alternates from round to round.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
KINDS = {"once compiled": (), "--quick": ("--quick",)}


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(source: Path, cache: Path, extra: tuple[str, ...]) -> tuple[float, float]:
    """One ``reproduce``: wall time and CPU time [s]."""
    environment = dict(os.environ, PYTHONPATH=str(source), NUMBA_CACHE_DIR=str(cache))
    with tempfile.TemporaryDirectory(prefix="smismo-bench-") as folder:
        command = [sys.executable, "-m", "smismo", "reproduce", "--quiet",
                   "--out", str(Path(folder) / "report"), *extra]  # fmt: skip
        cpu, start = _children_cpu(), time.perf_counter()
        # run in the empty folder: the current folder comes first on the path
        subprocess.run(command, env=environment, check=True, stdout=subprocess.DEVNULL, cwd=folder)
        return time.perf_counter() - start, _children_cpu() - cpu


@contextlib.contextmanager
def _worktree(revision: str) -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="smismo-peer-") as folder:
        tree = Path(folder) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), revision], cwd=ROOT,
                       check=True, capture_output=True)  # fmt: skip
        try:
            yield tree
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT,
                           check=False, capture_output=True)  # fmt: skip


def _line(label: str, runs: list[tuple[float, float]]) -> str:
    walls = [wall for wall, _ in runs]
    cpu = statistics.median(c for _, c in runs)
    return (f"  {label:<28} {statistics.median(walls):7.1f} s  ({min(walls):.1f}-"
            f"{max(walls):.1f})  cpu {cpu:6.1f} s")  # fmt: skip


def main() -> None:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="REV", help="a commit to compare with")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each kind (3)")
    parser.add_argument("--fresh", type=int, default=1, help="fresh-install runs (1)")
    args = parser.parse_args()
    with contextlib.ExitStack() as stack:
        trees = {"this checkout": ROOT / "src"}
        if args.against:
            trees[args.against] = stack.enter_context(_worktree(args.against)) / "src"
        caches = {
            name: Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="smismo-nb-")))
            for name in trees
        }
        print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
        results: dict[tuple[str, str], list[tuple[float, float]]] = {}

        def in_turn(round_: int) -> list[tuple[str, Path]]:  # who goes first alternates
            order = list(trees.items())
            return order[round_ % len(order) :] + order[: round_ % len(order)]

        for round_ in range(args.fresh):
            for name, source in in_turn(round_):
                fresh = Path(stack.enter_context(tempfile.TemporaryDirectory()))
                results.setdefault((name, "fresh install"), []).append(_run(source, fresh, ()))
                caches[name] = fresh  # filled by a whole study: the next runs' cache
            print(f"fresh round {round_ + 1} done (load {os.getloadavg()[0]:.2f})",
                  file=sys.stderr)  # fmt: skip
        if not args.fresh:
            for name, source in trees.items():  # fill each tree's cache, unreported
                _run(source, caches[name], ())
        for round_ in range(args.rounds):
            for kind, extra in KINDS.items():
                for name, source in in_turn(round_):
                    results.setdefault((name, kind), []).append(_run(source, caches[name], extra))
            print(f"round {round_ + 1} done (load {os.getloadavg()[0]:.2f})", file=sys.stderr)
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
        for kind in ("once compiled", "--quick", "fresh install"):
            print(kind)
            for name in trees:
                if (name, kind) in results:
                    print(_line(name, results[name, kind]))
            pair = [results.get((name, kind), []) for name in trees]
            if len(pair) == 2 and all(pair):
                ours, theirs = (statistics.median(w for w, _ in runs) for runs in pair)
                print(f"  this checkout / {args.against}: {ours / theirs:.2f}")


if __name__ == "__main__":
    main()
