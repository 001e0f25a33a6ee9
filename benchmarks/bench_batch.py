"""Scenarios per second of the batch kernel against its peers, in one process.

Run by hand: ``python benchmarks/bench_batch.py [--runs N]``. Workload: 20 s of the thesis'
horizontal scenario at 1 kHz (load profile, 10 % sensor noise), LQI, nonlinear plant, each
scenario with its own draw of the default uncertain parameters (its own plant, start and
noise). Ways, all on the same scenarios:

- the study engine (``run_study``, local engine: worker processes on all cores, one numba
  thread each; set-up, noise, metrics and the table on disk included), on four times the
  runs so that the workers' start-up is amortised;
- ``evaluate_runs`` in this process: the study path on the batch kernel, all numba threads;
- the batch kernel alone on prepared inputs, all threads and one;
- the plain C loop of ``closed_loop_peer.c`` (``cc -O2``, the same plant and controller
  loop, no metrics) on the same prepared scenarios, one after the other on one core;
- ``simulate`` + ``summarise`` one after the other (the single-scenario kernel).

It also times what every run costs besides its simulation: drawing its noise (numpy) and
the rest of its set-up.
"""

from __future__ import annotations

import argparse
import ctypes
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from bench_closed_loop import _c_library, _pointer

from smismo.control import Realisation
from smismo.scenario import preset
from smismo.simulate import prepare_batch, simulate
from smismo.simulate.batch import PreparedBatch
from smismo.simulate.batch_kernel import LANES
from smismo.study.comparison import summarise
from smismo.study.engines import run_study
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.uncertainty import apply, default_uncertainty

SEQUENTIAL = 64
"""Scenarios of the sequential peers (C loop, simulate)."""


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=512, help="scenarios per way (default 512)")
    count = parser.parse_args().runs
    definition = _definition(count)
    indices = list(range(count))
    controller = _controller(definition, "lqi")
    assert isinstance(controller, Realisation)
    evaluate_runs(definition, indices[:4])  # compile
    threads = numba.get_num_threads()

    start = time.perf_counter()
    specs = [definition.run(i) for i in indices]
    systems = [apply(s.values, definition.system, definition.scenario)[0] for s in specs]
    prepared = prepare_batch(
        systems, controller, definition.scenario, [list(s.noise_seed) for s in specs],
        load_levels=[s.values["load_level"] for s in specs],
        noise_levels=[s.values["noise_level"] for s in specs],
    )  # fmt: skip
    t_prepare = time.perf_counter() - start
    scale = np.array([0.03, 7.8e6, 2e6])  # any scale: the cost is the same
    slot = np.empty((definition.scenario.samples, 3))
    t_noise = _seconds(
        lambda: [definition.scenario.noise(scale, list(s.noise_seed), slot) for s in specs]
    )
    sums = prepared.run().sums
    kernel_all = _seconds(prepared.run)
    numba.set_num_threads(1)
    kernel_one = _seconds(prepared.run)
    numba.set_num_threads(threads)
    study_in_process = _seconds(lambda: evaluate_runs(definition, indices))
    engine_count = 4 * count  # worker start-up (imports, cached kernels) amortised
    with tempfile.TemporaryDirectory() as folder:
        study = Path(folder) / "study"
        engine = _seconds(lambda: run_study(_definition(engine_count), study, engine="local"))

    t_c, agreement = _c_peer(prepared, sums, SEQUENTIAL)

    def sequential() -> None:
        for index in indices[:SEQUENTIAL]:
            spec = definition.run(index)
            system, scenario = apply(spec.values, definition.system, definition.scenario)
            summarise(simulate(system, controller, scenario, seed=list(spec.noise_seed)))

    single = _seconds(sequential) / SEQUENTIAL
    print(
        f"{count} scenarios of 20 s at 1 kHz, LQI, nonlinear plant, 10 % noise; "
        f"{threads} cores; batch groups of {LANES}"
    )
    print(f"{'way':<58} {'scenarios/s':>12} {'per core':>9} {'vs C':>6}")
    c_rate = 1.0 / t_c
    for name, seconds, cores in (
        (
            f"study engine, local, {threads} processes ({engine_count} runs)",
            engine / engine_count,
            threads,
        ),
        (f"study path in process, {threads} threads", study_in_process / count, threads),
        (f"batch kernel alone, {threads} threads", kernel_all / count, threads),
        ("batch kernel alone, 1 thread", kernel_one / count, 1),
        ("plain C loop (cc -O2), one scenario after the other", t_c, 1),
        ("simulate() + summarise(), one after the other", single, 1),
    ):
        rate = 1.0 / seconds
        print(f"{name:<58} {rate:>12.1f} {rate / cores:>9.1f} {rate / cores / c_rate:>5.2f}x")
    print(
        f"per run besides the kernel: set-up {1e3 * t_prepare / count:.2f} ms "
        f"(of which noise {1e3 * t_noise / count:.2f} ms); "
        f"C loop against the batch kernel: velocity RMSE within {agreement:.1e} m/s"
    )
    print("target: 3000 scenarios/s on 2 cores")


def _c_peer(prepared: PreparedBatch, sums: np.ndarray, count: int) -> tuple[float, float]:
    """Seconds per scenario of the plain C loop, and its largest velocity RMSE gap."""
    runs, scenario = prepared.runs, prepared.scenario
    states, constants, controllers = runs.initial_states, runs.constants, runs.initial_controllers
    levels, noise = runs.load_levels, runs.noise
    arrays = prepared.controller.arrays()
    a, b, c, d, e = (np.ascontiguousarray(m[0]) for m in arrays[1:6])
    y0, r0, u0 = arrays.measurement_offset, arrays.reference_offset, arrays.command_offset
    limit, references, base_forces = prepared.limit, scenario.references(), scenario.forces()
    sample_time, step_limit = scenario.sample_time, prepared.step_limit
    max_substeps = prepared.max_substeps
    samples = references.shape[0]
    out_states, out_commands = np.empty((samples, 4)), np.empty((samples, 2))
    with tempfile.TemporaryDirectory() as folder:
        library = _c_library(Path(folder))
        per_run = []
        for i in range(count):
            forces = base_forces * levels[i]
            inputs = (states[i], constants[i, :22], controllers[i], noise[i], forces)
            per_run.append([np.ascontiguousarray(x, dtype=np.float64) for x in inputs])
        shared = [np.ascontiguousarray(x, dtype=np.float64) for x in (a, b, c, d, e, y0, r0, u0)]
        refs = np.ascontiguousarray(references)
        gaps = []

        def run(i: int) -> None:
            state, row, z0, draws, forces = per_run[i]
            library.run_closed_loop(
                _pointer(state), _pointer(row), ctypes.c_int(controllers.shape[1]),
                *(_pointer(x) for x in shared[:5]), _pointer(z0),
                *(_pointer(x) for x in shared[5:]), ctypes.c_double(limit),
                ctypes.c_int(samples), _pointer(refs), _pointer(forces), _pointer(draws),
                ctypes.c_double(sample_time), ctypes.c_double(step_limit),
                ctypes.c_int(max_substeps), _pointer(out_states), _pointer(out_commands),
            )  # fmt: skip

        for i in range(min(count, 4)):
            run(i)
            rmse = np.sqrt(np.mean((out_states[:, 1] - refs[:, 0]) ** 2))
            gaps.append(abs(rmse - np.sqrt(sums[i, 0] / samples)))

        def all_runs() -> None:
            for i in range(count):
                run(i)

        seconds = _seconds(all_runs) / count
    return seconds, max(gaps)


if __name__ == "__main__":
    main()
