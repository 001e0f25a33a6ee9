"""Metering modes against the thesis' fixed 20 bar: the energy, the tracking, the switching.

A controller runs in one of three ways (:data:`MODE_CHOICES`):

- ``normal``: as the thesis runs it, the rod pressure held at the scenario's reference
  (20 bar) and each valve free to take either line;
- ``powered``: the powered modes only (extension, retraction: each valve kept on its
  mode's line) at the planned pressure (:class:`~smismo.control.metering_modes.PressurePlanner`);
- ``auto``: every mode, switched by the supervisor
  (:class:`~smismo.control.metering_modes.ModeSupervisor`), at the planned pressure.

:func:`mode_summary` measures a run with modes; :func:`saving` compares two runs' pump
energy.
"""

from __future__ import annotations

import math
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo.analysis.mode_ranges import MODES
from smismo.control import catalogue
from smismo.control.controller import Controller
from smismo.control.metered import MeteredController, metered_controller
from smismo.control.metering_modes import MODE_NAMES, ModeSupervisor, PressurePlanner
from smismo.control.synthesis import Domain
from smismo.errors import ParameterError
from smismo.metrics import (
    EnergyBalance,
    Switching,
    energy_balance,
    energy_by_mode,
    line_volumes,
    rmse,
    switching,
    valve_flows,
)
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario
from smismo.simulation import SimulationResult, simulate
from smismo.study.uncertainty import UncertainParameters, apply, default_uncertainty
from smismo.study.workers import RunsStoppedError, completed, stop_requested

__all__ = [
    "MODE_CHOICES",
    "ModeSummary",
    "QueuedSavings",
    "SavingStudy",
    "build_metered",
    "mode_summary",
    "saving",
    "saving_study",
]

MODE_CHOICES = ("normal", "powered", "auto")
"""How a controller may run: as the thesis, in the powered modes, or switching all."""
_SUFFIX = {"powered": "-powered", "auto": "-modes"}
_DIRECTIONS = np.array([MODES[name].direction for name in MODE_NAMES] + [0])
"""Each mode code's direction of motion; the last, 0, for the code -1 (no mode)."""


def build_metered(
    name: str,
    system: SystemParameters,
    condition: OperatingCondition,
    scenario: Scenario,
    modes: str,
    *,
    domain: Domain = "discrete",
    anti_windup: bool = False,
    planner: PressurePlanner | None = None,
) -> MeteredController:
    """Controller ``name`` designed per mode for ``scenario`` (``modes``: powered or auto).

    On the scenario's mounting of ``system``, at its sample time and tracking time.
    """
    if modes not in _SUFFIX:
        raise ParameterError(f"modes {modes!r}: allowed {', '.join(_SUFFIX)} (normal: no modes)")
    supervisor = ModeSupervisor() if modes == "auto" else ModeSupervisor(modes=())
    return metered_controller(
        name, system.with_mounting(vertical=scenario.vertical), condition,
        sample_time=scenario.sample_time, domain=domain, anti_windup=anti_windup,
        tracking_time=scenario.tracking_time, planner=planner, supervisor=supervisor,
        suffix=_SUFFIX[modes],
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class ModeSummary:
    """The metering picture of one run with modes (SI units).

    Attributes
    ----------
    label : str
        The controller's label.
    time_in_mode : dict of str to float
        [s] per mode used.
    energy : dict of str to EnergyBalance
        [J] per mode used (they add up to the run's).
    total : EnergyBalance
        The run's [J].
    volumes : dict of str to float
        :data:`smismo.metrics.LINE_VOLUMES` of the run [m^3].
    switching : Switching
    lowest_absolute_pressure : float
        The lowest chamber pressure of the run, absolute [Pa].
    residual_share : float
        The largest of the run's and each mode's balance residual, as a share of the
        run's pump energy [-].
    """

    label: str
    time_in_mode: dict[str, float]
    energy: dict[str, EnergyBalance]
    total: EnergyBalance
    volumes: dict[str, float]
    switching: Switching
    lowest_absolute_pressure: float
    residual_share: float


def mode_summary(result: SimulationResult, baseline: SimulationResult | None = None) -> ModeSummary:
    """:class:`ModeSummary` of a run whose controller switched modes.

    ``baseline``: the same scenario run without modes, whose velocity error is measured
    at the same switches.
    """
    if result.mode is None:
        raise ParameterError(f"{result.label} ran without metering modes: no mode summary")
    done = slice(0, result.completed)
    constants = result.plant_constants() if result.scenario.axis.valves.active else None
    time, state, openings = result.time[done], result.state[done], result.openings[done]
    force, mode = result.external_force[done], result.mode[done]
    line = None if result.supply_pressure is None else result.supply_pressure[done]
    total = energy_balance(result.system, time, state, openings, force, constants, line)
    by_mode = energy_by_mode(result.system, time, state, openings, force, mode, MODE_NAMES,
                             constants, line)  # fmt: skip
    pump = total.pump if total.pump > 0 else math.nan
    residuals = [abs(total.residual)] + [abs(e.residual) for e in by_mode.values()]
    step = result.scenario.sample_time
    codes, counts = np.unique(mode, return_counts=True)
    return ModeSummary(
        label=result.label,
        time_in_mode={
            MODE_NAMES[c]: float(n * step) for c, n in zip(codes, counts, strict=True) if c >= 0
        },
        energy=by_mode,
        total=total,
        volumes=line_volumes(result.system, time, state, openings, constants, line),
        switching=switching(
            time,
            mode,
            result.command[done],
            result.velocity[done],
            result.velocity_reference[done],
            baseline_velocity=None if baseline is None else baseline.velocity[done],
            flows=valve_flows(result.system, state, openings, constants, line),
            directions=_DIRECTIONS[mode],
        ),
        lowest_absolute_pressure=result.lowest_pressure + result.system.fluid.atmospheric_pressure,
        residual_share=max(residuals) / pump,
    )


def saving(result: SimulationResult, baseline: SimulationResult) -> float:
    """The pump energy ``result`` saves against ``baseline`` [-] (0.2: 20 % less).

    NaN where either run diverged (its energy covers only part of the scenario).
    """
    if result.diverged or baseline.diverged:
        return math.nan
    ours, theirs = _pump(result), _pump(baseline)
    return 1.0 - ours / theirs if theirs > 0 else math.nan


def _pump(run: SimulationResult) -> float:
    """The pump energy of a run [J] (over its completed samples)."""
    done = slice(0, run.completed)
    constants = run.plant_constants() if run.scenario.axis.valves.active else None
    line = None if run.supply_pressure is None else run.supply_pressure[done]
    return energy_balance(
        run.system, run.time[done], run.state[done], run.openings[done],
        run.external_force[done], constants, line,
    ).pump  # fmt: skip


@dataclass(frozen=True, slots=True)
class SavingStudy:
    """The saving of metering modes over drawn plants (a Monte Carlo).

    Attributes
    ----------
    label : str
        The controller with modes.
    saving : ndarray, shape (D,)
        Per draw, the pump energy saved against the same controller without modes [-].
    rmse_ratio : ndarray, shape (D,)
        Per draw, velocity RMSE with modes over without [-].
    lowest_absolute_pressure : ndarray, shape (D,)
        Per draw, the lowest chamber pressure with modes, absolute [Pa].
    residual_share : ndarray, shape (D,)
        Per draw, the largest energy balance residual (run or mode) per pump energy [-].
    """

    label: str
    saving: NDArray[np.float64]
    rmse_ratio: NDArray[np.float64]
    lowest_absolute_pressure: NDArray[np.float64]
    residual_share: NDArray[np.float64]

    def interval(self, values: NDArray[np.float64] | None = None) -> tuple[float, float, float]:
        """Mean and the 2.5 and 97.5 % points of the draws (of the saving by default).

        Over the draws where both runs finished (NaN if none did).
        """
        data = self.saving if values is None else values
        data = data[np.isfinite(data)]
        if data.size == 0:
            return math.nan, math.nan, math.nan
        low, high = np.percentile(data, [2.5, 97.5])
        return float(np.mean(data)), float(low), float(high)


def _saving_draw(
    normal: Controller,
    metered: MeteredController,
    drawn_system: SystemParameters,
    drawn: Scenario,
    seed: tuple[int, int],
) -> tuple[float, float, float, float]:
    """One draw of :func:`saving_study`, both controllers run on the same noise.

    Returns the saving [-], the RMSE ratio [-], the lowest absolute pressure [Pa] and
    the residual share [-].
    """
    runs = []
    for controller in (normal, metered):
        if stop_requested():  # a worker of a pool that was stopped
            raise RunsStoppedError(f"draw {seed[1]} stopped")
        runs.append(simulate(drawn_system, controller, drawn, seed=seed))
    summary = mode_summary(runs[1])
    errors = [math.nan if r.diverged else rmse(r.velocity, r.velocity_reference) for r in runs]
    return (
        saving(runs[1], runs[0]),
        errors[1] / errors[0] if errors[0] > 0 else math.nan,
        summary.lowest_absolute_pressure,
        summary.residual_share,
    )


_Draw = tuple[Controller, MeteredController, SystemParameters, Scenario, tuple[int, int]]
"""The arguments of :func:`_saving_draw`."""


def _submitted(executor: Executor, task: _Draw) -> Future[tuple[float, float, float, float]] | None:
    """The draw's future on ``executor``, or None if its workers were lost already."""
    try:
        return executor.submit(_saving_draw, *task)
    except BrokenProcessPool:
        return None


def _result_or_here(
    future: Future[tuple[float, float, float, float]] | None,
    task: _Draw,
    executor: Executor | None,
) -> tuple[float, float, float, float]:
    """A draw's row from its worker on ``executor``, or computed here if it was lost."""
    try:
        if future is not None and executor is not None:
            return next(completed([future], executor)).result()  # sees a silent break too
    except BrokenProcessPool:
        pass
    return _saving_draw(*task)


def saving_study(
    system: SystemParameters,
    condition: OperatingCondition,
    scenario: Scenario,
    draws: int,
    seed: int,
    *,
    name: str = "lqi",
    anti_windup: bool = True,
    space: UncertainParameters | None = None,
    executor: Executor | None = None,
) -> SavingStudy:
    """Run ``name`` with and without metering modes on ``draws`` drawn plants.

    Both controllers are designed once on the nominal ``system``; each draw puts the
    drawn parameters of ``space`` (:func:`~smismo.study.uncertainty.default_uncertainty`
    by default) into the plant and scenario and runs both on the same noise (the seed
    sequence ``(seed, draw)``). The draws run on ``executor`` (worker processes, say)
    where one is given, else here; a draw whose worker was lost runs here. The result is
    the same.
    """
    return QueuedSavings(
        system, condition, scenario, draws, seed, name=name, anti_windup=anti_windup,
        space=space, executor=executor,
    ).finish()  # fmt: skip


class QueuedSavings:
    """A :func:`saving_study` whose draws wait on a pool while the caller goes on.

    The constructor designs the two controllers, draws the plants and hands every draw
    to ``executor`` at once (the arguments are :func:`saving_study`'s); :meth:`finish`
    collects them (a draw whose worker was lost, or every draw without an executor, is
    run here) and :meth:`close` withdraws the draws no worker has taken yet.
    """

    def __init__(
        self,
        system: SystemParameters,
        condition: OperatingCondition,
        scenario: Scenario,
        draws: int,
        seed: int,
        *,
        name: str = "lqi",
        anti_windup: bool = True,
        space: UncertainParameters | None = None,
        executor: Executor | None = None,
    ) -> None:
        if draws < 1:
            raise ParameterError(f"draws = {draws} is out of range: allowed 1 or more")
        space = default_uncertainty() if space is None else space
        normal = catalogue.build(
            name, system.with_mounting(vertical=scenario.vertical), condition,
            sample_time=scenario.sample_time, anti_windup=anti_windup,
            tracking_time=scenario.tracking_time,
        )  # fmt: skip
        metered = build_metered(name, system, condition, scenario, "auto", anti_windup=anti_windup)
        generator = np.random.default_rng(seed)
        drawn = [apply(space.sample(generator), system, scenario) for _ in range(draws)]
        self._label = metered.label
        self._tasks: list[_Draw] = [
            (normal, metered, drawn_system, run, (seed, draw))
            for draw, (drawn_system, run) in enumerate(drawn)
        ]
        self._executor = executor
        self._futures = (
            [None] * len(self._tasks)
            if executor is None
            else [_submitted(executor, task) for task in self._tasks]
        )

    def finish(self) -> SavingStudy:
        """Every draw's result (computed here where it has no worker)."""
        try:
            rows = [
                _result_or_here(future, task, self._executor)
                for future, task in zip(self._futures, self._tasks, strict=True)
            ]
        finally:  # on an error, the draws no worker has taken yet are withdrawn
            self.close()
        columns = zip(*rows, strict=True)
        return SavingStudy(self._label, *(np.array(column) for column in columns))

    def close(self) -> None:
        """Withdraw the draws no worker has taken yet."""
        for future in self._futures:
            if future is not None:
                future.cancel()

    def __enter__(self) -> QueuedSavings:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
