"""Cost of one step of the exported C controller against the simulator's, and its size.

Run by hand: ``python benchmarks/bench_export.py [--steps N] [--rounds K] [--repeat R]``.
For each of ``lqi``, ``lqg-i`` and ``lqi-gs`` (thesis' horizontal scenario, anti-windup
where the catalogue gives it), in one process:

- C: ``generate_c(describe(controller), "double")``, compiled with the in-the-loop
  library's compiler and flags (``smismo.export.compiler``: ``-std=c99 -O2
  -ffp-contract=off``) together with a small harness (below, a separate translation unit,
  so every step is a real call as from a caller's own code). The harness initialises the
  controller once per repeat (bumpless, at the operating point), then times N calls of
  ``smismo_controller_step`` with ``clock_gettime(CLOCK_MONOTONIC)``.
- numba: the per-sample controller code of ``smismo.simulation.kernel.run_closed_loop``
  (``controller_input``, ``schedule_law`` when scheduled, ``controller_sample`` on one
  lane, its state on the stack), called N times from a compiled loop here, so that no
  Python call is counted; timed around the one call.

Both run the same inputs from the same start: the operating point with a small
perturbation of every measurement that alternates sign each step (so that no compiler can
hoist the step out of the loop), the commands summed into a sink. Their final controller
states are compared before the times are printed. Each time is the best, in ns per step,
of K rounds of R runs of N steps (each after a warm-up run; compilation excluded), C's and
numba's rounds in turn, so that a slow spell of the machine does not favour one of them.

The C step does a little more than the numba one: it checks every input against its
plausible range first (the safe-output guard of the exported code).

Code size: the generated source compiled alone (``-c``, same flags), sections as
``size`` (binutils, Berkeley format) reports them: ``text`` includes the read-only
constants (the matrices of the law, ``.rodata``), which ``size -A`` splits out.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple, cast

import numba
import numpy as np
from numpy.typing import NDArray

from smismo._jit import carray, stack_buffer
from smismo.control import catalogue
from smismo.control.controller import COMMAND_LIMIT, ControllerArrays
from smismo.control.realisation import Realisation
from smismo.export import describe
from smismo.export.c_code import HEADER, SOURCE, CCode, generate_c
from smismo.export.compiler import FLAGS, find_compiler
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation.kernel import MAX_ORDER
from smismo.simulation.loop import controller_input, controller_sample, lane_law, schedule_law
from smismo.study.comparison import build_controller

CONTROLLERS = ("lqi", "lqg-i", "lqi-gs")
SCENARIO = "thesis-horizontal"
BUILD_FLAGS = tuple(flag for flag in FLAGS if flag not in ("-fPIC", "-shared"))
"""The in-the-loop library's flags, for an executable and an object file."""
PERTURBATION = np.array([1e-4, 1e3, 1e3, 1e-4])
"""Alternating step-to-step perturbation of v [m/s], p_p [Pa], p_r [Pa], x_p [m]."""

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "smismo_controller.h"

/* usage: harness STEPS REPEAT y[NY] dy[NY] r[NR] u[NU] */
static volatile double sink;

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    double base[SMISMO_NY], delta[SMISMO_NY], y[SMISMO_NY], r[SMISMO_NR];
    double hold[SMISMO_NU], u[SMISMO_NU], best = 1e300, total = 0.0;
    smismo_controller c;
    long steps, k;
    int repeat, i, a = 3, n;
    if (argc != 3 + 2 * SMISMO_NY + SMISMO_NR + SMISMO_NU) return 2;
    steps = atol(argv[1]);
    repeat = atoi(argv[2]);
    for (i = 0; i < SMISMO_NY; ++i) base[i] = strtod(argv[a++], NULL);
    for (i = 0; i < SMISMO_NY; ++i) delta[i] = strtod(argv[a++], NULL);
    for (i = 0; i < SMISMO_NR; ++i) r[i] = strtod(argv[a++], NULL);
    for (i = 0; i < SMISMO_NU; ++i) hold[i] = strtod(argv[a++], NULL);
    smismo_controller_init(&c, base, r, hold);
    printf("start");
    for (i = 0; i < SMISMO_NZ; ++i) printf(" %.17g", c.z[i]);
    printf("\n");
    for (n = 0; n <= repeat; ++n) { /* n = 0: the warm-up */
        double start, elapsed;
        smismo_controller_init(&c, base, r, hold);
        total = 0.0;
        start = seconds();
        for (k = 0; k < steps; ++k) {
            double s = (k & 1) ? 1.0 : -1.0;
            for (i = 0; i < SMISMO_NY; ++i) y[i] = base[i] + s * delta[i];
            smismo_controller_step(&c, y, r, u);
            total += u[0] + u[1];
        }
        elapsed = seconds() - start;
        sink = total;
        if (n > 0 && elapsed < best) best = elapsed;
    }
    printf("end %d %.17g", c.fault, total);
    for (i = 0; i < SMISMO_NZ; ++i) printf(" %.17g", c.z[i]);
    printf("\nns_per_step %.6g\n", 1e9 * best / (double)steps);
    return 0;
}
"""


class Row(NamedTuple):
    name: str
    order: int
    c_ns: float
    numba_ns: float
    text: int
    data: int
    bss: int
    rodata: int
    lines: int
    state_gap: float


class _CRun(NamedTuple):
    start: NDArray[np.float64]
    end: NDArray[np.float64]
    total: float
    fault: int
    ns: float


def _steps(
    controller: ControllerArrays,
    start: NDArray[np.float64],
    steps: int,
    base: NDArray[np.float64],
    delta: NDArray[np.float64],
    r: NDArray[np.float64],
    limit: float,
    end: NDArray[np.float64],
) -> float:
    """``steps`` controller samples of the kernel's loop (one lane); the sum of the commands."""
    order = start.shape[0]
    scheduled = controller.schedule.shape[0] > 1
    law = lane_law(order, 1)
    position = np.zeros(1)
    position[0] = base[3]
    schedule_law(controller, position, law)
    z = carray(stack_buffer(MAX_ORDER), (order, 1))
    z_next = carray(stack_buffer(MAX_ORDER), (order, 1))
    for i in range(order):
        z[i, 0] = start[i]
    w = carray(stack_buffer(5), (5, 1))
    lane_u = carray(stack_buffer(2), (2, 1))
    lane_raw = carray(stack_buffer(2), (2, 1))
    total = 0.0
    for k in range(steps):
        s = 1.0 if k & 1 else -1.0
        controller_input(
            controller, base[0] + s * delta[0], base[1] + s * delta[1], base[2] + s * delta[2],
            r[0], r[1], w, 0,
        )  # fmt: skip
        if scheduled:
            position[0] = base[3] + s * delta[3]
            schedule_law(controller, position, law)
        controller_sample(law, controller.command_offset, limit, z, w, lane_u, lane_raw, z_next, 1)
        total += lane_u[0, 0] + lane_u[1, 0]
    for i in range(order):
        end[i] = z[i, 0]
    return total


# Not cached on disk (it would write beside this script); same error model as smismo's.
_compiled_steps = cast(Callable[..., float], numba.njit(nogil=True, error_model="numpy")(_steps))


def _run(command: list[str], cwd: Path) -> str:
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout


def _numbers(values: NDArray[np.float64]) -> list[str]:
    return [repr(float(value)) for value in values]


def _c_harness(compiler: list[str], code: CCode, folder: Path) -> Path:
    (folder / HEADER).write_text(code.header, encoding="utf-8")
    (folder / SOURCE).write_text(code.source, encoding="utf-8")
    (folder / "harness.c").write_text(HARNESS, encoding="utf-8")
    _run([*compiler, *BUILD_FLAGS, "harness.c", SOURCE, "-o", "harness"], folder)
    return folder / "harness"


def _c_run(harness: Path, inputs: list[str], steps: int, repeat: int) -> _CRun:
    output = _run([str(harness), str(steps), str(repeat), *inputs], harness.parent)
    lines = {line.split()[0]: line.split()[1:] for line in output.splitlines()}
    end = lines["end"]
    return _CRun(
        start=np.array([float(value) for value in lines["start"]]),
        end=np.array([float(value) for value in end[2:]]),
        total=float(end[1]),
        fault=int(end[0]),
        ns=float(lines["ns_per_step"][0]),
    )


def _sizes(compiler: list[str], folder: Path) -> tuple[int, int, int, int]:
    """``text, data, bss`` (Berkeley) and ``.rodata`` of the generated source alone [bytes]."""
    _run([*compiler, *BUILD_FLAGS, "-c", SOURCE, "-o", "controller.o"], folder)
    berkeley = _run(["size", "controller.o"], folder).splitlines()[1].split()
    sections = _run(["size", "-A", "controller.o"], folder).splitlines()
    rodata = sum(int(line.split()[1]) for line in sections if line.startswith(".rodata"))
    return int(berkeley[0]), int(berkeley[1]), int(berkeley[2]), rodata


def _numba_ns(
    arrays: ControllerArrays,
    start: NDArray[np.float64],
    inputs: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    steps: int,
    repeat: int,
    end: NDArray[np.float64],
) -> tuple[float, float]:
    """Best ns per step of ``repeat`` runs of ``steps`` (after a warm-up), and the sink."""
    base, delta, r = inputs
    total = _compiled_steps(arrays, start, steps, base, delta, r, COMMAND_LIMIT, end)  # warm-up
    best = math.inf
    for _ in range(repeat):
        begin = time.perf_counter()
        total = _compiled_steps(arrays, start, steps, base, delta, r, COMMAND_LIMIT, end)
        best = min(best, time.perf_counter() - begin)
    return 1e9 * best / steps, total


def _measure(name: str, compiler: list[str], steps: int, rounds: int, repeat: int) -> Row:
    realisation = build_controller(
        name, SystemParameters(), OperatingCondition(), preset(SCENARIO),
        anti_windup=catalogue.entry(name).winds_up,
    )  # fmt: skip
    if not isinstance(realisation, Realisation):
        raise SystemExit(f"{name} is not a linear realisation")
    arrays = realisation.arrays()
    scheduled = arrays.schedule.shape[0] > 1
    grid = arrays.schedule
    middle = grid.shape[0] // 2
    # between two grid points, so that the scheduled law is interpolated
    position = 0.5 * (grid[middle - 1] + grid[middle]) if scheduled else 0.0
    base = np.array([*arrays.measurement_offset, position])
    delta = PERTURBATION.copy()
    r = np.array(arrays.reference_offset, dtype=float)
    ny = 4 if scheduled else 3
    inputs = [
        *_numbers(base[:ny]), *_numbers(delta[:ny]), *_numbers(r),
        *_numbers(np.asarray(arrays.command_offset)),
    ]  # fmt: skip
    code = generate_c(describe(realisation), "double")
    end = np.empty(realisation.order)
    c_ns = numba_ns = math.inf
    with tempfile.TemporaryDirectory(prefix="bench_export-") as folder:
        harness = _c_harness(compiler, code, Path(folder))
        text, data, bss, rodata = _sizes(compiler, Path(folder))
        for _ in range(rounds):  # C and numba in turn: a slow spell of the machine hits both
            c = _c_run(harness, inputs, steps, repeat)
            if c.fault:
                raise SystemExit(f"{name}: the C controller raised its fault flag")
            numba, total = _numba_ns(arrays, c.start, (base, delta, r), steps, repeat, end)
            c_ns, numba_ns = min(c_ns, c.ns), min(numba_ns, numba)
    gap = float(np.max(np.abs(end - c.end)))
    scale = float(np.max(np.abs(c.end))) or 1.0
    if not gap <= 1e-9 * scale or not math.isclose(total, c.total, rel_tol=1e-9):
        raise SystemExit(f"{name}: C and numba disagree (states by {gap:.3g})")
    return Row(
        name, realisation.order, c_ns, numba_ns, text, data, bss, rodata,
        len(code.source.splitlines()), gap,
    )  # fmt: skip


def _compiler_version(compiler: list[str]) -> str:
    output = subprocess.run(
        [*compiler, "--version"], capture_output=True, text=True, check=False
    ).stdout
    return output.splitlines()[0] if output else "unknown"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--steps", type=int, default=1_000_000, help="steps per repeat")
    parser.add_argument("--rounds", type=int, default=7, help="rounds of C, then numba")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of each per round")
    options = parser.parse_args()
    compiler = find_compiler()
    rows = [
        _measure(name, compiler, options.steps, options.rounds, options.repeat)
        for name in CONTROLLERS
    ]
    print(
        f"{options.steps} steps, best of {options.rounds} x {options.repeat}; numba = the "
        f"kernel's controller sample, C = smismo_controller_step ({' '.join(BUILD_FLAGS)})"
    )
    print(
        f"{'controller':<10} {'n_z':>4} {'C [ns/step]':>12} {'numba [ns/step]':>16} "
        f"{'C/numba':>8} {'text [B]':>9} {'data [B]':>9} {'bss [B]':>8} {'.rodata [B]':>12} "
        f"{'C lines':>8}"
    )
    for row in rows:
        print(
            f"{row.name:<10} {row.order:>4} {row.c_ns:>12.1f} {row.numba_ns:>16.1f} "
            f"{row.c_ns / row.numba_ns:>8.2f} {row.text:>9} {row.data:>9} {row.bss:>8} "
            f"{row.rodata:>12} {row.lines:>8}"
        )
    gaps = ", ".join(f"{row.name} {row.state_gap:.1e}" for row in rows)
    print(f"final controller states, C against numba: {gaps}")
    print(
        f"machine: {os.cpu_count()} CPUs ({_cpu()}), {platform.system()} {platform.machine()}; "
        f"compiler: {' '.join(compiler)} = {_compiler_version(compiler)}; numba {numba.__version__}"
    )


if __name__ == "__main__":
    main()
