"""Where the thesis study's Monte Carlo rankings spend their time, and the floor OSQP sets.

Run by hand: ``python benchmarks/study_floor.py [--samples N]``. Evaluates, in this one
process and one thread, every run of the four rankings ``smismo reproduce`` computes (the
ideal axis and the real axis, horizontal and vertical, 16 draws each by default, every
controller with anti-windup where it applies) through the study's own
:func:`~smismo.study.robustness.evaluate_runs`, a controller's runs at a time, and
reports per ranking and controller:

- the wall time of the controller's runs [s] (its design included);
- for the predictive controllers, OSQP's own solve time summed over every solve (the
  ``solve_time`` OSQP reports) and the wall time of the solves as the session calls them
  (:meth:`~smismo.control.mpc.PredictiveSession.solve`).

OSQP's own time is the floor of any loop that calls it for these programmes: divided by
the cores, it is the least time the rankings can take, whatever the rest costs.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

from smismo.control.mpc import PredictiveSession
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.study.real_axis import axis_ranking_definition
from smismo.study.robustness import StudyDefinition, evaluate_runs
from smismo.thesis.monte_carlo import ranking_definition
from smismo.thesis.outline import RANKING_SAMPLES

_SOLVES: dict[str, float] = {"own": 0.0, "wall": 0.0, "count": 0.0}


def _timed_solve(solve: Callable[..., bool]) -> Callable[..., bool]:
    """``PredictiveSession.solve``, adding its wall time and OSQP's own to :data:`_SOLVES`."""

    def timed(session: PredictiveSession, **options: bool) -> bool:
        start = time.perf_counter()
        try:
            return solve(session, **options)
        finally:
            _SOLVES["wall"] += time.perf_counter() - start
            _SOLVES["own"] += session.solve_times[-1] if session.solve_times else 0.0
            _SOLVES["count"] += 1

    return timed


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
    options = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    PredictiveSession.solve = _timed_solve(PredictiveSession.solve)  # type: ignore[method-assign]
    totals: dict[str, float] = {"runs": 0.0, "predictive": 0.0, "own": 0.0, "wall": 0.0}
    print(f"{'ranking':<22}{'controller':<10}{'runs':>6}{'wall [s]':>10}"
          f"{'solves':>8}{'OSQP own [s]':>14}{'solve calls [s]':>17}")  # fmt: skip
    for label, definition in _definitions(options.samples).items():
        count = len(definition.controllers)
        for position, name in enumerate(definition.controllers):
            indices = list(range(position, definition.size, count))
            before = dict(_SOLVES)
            start = time.perf_counter()
            evaluate_runs(definition, indices)
            wall = time.perf_counter() - start
            own, calls = _SOLVES["own"] - before["own"], _SOLVES["wall"] - before["wall"]
            solves = int(_SOLVES["count"] - before["count"])
            totals["runs"] += wall
            line = f"{label:<22}{name:<10}{len(indices):>6}{wall:>10.2f}"
            if solves:
                totals["predictive"] += wall
                totals["own"] += own
                totals["wall"] += calls
                line += f"{solves:>8}{own:>14.2f}{calls:>17.2f}"
            print(line)
    cores = os.cpu_count() or 1
    print(
        f"all rankings, one thread: {totals['runs']:.1f} s, of which the predictive "
        f"controllers' runs {totals['predictive']:.1f} s, their solves {totals['wall']:.1f} s, "
        f"OSQP's own solve time {totals['own']:.1f} s"
    )
    print(
        f"floor on {cores} cores: OSQP's own time / {cores} = {totals['own'] / cores:.1f} s; "
        f"all the runs / {cores} = {totals['runs'] / cores:.1f} s"
    )
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
