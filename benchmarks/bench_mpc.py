"""Cost of a predictive-control step against the 1 ms sample time, and against its peer.

Run by hand: ``python benchmarks/bench_mpc.py``. Workload: the thesis' vertical scenario
(20 000 samples, 10 % noise) on the nonlinear plant, step by step in Python, with

- mpc+aw: the LQI with the valve limits as constraints, its programme solved where they
  bind by the exact active-set solver (the default) and by OSQP;
- its peer, the same loop with the LQI realisation's numpy step (``Realisation.step``):
  the same Python overhead per sample without a programme, so the ratio isolates what
  predictive control costs, and the peer's worst steps show what the machine adds.

Both loops advance the plant with the compiled ``plant_step`` and read the same noisy
measurements. Reported per step: mean, 99.9 % point and worst wall time, steps over 1 ms,
and for each MPC its solver's times (the active-set solver's compiled call, OSQP's own
solve time) and iterations where it ran.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from smismo.control import Sample, design, design_model, realise
from smismo.control.mpc import predictive_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import STEP_LIMIT, substep_bound
from smismo.simulation.kernel import plant_step
from smismo.simulation.run import _setup
from smismo.study import design_point

SYSTEM = SystemParameters()
SCENARIO = preset("thesis-vertical")


def _loop(step: Callable[..., Sample], setup: Any) -> np.ndarray:
    """Wall time of every controller step [s] over the scenario."""
    begin = setup.begin
    x = begin.start.state()
    z = begin.controller_state.copy()
    scratch = [np.empty_like(x) for _ in range(5)]
    bound = substep_bound(begin.system, SCENARIO.sample_time)
    times = np.empty(SCENARIO.samples)
    for k in range(SCENARIO.samples):
        measured = x[1:4] + setup.noise[k]
        start = time.perf_counter()
        sample = step(z, measured, setup.references[k])
        times[k] = time.perf_counter() - start
        z = sample.state
        plant_step(
            x, sample.command.copy(), float(setup.forces[k]), begin.constants,
            SCENARIO.sample_time, STEP_LIMIT, bound, *scratch,
        )  # fmt: skip
    return times


def _describe(label: str, times: np.ndarray) -> None:
    over = np.count_nonzero(times > SCENARIO.sample_time)
    mean, tail, worst = 1e6 * times.mean(), 1e6 * np.percentile(times, 99.9), 1e6 * times.max()
    print(
        f"{label:<18} mean {mean:7.1f} us   99.9 % {tail:7.1f} us   worst {worst:8.1f} us"
        f"   over 1 ms: {over} of {times.size}"
    )


def main() -> None:
    model = design_model(design_point(SYSTEM, OperatingCondition(), SCENARIO))
    mpc = predictive_controller(model, anti_windup=True)
    lqi = realise(design("lqi", model), anti_windup=True)
    setup = _setup(SYSTEM, mpc, SCENARIO, None)
    print(f"{SCENARIO.name}, {SCENARIO.samples} samples of {1e3 * SCENARIO.sample_time:g} ms")
    sessions, means = {}, {}
    for solver in ("active-set", "osqp"):
        controller = mpc.with_solver(solver)
        _loop(controller.session().step, setup)  # warm-up
        sessions[solver] = controller.session()
        times = _loop(sessions[solver].step, setup)
        _describe(f"mpc+aw {solver}", times)
        means[solver] = times.mean()
    peer_times = _loop(lqi.session().step, setup)
    _describe("lqi+aw (peer)", peer_times)
    for solver, session in sessions.items():
        solves = np.array(session.solve_times)
        iterations = np.array(session.iterations)
        print(
            f"{solver} ran at {solves.size} steps ({100 * solves.size / SCENARIO.samples:.1f} "
            f"%): solve mean {1e6 * solves.mean():.1f} us, worst {1e6 * solves.max():.1f} us, "
            f"iterations mean {iterations.mean():.1f}, worst {iterations.max()}; "
            f"fallbacks {session.fallbacks}"
        )
    for solver, mean in means.items():
        print(f"ratio of mean step times mpc ({solver}) / peer: {mean / peer_times.mean():.1f}")


if __name__ == "__main__":
    main()
