"""The predictive controller's programme solver against OSQP, and its runs against the LQI.

Run by hand: ``python benchmarks/bench_predictive.py [--rounds R]``. Per thesis scenario
(horizontal, vertical: 20 000 samples, noise, anti-windup), in interleaved rounds:

- ``simulate`` of mpc+aw with the exact active-set solver (the default: the programme
  solved within the compiled loop), with OSQP (the loop returns to Python for each
  solve), and of the LQI+aw in the compiled kernel (the run without a programme);
- the solvers on the run's own binding samples: the programmes the step-by-step run
  with OSQP met (its ``gradient``, bounds and free plan at each solve), solved in that
  order, each warm-started from the one before: OSQP's own solve time of each, and the
  active-set solver's, timed in a compiled loop by the time-stamp counter (calibrated by
  ``time.perf_counter``) where there is one, else on average;
- the accuracy of both on 200 of those programmes, against scipy's bounded-variable
  least squares at its tightest tolerance (an independent active-set method): the
  largest move difference, and the natural residual ``|u - clip(u - (H u + g))|`` of
  each (zero exactly at the optimum; OSQP's moves clipped into the box first).

Reported: median and range of each run [s], the ratios, and per solve the median, 99th
percentile and worst [us] with the solver's steps.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from smismo._jit import CYCLE_COUNTER, cycle_count, jit
from smismo.control.box_qp import BoxWork, box_work, clear_box, solve_box
from smismo.control.mpc import PredictiveController, PredictiveSession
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
Programmes = tuple[NDArray[np.float64], ...]


def _programmes(
    controller: PredictiveController, scenario: Scenario
) -> tuple[Programmes, list[float]]:
    """The step-by-step run with OSQP: each solve's ``(gradient, low, high, free plan,
    sample number)`` stacked, and OSQP's own solve times [s]."""
    setup = _setup(SYSTEM, controller, scenario, None)
    begin, n = setup.begin, scenario.samples
    log = RunLog.empty(n, begin.start.state().size, controller.order)
    session = controller.with_solver("osqp").session(begin.limit)
    assert isinstance(session, PredictiveSession)
    seen: list[tuple[NDArray[np.float64], ...]] = []
    solve, command, sample = session.solve, session.command, [0]

    def counted(*arguments: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        sample[0] += 1
        return command(*arguments)

    def recorded(*, held: bool = False) -> bool:
        work = session.work
        seen.append((*(a.copy() for a in (work.gradient, work.low, work.high, work.plan)),
                     np.array([float(sample[0])])))  # fmt: skip
        return solve(held=held)

    session.solve = recorded  # type: ignore[method-assign]
    session.command = counted  # type: ignore[method-assign,assignment]
    bound = substep_bound(begin.system, scenario.sample_time, STEP_LIMIT, begin.constants)
    run_stepwise(
        session,
        LoopInputs(
            begin.start.state(), begin.constants, False, _NO_LINEAR_PLANT,
            begin.controller_state, setup.references, setup.forces, setup.noise,
            scenario.sample_time, STEP_LIMIT, bound, log, np.empty(n), setup.axis,
        ),
    )  # fmt: skip
    stacked = tuple(np.array([row[i] for row in seen]) for i in range(5))
    return stacked, list(session.solve_times)


@jit
def _solve_all(
    inverse: NDArray[np.float64],
    free: NDArray[np.float64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    sample: NDArray[np.float64],
    work: BoxWork,
    cap: int,
    cycles: NDArray[np.int64],
    steps: NDArray[np.int64],
) -> int:
    """Solve each programme in turn, each timed; returns the failures.

    As in the loop, a solve starts from the last one's working set if that was the sample
    before, else (the free plan was the solution in between) from none.
    """
    failures = 0
    for k in range(free.shape[0]):
        began = cycle_count()
        if k > 0 and sample[k, 0] != sample[k - 1, 0] + 1.0:
            clear_box(work)
        solved, taken = solve_box(inverse, free[k], low[k], high[k], work, cap)
        cycles[k] = cycle_count() - began
        steps[k] = taken
        failures += 0 if solved else 1
    return failures


def _active_set_times(
    controller: PredictiveController, programmes: Programmes
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Each programme's active-set solve time [s] and steps, in the run's order."""
    _, low, high, free, sample = programmes
    count = free.shape[0]
    cycles, steps = np.zeros(count, np.int64), np.zeros(count, np.int64)
    arguments = (controller.inverse_hessian, free, low, high, sample)
    _solve_all(*arguments, box_work(free.shape[1]), controller.step_cap, cycles, steps)  # warm
    start, counted = time.perf_counter(), cycle_count()
    failures = _solve_all(*arguments, box_work(free.shape[1]), controller.step_cap, cycles, steps)
    wall, counted = time.perf_counter() - start, cycle_count() - counted
    if failures:
        raise SystemExit(f"the active-set solver reached its cap {failures} times")
    if CYCLE_COUNTER and counted > 0:
        return np.asarray(cycles * (wall / counted), dtype=np.float64), steps
    return np.full(count, wall / count), steps


def _accuracy(controller: PredictiveController, programmes: Programmes) -> dict[str, float]:
    """Largest move difference of each solver from the tight reference, and residuals."""
    hessian = controller.hessian
    cholesky = np.linalg.cholesky(hessian)
    gradient, low, high, free, _ = programmes
    picked = np.linspace(0, free.shape[0] - 1, min(200, free.shape[0])).astype(int)
    ours = box_work(free.shape[1])
    osqp = BoxProgramme(hessian, 1e-7, 4000)  # as the controller's OSQP session sets it up
    worst = {"active-set |du|": 0.0, "osqp |du|": 0.0, "active-set KKT": 0.0, "osqp KKT": 0.0}
    for k in picked:
        reference = lsq_linear(
            cholesky.T, -np.linalg.solve(cholesky, gradient[k]), bounds=(low[k], high[k]),
            method="bvls", tol=1e-15, lsmr_tol=None,
        ).x  # fmt: skip
        if not solve_box(controller.inverse_hessian, free[k], low[k], high[k], ours, 10_000)[0]:
            raise SystemExit(f"the active-set solver failed on programme {k}")
        theirs = np.clip(osqp.solve(gradient[k], low[k], high[k]).x, low[k], high[k])
        for name, x in (("active-set", ours.solution), ("osqp", theirs)):
            worst[f"{name} |du|"] = max(worst[f"{name} |du|"], float(np.abs(x - reference).max()))
            # the natural residual |x - clip(x - (H x + g))|: zero exactly at the optimum
            step = x - (hessian @ x + gradient[k])
            residual = float(np.abs(x - np.clip(step, low[k], high[k])).max())
            worst[f"{name} KKT"] = max(worst[f"{name} KKT"], residual)
    return worst


def _per_solve(label: str, seconds: NDArray[np.float64]) -> str:
    micro = 1e6 * np.asarray(seconds)
    return (
        f"  {label:24s} median {np.median(micro):7.2f} us  p99 {np.percentile(micro, 99):7.2f} us"
        f"  worst {micro.max():8.2f} us  total {micro.sum() / 1e6:.3f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (3)")
    options = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    for name in ("thesis-horizontal", "thesis-vertical"):
        scenario = preset(name)
        mpc = build_controller("mpc", SYSTEM, CONDITION, scenario, anti_windup=True)
        assert isinstance(mpc, PredictiveController)
        osqp = mpc.with_solver("osqp")
        lqi = build_controller("lqi", SYSTEM, CONDITION, scenario, anti_windup=True)
        for warm in (mpc, osqp, lqi):
            simulate(SYSTEM, warm, scenario)  # compiled, loaded
        runs: dict[str, list[float]] = {"active-set loop": [], "osqp loop": [], "lqi kernel": []}
        solves: dict[str, list[float]] = {"active-set": [], "osqp": []}
        difference, steps = 0.0, np.zeros(0, np.int64)
        for _ in range(options.rounds):
            results = {}
            for label, controller in (("active-set loop", mpc), ("osqp loop", osqp),
                                      ("lqi kernel", lqi)):  # fmt: skip
                start = time.perf_counter()
                results[label] = simulate(SYSTEM, controller, scenario)
                runs[label].append(time.perf_counter() - start)
            exact, approximate = results["active-set loop"], results["osqp loop"]
            if exact.fallbacks or approximate.fallbacks:
                raise SystemExit(f"fallbacks: {exact.fallbacks}, {approximate.fallbacks}")
            difference = max(difference, float(np.abs(exact.velocity - approximate.velocity).max()))
            programmes, osqp_times = _programmes(mpc, scenario)
            active_times, steps = _active_set_times(mpc, programmes)
            solves["osqp"].extend(osqp_times)
            solves["active-set"].extend(active_times)
        print(f"\n{name}, mpc+aw, {scenario.samples} samples, {options.rounds} rounds "
              f"(load {os.getloadavg()[0]:.2f})")  # fmt: skip
        for label, values in runs.items():
            print(
                f"  {label:16s} {np.median(values):7.3f} s  ({min(values):.3f}-{max(values):.3f})"
            )
        middle = {label: float(np.median(values)) for label, values in runs.items()}
        loop = middle["active-set loop"]
        print(f"  active-set loop / lqi kernel: {loop / middle['lqi kernel']:.1f}x;"
              f" osqp loop / active-set loop: {middle['osqp loop'] / loop:.1f}x;"
              f" largest |dv| between them {difference:.1e} m/s")  # fmt: skip
        count = programmes[0].shape[0]
        print(f"  per solve, {count} binding samples a round:")
        print(_per_solve("OSQP (its own time)", np.array(solves["osqp"])))
        print(_per_solve("active set (compiled)", np.array(solves["active-set"])))
        ratio = np.median(solves["osqp"]) / np.median(solves["active-set"])
        tail = np.percentile(solves["osqp"], 99) / np.percentile(solves["active-set"], 99)
        print(f"  OSQP / active set: median {ratio:.1f}x, p99 {tail:.1f}x; active-set steps "
              f"median {np.median(steps):.0f}, p99 {np.percentile(steps, 99):.0f}, "
              f"worst {steps.max()} (cap {mpc.step_cap})")  # fmt: skip
        accuracy = _accuracy(mpc, programmes)
        print("  against bounded least squares (200 programmes): " + "; ".join(
            f"{key} {value:.1e}" for key, value in accuracy.items()))  # fmt: skip


if __name__ == "__main__":
    main()
