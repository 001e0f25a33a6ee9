"""Scenarios per second of the batch kernel with a real axis's effects on, against off.

Run by hand: ``python benchmarks/bench_axis.py [--runs N] [--repeats K]``. Workload: 20 s
of the thesis' horizontal scenario at 1 kHz (load profile, 10 % sensor noise), LQI,
nonlinear plant, the nominal plant, each scenario its own noise seed. The same prepared
scenarios run in the batch kernel (all numba threads) with:

- no axis effects (the kernel's ideal path);
- every effect of :data:`smismo.study.real_axis.REALISTIC` (delays, lags, quantisation,
  offsets, dead band, asymmetry, command delay, jitter);
- a whole-sample delay of every sensor (the sensor path alone, one plant segment);
- a command delay of 1.5 samples (two plant segments per sample);
- a valve dead band alone (in the plant equations, every sample);
- an ideal axis in a batch that has effects (the axis path with nothing to do).

Each way is timed ``repeats`` times, interleaved, and the best time kept; the ratios are to
the ideal path of the same run.
"""

from __future__ import annotations

import argparse
import time

import numba

from smismo.control import Realisation, catalogue
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import AxisEffects, Sensors, ValveEffects, preset
from smismo.simulation import prepare_batch
from smismo.study.real_axis import REALISTIC

WAYS = {
    "ideal (no effects)": AxisEffects(),
    "every effect of the real axis": REALISTIC,
    "sensor delay 1 sample": AxisEffects(
        sensors=Sensors.of(**{name: {"delay": 1e-3} for name in ("x_p", "v", "p_p", "p_r")})
    ),
    "command delay 1.5 samples": AxisEffects(valves=ValveEffects(command_delay=1.5e-3)),
    "dead band 3 %": AxisEffects(valves=ValveEffects(dead_band=0.03)),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=128, help="scenarios per way (default 128)")
    parser.add_argument("--repeats", type=int, default=3, help="timings per way (default 3)")
    args = parser.parse_args()
    system = SystemParameters()
    controller = catalogue.build("lqi", system, OperatingCondition())
    assert isinstance(controller, Realisation)
    scenario = preset("thesis-horizontal")
    seeds = list(range(args.runs))
    prepared = {
        name: prepare_batch(
            [system] * args.runs, controller, scenario, seeds, axes=[effects] * args.runs
        )
        for name, effects in WAYS.items()
    }
    mixed = [AxisEffects()] * (args.runs - 1) + [REALISTIC]
    prepared["ideal runs in a batch with effects"] = prepare_batch(
        [system] * args.runs, controller, scenario, seeds, axes=mixed
    ).select(slice(0, args.runs - 1))
    for batch in prepared.values():  # compile both paths
        batch.select([0, 1]).run()
    best = dict.fromkeys(prepared, float("inf"))
    for _ in range(args.repeats):
        for name, batch in prepared.items():
            start = time.perf_counter()
            result = batch.run()
            best[name] = min(best[name], time.perf_counter() - start)
            assert all(status == "ok" for status in result.status), (name, result.status)
    ideal = best["ideal (no effects)"]
    print(
        f"batch kernel, {numba.get_num_threads()} threads, {args.runs} scenarios of "
        f"{scenario.duration:g} s at {1 / scenario.sample_time:g} Hz (LQI, nonlinear plant); "
        f"best of {args.repeats}"
    )
    print(f"{'way':40s} {'scenarios/s':>12s} {'vs ideal':>9s}")
    for name, seconds in best.items():
        count = prepared[name].simulated.size
        print(f"{name:40s} {count / seconds:12.1f} {ideal / seconds * count / args.runs:8.2f}x")


if __name__ == "__main__":
    main()
