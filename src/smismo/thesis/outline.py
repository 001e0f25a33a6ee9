"""What the thesis study runs: its controllers, sweeps, draws and seeds, and scenarios.

Also :class:`Outcome`, a section's value or why it could not be computed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from smismo.control import catalogue
from smismo.errors import SmismoError
from smismo.scenario import Scenario, preset
from smismo.study.real_axis import on_a_real_axis

__all__ = [
    "AXIS_CONTROLLERS",
    "BASELINES",
    "BEYOND_CONTROLLERS",
    "CAPACITY_COMPARISON",
    "METERING_DRAWS",
    "METERING_SCENARIOS",
    "METERING_SEED",
    "NONLINEAR_CONTROLLERS",
    "QUICK_FREQUENCY_COUNT",
    "QUICK_POSITION_COUNT",
    "QUICK_RANKING_SAMPLES",
    "RANKING_SAMPLES",
    "RANKING_SEED",
    "SCHEDULING_COMPARISON",
    "THESIS_CONTROLLERS",
    "VELOCITIES",
    "Outcome",
    "attempt",
    "metering_names",
    "monte_carlo_scenarios",
    "thesis_scenarios",
]

VELOCITIES = (0.01, 0.03, 0.05)
"""Velocities of the thesis' mode figures [m/s]."""
QUICK_POSITION_COUNT = 50
"""Positions of the stroke sweeps with ``quick``."""
QUICK_FREQUENCY_COUNT = 200
"""Frequencies of the coupling analysis with ``quick``."""
THESIS_CONTROLLERS = catalogue.names(thesis=True)
"""The thesis' five controllers, compared on the linear model (its 7.8)."""
NONLINEAR_CONTROLLERS = catalogue.names(thesis=True, integral=True)
"""The controllers the thesis took to the nonlinear plant (its 7.9): those with integral
action, FSF-I, LQI and LQG-I."""
SCHEDULING_COMPARISON = tuple(
    name
    for scheduled in catalogue.names(scheduled=True)
    for name in (catalogue.entry(scheduled).base or scheduled, scheduled)
)
"""Mid-stroke designs against the scheduled ones on the full-stroke scenario: LQI, LQI-GS,
LQG-I, LQG-I-GS."""
BASELINES = SCHEDULING_COMPARISON[::2]
"""The thesis' controllers the ones beyond it are set against: the LQI and the LQG-I, on
which the scheduled and the predictive controllers are built."""
BEYOND_CONTROLLERS = catalogue.names(thesis=False, scheduled=False)
"""The controllers beyond the thesis run on its scenarios (with anti-windup where it
applies) and on the valve-capacity scenario: H-infinity and the predictive ones."""
CAPACITY_COMPARISON = (*BASELINES, *BEYOND_CONTROLLERS)
"""The controllers on the valve-capacity scenario."""
AXIS_CONTROLLERS = (*NONLINEAR_CONTROLLERS, *BEYOND_CONTROLLERS)
"""The controllers run on a real axis: the thesis' ones with integral action and those
beyond it, with anti-windup where it applies."""
RANKING_SAMPLES = 16
"""Monte Carlo draws per mounting of the ranking."""
QUICK_RANKING_SAMPLES = 2
"""The same with ``quick``."""
RANKING_SEED = 2020
METERING_SCENARIOS = ("horizontal", "vertical", "press-cycle")
"""The scenarios of the metering modes (the thesis' two and a press's work cycle); a quick
study runs the press cycle only."""
METERING_DRAWS = 8
"""Monte Carlo draws of the saving per scenario (1 with ``quick``)."""
METERING_SEED = 2016


@dataclass(frozen=True, slots=True)
class Outcome:
    """A value, or why it could not be computed."""

    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the value was computed."""
        return self.error is None


def attempt(function: Callable[[], Any]) -> Outcome:
    """``function()`` as an :class:`Outcome`, or the reason it raised a smismo error."""
    try:
        return Outcome(value=function())
    except SmismoError as error:
        return Outcome(error=" ".join(str(error).split()))


def thesis_scenarios(quick: bool) -> dict[str, Scenario]:
    """The thesis' three scenarios (10 s long with ``quick``)."""
    scenarios = {name: preset(f"thesis-{name}") for name in ("linear", "horizontal", "vertical")}
    if quick:
        scenarios = {name: dataclasses.replace(s, duration=10.0) for name, s in scenarios.items()}
    return scenarios


def metering_names(quick: bool) -> tuple[str, ...]:
    """The metering modes' scenarios: the press cycle alone with ``quick``."""
    return METERING_SCENARIOS[-1:] if quick else METERING_SCENARIOS


def monte_carlo_scenarios(scenarios: dict[str, Scenario], quick: bool) -> dict[str, Scenario]:
    """The real axis' scenarios (``axis-<name>``) and the metering modes' (``metering-<name>``).

    The thesis' ``scenarios`` on a real axis, and :data:`METERING_SCENARIOS` (at most
    10 s long with ``quick``).
    """
    extra = {f"axis-{name}": on_a_real_axis(scenarios[name]) for name in ("horizontal", "vertical")}
    for name in metering_names(quick):
        scenario = scenarios[name] if name in scenarios else preset(name)
        if quick:
            scenario = dataclasses.replace(scenario, duration=min(scenario.duration, 10.0))
        extra[f"metering-{name}"] = scenario
    return extra
