"""Where the thesis study's Monte Carlo rankings spend their time, and their programmes.

Run by hand: ``python benchmarks/study_floor.py [--samples N] [--qp-solver osqp]``.
Evaluates, in this one process and one thread, every run of the four rankings ``smismo
reproduce`` computes (the ideal axis and the real axis, horizontal and vertical, 16 draws
each by default, every controller with anti-windup where it applies) through the study's
own :func:`~smismo.study.robustness.evaluate_runs`, a controller's runs at a time, and
reports per ranking and controller:

- the wall time of the controller's runs [s] (its design included);
- for the predictive controllers, the programmes solved, the fallbacks to the clipped
  LQI (a solve that did not reach the optimum) and, with OSQP, OSQP's own solve time
  summed over every solve (the ``solve_time`` it reports): the floor of any loop that
  calls it.

The predictive controllers solve with their default, the exact active-set solver, or with
``--qp-solver osqp``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import time
from typing import Any

from smismo.control.mpc import QP_SOLVERS, PredictiveController, PredictiveSession, QpSolver
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.study.real_axis import axis_ranking_definition
from smismo.study.robustness import StudyDefinition, evaluate_runs
from smismo.thesis.monte_carlo import ranking_definition
from smismo.thesis.outline import RANKING_SAMPLES

_SOLVES: dict[str, float] = {"own": 0.0, "count": 0.0, "fallbacks": 0.0}


def _counting(run: Any) -> Any:
    """``run_predictive``, adding each run's solves, fallbacks and OSQP's own time."""

    def counted(session: PredictiveSession, inputs: Any) -> int:
        done = run(session, inputs)
        _SOLVES["count"] += len(session.iterations)
        _SOLVES["fallbacks"] += session.fallbacks
        _SOLVES["own"] += sum(session.solve_times) if session.predictive.qp_solver == "osqp" else 0
        return int(done)

    return counted


def _solved_by(qp_solver: QpSolver) -> None:
    """Every predictive controller's session from now on solves with ``qp_solver``."""
    session = PredictiveController.session

    def swapped(self: PredictiveController, *arguments: Any) -> PredictiveSession:
        return session(self.with_solver(qp_solver), *arguments)

    PredictiveController.session = swapped  # type: ignore[method-assign,assignment]


def _definitions(samples: int) -> dict[str, StudyDefinition]:
    """The four rankings of the thesis study, as ``run_thesis_study`` defines them."""
    system, condition = SystemParameters(), OperatingCondition()
    definitions = {}
    for mounting in ("horizontal", "vertical"):
        scenario = preset(f"thesis-{mounting}")
        definitions[mounting] = ranking_definition(system, condition, scenario, samples)
        definitions[f"real axis, {mounting}"] = axis_ranking_definition(
            system, condition, scenario, samples
        )
    return definitions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--samples", type=int, default=RANKING_SAMPLES, help="draws per ranking (16)"
    )
    parser.add_argument("--qp-solver", choices=QP_SOLVERS, default="active-set")
    options = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}; "
          f"programmes solved by {options.qp_solver}")  # fmt: skip
    runner = importlib.import_module("smismo.simulation.run")  # where simulate calls it
    vars(runner)["run_predictive"] = _counting(vars(runner)["run_predictive"])
    _solved_by(options.qp_solver)
    totals = {"runs": 0.0, "predictive": 0.0, "own": 0.0, "count": 0.0, "fallbacks": 0.0}
    print(f"{'ranking':<22}{'controller':<10}{'runs':>6}{'wall [s]':>10}"
          f"{'solves':>9}{'fallbacks':>11}{'OSQP own [s]':>14}")  # fmt: skip
    for label, definition in _definitions(options.samples).items():
        count = len(definition.controllers)
        for position, name in enumerate(definition.controllers):
            indices = list(range(position, definition.size, count))
            before = dict(_SOLVES)
            start = time.perf_counter()
            evaluate_runs(definition, indices)
            wall = time.perf_counter() - start
            change = {key: _SOLVES[key] - before[key] for key in _SOLVES}
            totals["runs"] += wall
            line = f"{label:<22}{name:<10}{len(indices):>6}{wall:>10.2f}"
            if change["count"]:
                totals["predictive"] += wall
                for key in ("own", "count", "fallbacks"):
                    totals[key] += change[key]
                line += f"{int(change['count']):>9}{int(change['fallbacks']):>11}"
                line += f"{change['own']:>14.2f}"
            print(line)
    cores = os.cpu_count() or 1
    print(
        f"all rankings, one thread: {totals['runs']:.1f} s, of which the predictive "
        f"controllers' runs {totals['predictive']:.1f} s; {int(totals['count'])} programmes "
        f"solved, {int(totals['fallbacks'])} fallbacks; OSQP's own solve time "
        f"{totals['own']:.1f} s"
    )
    print(f"all the runs / {cores} cores = {totals['runs'] / cores:.1f} s")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
