"""Cost of one step of the exported predictive controller's C, and its size.

Run by hand: ``python benchmarks/bench_export_mpc.py [--rounds K]``. For mpc+aw and
mpc-kf+aw on the thesis' horizontal and vertical scenarios, ideal and on the real axis:

- smismo runs the scenario (its compiled predictive loop, the active-set solver) and
  records what the controller saw at each sample (``measurement``, ``reference``) and
  what it commanded;
- the exported C (``generate_c``, compiled with the in-the-loop flags, ``-O2
  -ffp-contract=off``, beside a harness in a translation unit of its own) replays those
  inputs from the same bumpless start, each ``smismo_controller_step`` timed alone with
  ``clock_gettime(CLOCK_MONOTONIC)``; its commands are checked against smismo's first;
- the peer, in the same run and harness: the exported C of the unconstrained law (lqi+aw
  or lqg-i+aw) on the same inputs.

Each sample's time is its best of K replays. The table gives, per run, the median, p99
and worst step [ns] of the MPC and the peer's median, the samples that solved a
programme (the C's ``steps`` is -1 where the free plan kept the limits), the most solver
steps a sample took and the fallbacks. The cap's bound: the
worst time per solver step over the solves of ten steps or more, times the step cap,
plus the peer's worst step (the sample around the solver), a bound from measured costs
rather than a run that reaches the cap. Sizes: the source compiled alone, ``size -A``.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import platform
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from smismo.control import PredictiveController
from smismo.export import describe
from smismo.export.c_code import HEADER, SOURCE, generate_c
from smismo.export.compiler import FLAGS, LIBRARIES, find_compiler
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.simulation.setup import run_start
from smismo.study.comparison import build_controller
from smismo.study.real_axis import on_a_real_axis

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "smismo_controller.h"

/* Replay n samples from a bumpless start; each step's wall time [ns] and solver steps. */
int replay(const double *y0, const double *r0, const double *hold, const double *y,
           const double *r, int n, double *u, long *ns, int *steps, long *fallbacks)
{
    smismo_controller c;
    struct timespec a, b;
    int k;
    smismo_controller_init(&c, y0, r0, hold);
    for (k = 0; k < n; ++k) {
        clock_gettime(CLOCK_MONOTONIC, &a);
        smismo_controller_step(&c, y + SMISMO_NY * k, r + SMISMO_NR * k, u + SMISMO_NU * k);
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns[k] = (long)(b.tv_sec - a.tv_sec) * 1000000000L + (long)(b.tv_nsec - a.tv_nsec);
#ifdef SMISMO_NV
        steps[k] = c.steps;
#else
        steps[k] = -1;
#endif
    }
#ifdef SMISMO_NV
    *fallbacks = c.fallbacks;
#else
    *fallbacks = 0;
#endif
    return c.fault;
}
"""

SYSTEM = SystemParameters()
PAIRS = (("mpc", "lqi"), ("mpc-kf", "lqg-i"))


class Replayer:
    """An exported controller's C with the harness, compiled into a library."""

    def __init__(self, controller: object, folder: Path) -> None:
        code = generate_c(describe(controller))  # type: ignore[arg-type]
        folder.mkdir(parents=True)
        (folder / HEADER).write_text(code.header)
        (folder / SOURCE).write_text(code.source)
        (folder / "harness.c").write_text(HARNESS)
        command = [*find_compiler(), *FLAGS, SOURCE, "harness.c", "-o", "replay.so", *LIBRARIES]
        subprocess.run(command, cwd=folder, check=True)
        subprocess.run([*find_compiler(), *FLAGS[:3], "-c", SOURCE, "-o", "alone.o"],
                       cwd=folder, check=True)  # fmt: skip
        self.sizes = _sizes(folder / "alone.o")
        self.library = ctypes.CDLL(str(folder / "replay.so"))
        self.library.replay.restype = ctypes.c_int

    def replay(
        self, start: tuple[np.ndarray, np.ndarray, np.ndarray], y: np.ndarray, r: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Commands (n, 2), step times [ns] (n,), solver steps (n,) and fallbacks."""
        n = y.shape[0]
        u = np.zeros((n, 2))
        ns = np.zeros(n, dtype=np.int64)
        steps = np.zeros(n, dtype=np.int32)
        fallbacks = ctypes.c_long(0)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (*start, y, r)]
        pointers = [a.ctypes.data_as(ctypes.c_void_p) for a in arrays]
        fault = self.library.replay(
            *pointers[:5], ctypes.c_int(n), u.ctypes.data_as(ctypes.c_void_p),
            ns.ctypes.data_as(ctypes.c_void_p), steps.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(fallbacks),
        )  # fmt: skip
        if fault:
            raise SystemExit("the exported C went to its safe output")
        return u, ns, steps, int(fallbacks.value)


def _sizes(path: Path) -> dict[str, int]:
    out = subprocess.run(["size", "-A", str(path)], capture_output=True, text=True, check=True)
    sizes: dict[str, int] = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            name = parts[0].split(".")[1]
            sizes[name] = sizes.get(name, 0) + int(parts[1])
    return sizes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="replays per run (best of)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    print(f"{platform.machine()}, {os.cpu_count()} cores, load average {load:.2f}; "
          f"best of {args.rounds} replays per sample; peer: the unconstrained law's C")  # fmt: skip
    print(f"{'run':34} {'median':>8} {'p99':>8} {'worst':>8} {'peer':>6} {'ratio':>6} "
          f"{'solves':>7} {'steps':>6} {'fallbacks':>9}   [ns per step]")  # fmt: skip
    bounds = []
    sizes: dict[str, dict[str, int]] = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, peer_name in PAIRS:
            for scenario_name in ("thesis-horizontal", "thesis-vertical"):
                for real in (False, True):
                    scenario = preset(scenario_name)
                    scenario = on_a_real_axis(scenario) if real else scenario
                    condition = OperatingCondition()
                    mpc = build_controller(name, SYSTEM, condition, scenario, anti_windup=True)
                    peer = build_controller(peer_name, SYSTEM, condition, scenario,
                                            anti_windup=True)  # fmt: skip
                    assert isinstance(mpc, PredictiveController)
                    cap = mpc.step_cap
                    tag = f"{name}-{scenario_name}-{int(real)}"
                    ours = Replayer(mpc, Path(folder) / tag)
                    sizes[mpc.label] = ours.sizes
                    theirs = Replayer(peer, Path(folder) / f"{tag}-peer")
                    own = simulate(SYSTEM, mpc, scenario)
                    start = run_start(SYSTEM, mpc, scenario).start
                    first = (
                        np.array([start.velocity, start.piston_pressure, start.rod_pressure]),
                        np.array([start.velocity, start.rod_pressure]),
                        np.array(start.command()),
                    )
                    y, r = own.measurement, own.reference
                    best = np.full(y.shape[0], np.iinfo(np.int64).max)
                    best_peer = best.copy()
                    for _ in range(args.rounds):
                        u, ns, steps, fallbacks = ours.replay(first, y, r)
                        best = np.minimum(best, ns)
                        best_peer = np.minimum(best_peer, theirs.replay(first, y, r)[1])
                    error = float(np.abs(u - own.command).max())
                    if error > 1e-9:
                        raise SystemExit(f"{tag}: the C's commands differ by {error:.3g}")
                    solving = steps >= 10
                    if solving.any():
                        bounds.append(float((best[solving] / steps[solving]).max()))
                    label = f"{mpc.label}, {scenario.name}"
                    median = float(np.median(best))
                    print(f"{label:34} {median:8.0f} {np.percentile(best, 99):8.0f} "
                          f"{best.max():8.0f} {np.median(best_peer):6.0f} "
                          f"{median / np.median(best_peer):6.1f} {int((steps >= 0).sum()):7d} "
                          f"{int(steps.max()):6d} {fallbacks:9d}")  # fmt: skip
        worst_peer = float(best_peer.max())
        per_step = max(bounds)
        print(f"step cap {cap}: worst {per_step:.0f} ns per solver step (solves of 10 steps "
              f"or more), so a step at the cap takes at most about "
              f"{(per_step * cap + worst_peer) / 1e3:.0f} us")  # fmt: skip
        for label, size in sizes.items():
            print(f"object code of {label} [B]: text {size.get('text', 0)}, rodata "
                  f"{size.get('rodata', 0)}, data {size.get('data', 0)}, "
                  f"bss {size.get('bss', 0)}")  # fmt: skip


if __name__ == "__main__":
    main()
