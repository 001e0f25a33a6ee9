"""Wall time of a whole predictive-control run: the compiled loop against the step-by-step one.

Run by hand: ``python benchmarks/bench_predictive.py [--rounds R]``. Per thesis scenario
(horizontal, vertical: 20 000 samples, noise, anti-windup), in interleaved rounds:

- ``simulate`` of mpc+aw, which runs the compiled predictive loop
  (:mod:`smismo.simulation.predictive`, OSQP called where the limits bind);
- the same compiled loop with each solve through OSQP's Python interface (``update``,
  ``solve``) instead of its solver object (:mod:`smismo.control.programme`);
- its peer, the same session on the step-by-step loop (:func:`run_stepwise`, the
  session's numpy sample in Python each step) from the same start, noise and references;
- the LQI+aw in the compiled kernel: the run without a programme;
- OSQP's own solve time summed over the step-by-step run (``solve_times``): the floor
  of any loop that calls it.

Reported: median and range of each [s], the ratio of the step-by-step loop to the
compiled one, and the largest velocity difference between the two runs [m/s].
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from smismo.control import Controller
from smismo.control.mpc import PredictiveSession
from smismo.control.programme import BoxProgramme
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, preset
from smismo.simulation import simulate
from smismo.simulation.kernel import RunLog
from smismo.simulation.run import _NO_LINEAR_PLANT, _setup
from smismo.simulation.setup import STEP_LIMIT, substep_bound
from smismo.simulation.stepwise import LoopInputs, run_stepwise
from smismo.study.comparison import build_controller

SYSTEM, CONDITION = SystemParameters(), OperatingCondition()


def _stepwise(controller: Controller, scenario: Scenario) -> tuple[float, float, np.ndarray]:
    """Wall time [s], OSQP's summed solve time [s] and the velocity [m/s] of the
    step-by-step loop, set up as ``simulate`` sets up its run."""
    setup = _setup(SYSTEM, controller, scenario, None)
    begin, n = setup.begin, scenario.samples
    log = RunLog.empty(n, begin.start.state().size, controller.order)
    session = controller.session(begin.limit)
    assert isinstance(session, PredictiveSession)
    bound = substep_bound(begin.system, scenario.sample_time, STEP_LIMIT, begin.constants)
    start = time.perf_counter()
    run_stepwise(
        session,
        LoopInputs(
            begin.start.state(), begin.constants, False, _NO_LINEAR_PLANT,
            begin.controller_state, setup.references, setup.forces, setup.noise,
            scenario.sample_time, STEP_LIMIT, bound, log, np.empty(n), setup.axis,
        ),
    )  # fmt: skip
    return time.perf_counter() - start, float(sum(session.solve_times)), log.states[:, 1]


@contextlib.contextmanager
def _through_interface() -> Iterator[None]:
    """Every programme set up meanwhile solves through OSQP's Python interface."""
    setup = BoxProgramme.__init__

    def interface_only(self: BoxProgramme, *arguments: Any) -> None:
        setup(self, *arguments)
        self._direct = None

    BoxProgramme.__init__ = interface_only  # type: ignore[method-assign,assignment]
    try:
        yield
    finally:
        BoxProgramme.__init__ = setup  # type: ignore[method-assign]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (3)")
    options = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    for name in ("thesis-horizontal", "thesis-vertical"):
        scenario = preset(name)
        mpc = build_controller("mpc", SYSTEM, CONDITION, scenario, anti_windup=True)
        lqi = build_controller("lqi", SYSTEM, CONDITION, scenario, anti_windup=True)
        simulate(SYSTEM, mpc, scenario), simulate(SYSTEM, lqi, scenario)  # compiled, warm
        times: dict[str, list[float]] = {"compiled loop": [], "via interface": [],
                                         "step by step": [], "lqi kernel": [],
                                         "osqp solves": []}  # fmt: skip
        difference = 0.0
        for _ in range(options.rounds):
            start = time.perf_counter()
            result = simulate(SYSTEM, mpc, scenario)
            times["compiled loop"].append(time.perf_counter() - start)
            with _through_interface():
                start = time.perf_counter()
                interface = simulate(SYSTEM, mpc, scenario)
                times["via interface"].append(time.perf_counter() - start)
            if not np.array_equal(interface.state, result.state, equal_nan=True):
                raise SystemExit("the solves through OSQP's interface gave another run")
            stepwise, solves, velocity = _stepwise(mpc, scenario)
            times["step by step"].append(stepwise)
            times["osqp solves"].append(solves)
            start = time.perf_counter()
            simulate(SYSTEM, lqi, scenario)
            times["lqi kernel"].append(time.perf_counter() - start)
            difference = max(difference, float(np.nanmax(np.abs(velocity - result.velocity))))
        print(f"\n{name}, mpc+aw, {scenario.samples} samples, {options.rounds} rounds "
              f"(load {os.getloadavg()[0]:.2f})")  # fmt: skip
        for label, values in times.items():
            print(
                f"  {label:14s} {np.median(values):7.3f} s  ({min(values):.3f}-{max(values):.3f})"
            )
        ratio = np.median(times["step by step"]) / np.median(times["compiled loop"])
        print(f"  step by step / compiled loop: {ratio:.2f}x; largest |dv| {difference:.1e} m/s")
        ratio = np.median(times["via interface"]) / np.median(times["compiled loop"])
        print(f"  via interface / compiled loop: {ratio:.2f}x (the same states, bit for bit)")


if __name__ == "__main__":
    main()
