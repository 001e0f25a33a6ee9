"""The thesis study's Monte Carlos: the controller rankings and the metering draws.

:func:`queue_monte_carlos` sets them up first, on one pool of worker processes that
computes them while the study's own process computes the other sections;
:func:`finished` waits for one.
"""

from __future__ import annotations

import contextlib
import functools
import tempfile
from collections.abc import Callable

from smismo.control import catalogue
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario
from smismo.study.pools import WorkerPools
from smismo.study.queue import QueuedStudy
from smismo.study.real_axis import axis_ranking_definition
from smismo.study.robustness import StudyDefinition
from smismo.study.savings import QueuedSavings, SavingStudy, saving_study
from smismo.study.summary import StudyTable, load_table
from smismo.study.uncertainty import default_uncertainty
from smismo.thesis.outline import (
    METERING_DRAWS,
    METERING_SEED,
    RANKING_SEED,
    Outcome,
    attempt,
    metering_names,
)

__all__ = ["finished", "queue_monte_carlos", "ranking_definition"]


def ranking_definition(
    system: SystemParameters, condition: OperatingCondition, scenario: Scenario, samples: int
) -> StudyDefinition:
    """The Monte Carlo study that ranks every controller (anti-windup where it applies)."""
    return StudyDefinition(
        kind="montecarlo",
        controllers=catalogue.names(),
        samples=samples,
        seed=RANKING_SEED,
        uncertainty=default_uncertainty(),
        scenario=scenario,
        system=system,
        condition=condition,
        anti_windup=True,
    )


def queue_monte_carlos(
    system: SystemParameters,
    condition: OperatingCondition,
    scenarios: dict[str, Scenario],
    samples: int,
    quick: bool,
    pools: WorkerPools | None,
    stack: contextlib.ExitStack,
) -> dict[str, Outcome]:
    """The study's Monte Carlos queued on ``pools``; each an :class:`Outcome` of its result.

    On ``scenarios`` (the thesis' and those of
    :func:`~smismo.thesis.outline.monte_carlo_scenarios`): the rankings of the ideal axis
    (``horizontal``, ``vertical``: every controller) and of the real axis (``axis-<name>``:
    a quick study's without the predictive ones), and the metering modes' saving studies
    (``metering-<name>``). Each value is a function giving the result (:func:`finished`
    calls it): with ``pools``, the :class:`~smismo.study.queue.QueuedStudy` (in a
    temporary folder) or :class:`~smismo.study.savings.QueuedSavings` set up now, closed
    (its folder removed) with ``stack``, or the reason one could not be set up; without,
    the Monte Carlo computed here when it is called, as a quick study does.
    """
    ranked = tuple(n for n in catalogue.names() if not (quick and catalogue.entry(n).predictive))
    draws = 1 if quick else METERING_DRAWS

    def ranking(define: Callable[[], StudyDefinition]) -> Callable[[], StudyTable]:
        if pools is None:
            return functools.partial(_ranking_here, define)
        folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="smismo-ranking-"))
        queued = QueuedStudy(define(), folder, pools.current())
        stack.callback(queued.close)
        return lambda: load_table(queued.finish().results)

    def savings(scenario: Scenario) -> Callable[[], SavingStudy]:
        if pools is None:
            return functools.partial(
                saving_study, system, condition, scenario, draws, METERING_SEED
            )
        queued = QueuedSavings(
            system, condition, scenario, draws, METERING_SEED, executor=pools.current()
        )
        stack.callback(queued.close)
        return queued.finish

    queued = {
        name: attempt(
            functools.partial(
                ranking,
                functools.partial(ranking_definition, system, condition, scenarios[name], samples),
            )
        )
        for name in ("horizontal", "vertical")
    }
    for name in ("horizontal", "vertical"):
        queued[f"axis-{name}"] = attempt(
            functools.partial(
                ranking,
                functools.partial(
                    axis_ranking_definition, system, condition, scenarios[name], samples,
                    ranked,
                ),
            )
        )  # fmt: skip
    for name in metering_names(quick):
        queued[f"metering-{name}"] = attempt(
            functools.partial(savings, scenarios[f"metering-{name}"])
        )
    return queued


def _ranking_here(define: Callable[[], StudyDefinition]) -> StudyTable:
    """A ranking study's table, computed here (serially) in a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="smismo-ranking-") as folder:
        return load_table(QueuedStudy(define(), folder, None, serial=True).finish().results)


def finished(queued: Outcome) -> Outcome:
    """A queued Monte Carlo's result (:func:`queue_monte_carlos`), or why there is none."""
    if not queued.ok:
        return queued
    return attempt(queued.value)
