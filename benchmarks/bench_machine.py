"""A machine of two axes on one supply, against the two axes run alone.

Run by hand: ``python benchmarks/bench_machine.py [--rounds K]``. Workload: 20 s at 1 kHz,
the thesis' horizontal scenario with the LQI and the vertical one with the LQR (load
profiles, 10 % sensor noise), nonlinear plant. Timed, in each round and in turn:

- the two axes alone, each a compiled single run (:func:`smismo.simulate`): the peer;
- the two as one machine on the constant source (:func:`smismo.simulate_machine`), whose
  axes run exactly as they do alone;
- the two as one machine on a load-sensing pump and on an accumulator, the line's
  pressure their own.

Everything is compiled before the first round; the order of the ways turns with each
round. The median of each way is reported, and its ratio to the two single runs' sum
(the target: at most 2).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

from smismo import MachineAxis, Supply, simulate, simulate_machine
from smismo.control import catalogue
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset


def _axes() -> list[MachineAxis]:
    system = SystemParameters()
    axes = []
    for name, scenario_name, controller in (
        ("horizontal", "thesis-horizontal", "lqi"),
        ("vertical", "thesis-vertical", "lqr"),
    ):
        scenario = preset(scenario_name)
        mounted = system.with_mounting(vertical=scenario.vertical)
        built = catalogue.build(controller, mounted, OperatingCondition())
        axes.append(MachineAxis(name, system, built, scenario))
    return axes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=25, help="timings per way (default 25)")
    args = parser.parse_args()
    axes = _axes()

    def alone() -> None:
        for axis in axes:
            simulate(axis.system, axis.controller, axis.scenario)

    ways: dict[str, Callable[[], object]] = {
        "two single runs (the peer)": alone,
        "machine, constant source": lambda: simulate_machine(axes, Supply()),
        "machine, load-sensing pump": lambda: simulate_machine(axes, Supply(kind="load-sensing")),
        "machine, accumulator": lambda: simulate_machine(axes, Supply(kind="accumulator")),
    }
    for run in ways.values():  # compiled before any timing
        run()
    times: dict[str, list[float]] = {name: [] for name in ways}
    names = list(ways)
    for round_ in range(args.rounds):
        for name in names[round_ % len(names) :] + names[: round_ % len(names)]:
            start = time.perf_counter()
            ways[name]()
            times[name].append(time.perf_counter() - start)
    peer = statistics.median(times[names[0]])
    load = os.getloadavg()[0]
    print(f"Two axes, 20 s at 1 kHz each: {args.rounds} rounds, load {load:.2f} (2 cores)")
    print(f"{'way':32s} {'median [ms]':>12s} {'range [ms]':>17s} {'/ peer':>7s}")
    for name in names:
        median = statistics.median(times[name])
        low, high = min(times[name]), max(times[name])
        print(
            f"{name:32s} {1e3 * median:12.1f} {1e3 * low:8.1f}-{1e3 * high:<8.1f} "
            f"{median / peer:7.2f}"
        )


if __name__ == "__main__":
    main()
