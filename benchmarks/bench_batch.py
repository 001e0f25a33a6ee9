"""Scenarios per second of the batch kernel against its C peers, in interleaved rounds.

Run by hand: ``python benchmarks/bench_batch.py [--runs N] [--rounds R]``. Workload: 20 s
of the thesis' horizontal scenario at 1 kHz (load profile, 10 % sensor noise), LQI,
nonlinear plant, each scenario with its own draw of the default uncertain parameters (its
own plant, start and noise). Ways, all on the same scenarios, one after the other in each
round (so that the machine's load falls on all of them alike):

- the batch kernel alone on prepared inputs, all threads and one (its noise drawn in it);
- the structure-of-arrays C peer ``batch_peer.c`` (``cc -O3 -march=native
  -fno-trapping-math``, so that it may compute both sides of a choice: the same
  model, sums and noise generator, vectorised by the C compiler), on one thread and on as
  many threads as numba has (threads of this process, each a share of the groups);
- the plain C loop ``closed_loop_peer.c`` (``cc -O2``, one scenario after the other, the
  same plant and controller loop, no sums, noise arrays prepared beforehand);
- ``evaluate_runs``: the study path in this process (set-up, kernel, table rows);
- ``simulate`` + ``summarise`` one after the other (the single-scenario kernel).

Reported: the median and range over the rounds of each way's scenarios per second, per
core, and against the plain C loop and the C peer; the machine's load; and the
agreement of the C peer's sums with the kernel's.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from bench_closed_loop import _c_library, _pointer

from smismo._noise import fill_noise
from smismo.control import Realisation
from smismo.scenario import preset
from smismo.simulation import prepare_batch, simulate
from smismo.simulation.batch import PreparedBatch
from smismo.simulation.batch_kernel import LANES, SUMS
from smismo.study.comparison import summarise
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.uncertainty import apply, default_uncertainty

SEQUENTIAL = 16
"""Scenarios of the sequential peers (plain C loop, simulate)."""


def _definition(count: int) -> StudyDefinition:
    return StudyDefinition(
        kind="montecarlo",
        controllers=("lqi",),
        samples=count,
        seed=1,
        uncertainty=default_uncertainty(),
        scenario=preset("thesis-horizontal"),
    )


def _seconds(function: Callable[[], object]) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


PEER_FLAGS = ("-O3", "-march=native", "-fopenmp-simd", "-fno-math-errno", "-fno-trapping-math")
"""The C peer's compiler options: vectorised, both sides of a choice computable."""


class _Peer:
    """The structure-of-arrays C peer on a prepared batch."""

    def __init__(self, library: ctypes.CDLL, prepared: PreparedBatch) -> None:
        runs, scenario = prepared.runs, prepared.scenario
        arrays = prepared.controller.arrays()
        self.library = library
        self.count = runs.initial_states.shape[0]
        self.order = prepared.controller.order
        contiguous = np.ascontiguousarray
        self.keep = [
            contiguous(runs.initial_states[:, :4]), contiguous(runs.constants),
            *(contiguous(m[0]) for m in arrays[1:6]), contiguous(runs.initial_controllers),
            contiguous(arrays.measurement_offset), contiguous(arrays.reference_offset),
            contiguous(arrays.command_offset), contiguous(scenario.references()),
            contiguous(scenario.forces()), contiguous(runs.load_levels),
        ]  # fmt: skip
        self.keys = contiguous(runs.noise_keys)
        self.factors = contiguous(runs.noise_factors)
        self.sums = np.zeros((self.count, len(SUMS)))
        self.limit, self.samples = prepared.limit, scenario.samples
        self.sample_time, self.step_limit = scenario.sample_time, prepared.step_limit
        self.max_substeps = prepared.max_substeps

    def _range(self, first: int, last: int) -> None:
        p = [_pointer(x) for x in self.keep]
        status = self.library.run_batch(
            ctypes.c_int(first), ctypes.c_int(last), p[0], p[1], ctypes.c_int(self.order),
            *p[2:7], p[7], p[8], p[9], p[10], ctypes.c_double(self.limit),
            ctypes.c_int(self.samples), p[11], p[12], p[13],
            self.keys.ctypes.data_as(ctypes.POINTER(ctypes.c_uint64)), _pointer(self.factors),
            ctypes.c_double(self.sample_time), ctypes.c_double(self.step_limit),
            ctypes.c_int(self.max_substeps), _pointer(self.sums),
        )  # fmt: skip
        if status != 0:
            raise SystemExit("the C peer refused the controller's order")

    def run(self, threads: int) -> None:
        groups = (self.count + LANES - 1) // LANES
        bounds = [min(self.count, LANES * (groups * t // threads)) for t in range(threads + 1)]
        workers = [
            threading.Thread(target=self._range, args=(bounds[t], bounds[t + 1]))
            for t in range(threads)
        ]
        for worker in workers:
            worker.start()
        for worker in workers:
            worker.join()


def scenario_noise(key: int, factors: np.ndarray, out: np.ndarray) -> None:
    """A run's noise array from its key (the numbers the kernels draw)."""
    fill_noise(np.uint64(key), np.ascontiguousarray(factors), out)


def _plain_loop(library: ctypes.CDLL, prepared: PreparedBatch, count: int) -> Callable[[], None]:
    """The plain C loop of ``closed_loop_peer.c`` over the first ``count`` scenarios."""
    runs, scenario = prepared.runs, prepared.scenario
    arrays = prepared.controller.arrays()
    shared = [
        np.ascontiguousarray(x, dtype=np.float64)
        for x in (*(m[0] for m in arrays[1:6]), arrays.measurement_offset,
                  arrays.reference_offset, arrays.command_offset)
    ]  # fmt: skip
    references = np.ascontiguousarray(scenario.references())
    samples = references.shape[0]
    out_states, out_commands = np.empty((samples, 4)), np.empty((samples, 2))
    per_run = []
    for i in range(count):
        noise = np.empty((samples, 3))
        scenario_noise(int(runs.noise_keys[i]), runs.noise_factors[i], noise)
        inputs = (
            runs.initial_states[i, :4], runs.constants[i, :22], runs.initial_controllers[i],
            noise, scenario.forces() * runs.load_levels[i],
        )  # fmt: skip
        per_run.append([np.ascontiguousarray(x, dtype=np.float64) for x in inputs])
    order = prepared.controller.order

    def run_all() -> None:
        for state, row, z0, draws, forces in per_run:
            library.run_closed_loop(
                _pointer(state), _pointer(row), ctypes.c_int(order),
                *(_pointer(x) for x in shared[:5]), _pointer(z0),
                *(_pointer(x) for x in shared[5:]), ctypes.c_double(prepared.limit),
                ctypes.c_int(samples), _pointer(references), _pointer(forces), _pointer(draws),
                ctypes.c_double(scenario.sample_time), ctypes.c_double(prepared.step_limit),
                ctypes.c_int(prepared.max_substeps), _pointer(out_states),
                _pointer(out_commands),
            )  # fmt: skip

    return run_all


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=512, help="scenarios per way (default 512)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    options = parser.parse_args()
    count, rounds = options.runs, options.rounds
    definition = _definition(count)
    indices = list(range(count))
    controller = _controller(definition, "lqi")
    assert isinstance(controller, Realisation)
    evaluate_runs(definition, indices[:4])  # compile
    threads = numba.get_num_threads()
    specs = [definition.run(i) for i in indices]
    systems = [apply(s.values, definition.system, definition.scenario)[0] for s in specs]
    prepared = prepare_batch(
        systems, controller, definition.scenario, [list(s.noise_seed) for s in specs],
        load_levels=[s.values["load_level"] for s in specs],
        noise_levels=[s.values["noise_level"] for s in specs],
    )  # fmt: skip
    kernel_sums = prepared.run().sums

    def sequential() -> None:
        for index in indices[:SEQUENTIAL]:
            spec = definition.run(index)
            system, scenario = apply(spec.values, definition.system, definition.scenario)
            summarise(simulate(system, controller, scenario, seed=list(spec.noise_seed)))

    def kernel_threads(number: int) -> Callable[[], object]:
        def run() -> object:
            numba.set_num_threads(number)
            try:
                return prepared.run()
            finally:
                numba.set_num_threads(threads)

        return run

    with tempfile.TemporaryDirectory() as folder:
        peer = _Peer(_c_library(Path(folder), "batch_peer.c", PEER_FLAGS), prepared)
        plain = _plain_loop(_c_library(Path(folder)), prepared, SEQUENTIAL)
        ways: list[tuple[str, Callable[[], object], int, int]] = [
            (f"batch kernel, {threads} threads", kernel_threads(threads), count, threads),
            ("batch kernel, 1 thread", kernel_threads(1), count, 1),
            (f"C peer (SoA, vectorised), {threads} threads", lambda: peer.run(threads), count,
             threads),
            ("C peer (SoA, vectorised), 1 thread", lambda: peer.run(1), count, 1),
            ("plain C loop (cc -O2), one after the other", plain, SEQUENTIAL, 1),
            (f"study path in process, {threads} threads",
             lambda: evaluate_runs(definition, indices), count, threads),
            ("simulate() + summarise(), one after the other", sequential, SEQUENTIAL, 1),
        ]  # fmt: skip
        peer.run(threads)
        gap = _agreement(kernel_sums, peer.sums, definition.scenario.samples)
        loads = [os.getloadavg()[0]]
        rates: dict[str, list[float]] = {name: [] for name, *_ in ways}
        for _ in range(rounds):
            for name, function, runs, _cores in ways:
                rates[name].append(runs / _seconds(function))
            loads.append(os.getloadavg()[0])
    print(
        f"{count} scenarios of 20 s at 1 kHz, LQI, nonlinear plant, 10 % noise; "
        f"{threads} cores; batch groups of {LANES}; {rounds} interleaved rounds; "
        f"load average (1 min) {min(loads):.2f} to {max(loads):.2f}"
    )
    plain_rate = float(np.median(rates[ways[4][0]]))
    peer_rate = {
        1: float(np.median(rates[ways[3][0]])),
        threads: float(np.median(rates[ways[2][0]])),
    }
    header = f"{'way':<50} {'scenarios/s (median, range)':>30} {'per core':>9} "
    print(header + f"{'vs C loop':>9} {'vs C peer':>9}")
    for name, _function, _runs, cores in ways:
        median = float(np.median(rates[name]))
        low, high = min(rates[name]), max(rates[name])
        peer_ratio = median / peer_rate.get(cores, peer_rate[1] * cores)
        print(
            f"{name:<50} {median:>10.1f} ({low:>7.1f} - {high:>7.1f}) "
            f"{median / cores:>9.1f} {median / cores / plain_rate:>8.2f}x {peer_ratio:>8.2f}x"
        )
    print(f"C peer against the batch kernel: {gap}")
    print("targets: batch kernel >= 0.8 x C peer, >= 1600 scenarios/s on 2 cores (quiet)")


def _agreement(kernel: np.ndarray, peer: np.ndarray, samples: int) -> str:
    """The largest relative gaps between the C peer's sums and the kernel's."""
    rmse_kernel = np.sqrt(kernel[:, 0] / samples)
    rmse_peer = np.sqrt(peer[:, 0] / samples)
    pump = SUMS.index("pump")
    rmse_gap = float(np.max(np.abs(rmse_peer - rmse_kernel) / rmse_kernel))
    pump_gap = float(np.max(np.abs(peer[:, pump] - kernel[:, pump]) / kernel[:, pump]))
    completed = SUMS.index("completed")
    same = bool(np.array_equal(peer[:, completed], kernel[:, completed]))
    return (
        f"velocity RMSE within {rmse_gap:.1e} (relative), pump energy within {pump_gap:.1e}, "
        f"samples completed {'equal' if same else 'DIFFERENT'}"
    )


if __name__ == "__main__":
    main()
