"""Scenarios per second of the batch kernel, against the single-scenario kernel, in one process.

Run by hand: ``python benchmarks/bench_batch.py``. Workload: 20 s of the thesis' horizontal
scenario at 1 kHz (load profile, 10 % sensor noise), LQI, nonlinear plant, each scenario
with its own draw of the default uncertain parameters. Three ways:

- ``evaluate_runs``: the study path (plant set-up, noise generation and metrics included)
  on the batch kernel, with all cores (numba threads);
- the batch kernel alone on prepared inputs, with all cores and with one;
- ``simulate`` + ``summarise`` one scenario after the other (the single-scenario kernel).
"""

from __future__ import annotations

import time

import numba

from smismo.scenario import preset
from smismo.simulate import simulate
from smismo.study.comparison import summarise
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.uncertainty import apply, default_uncertainty

COUNT = 256
DEFINITION = StudyDefinition(
    kind="montecarlo",
    controllers=("lqi",),
    samples=COUNT,
    seed=1,
    uncertainty=default_uncertainty(),
    scenario=preset("thesis-horizontal"),
)


def _rate(function: object, count: int) -> float:
    assert callable(function)
    start = time.perf_counter()
    function()
    return count / (time.perf_counter() - start)


def main() -> None:
    indices = list(range(COUNT))
    evaluate_runs(DEFINITION, indices[:4])  # compile
    threads = numba.get_num_threads()
    batch_all = _rate(lambda: evaluate_runs(DEFINITION, indices), COUNT)
    numba.set_num_threads(1)
    batch_one = _rate(lambda: evaluate_runs(DEFINITION, indices), COUNT)
    numba.set_num_threads(threads)
    controller = _controller(DEFINITION, "lqi")

    def sequential() -> None:
        for index in indices[:64]:
            spec = DEFINITION.run(index)
            system, scenario = apply(spec.values, DEFINITION.system, DEFINITION.scenario)
            summarise(simulate(system, controller, scenario, seed=list(spec.noise_seed)))

    single = _rate(sequential, 64)
    print(f"{COUNT} scenarios of 20 s at 1 kHz, LQI, nonlinear plant, 10 % noise; {threads} cores")
    print(f"{'path':<52} {'scenarios/s':>12} {'vs single':>10}")
    for name, rate in (
        (f"study path, batch kernel, {threads} threads", batch_all),
        ("study path, batch kernel, 1 thread", batch_one),
        ("simulate() + summarise(), one after the other", single),
    ):
        print(f"{name:<52} {rate:>12.1f} {rate / single:>9.2f}x")
    print("target: 3000 scenarios/s on 2 cores")


if __name__ == "__main__":
    main()
