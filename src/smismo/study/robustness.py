"""Robustness studies: Monte Carlo and one-at-a-time sensitivity over uncertain parameters.

A :class:`StudyDefinition` fixes everything: the nominal system and its linearisation point
(where the controllers are designed, once), the scenario, the controllers, the uncertain
parameters and the seed. Its runs are numbered; run ``i`` is a pure function of the
definition and ``i`` (its parameters come from
``numpy.random.default_rng([seed, sample, ...])``, its noise from the counter-based key of
such a seed, :mod:`smismo._noise`), so any engine, in any order and any batch, computes
the same row for it.

- Monte Carlo: ``samples`` draws of all uncertain parameters; every controller runs every
  draw (paired: the same plant and the same noise), run ``i`` = draw ``i // controllers``.
- Sensitivity: each uncertain parameter alone over ``levels`` evenly spaced values of its
  range, the others nominal, the same noise for every run.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from smismo.config import Configuration, dumps_config
from smismo.control import catalogue
from smismo.control.controller import Controller
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError, SmismoError
from smismo.export.files import ControllerSource
from smismo.metrics import EnergyBalance, StepMetrics, step_metrics
from smismo.params import OperatingCondition, SystemParameters
from smismo.plant import POWER_FLOWS
from smismo.scenario import AxisEffects, Scenario, dumps_scenario
from smismo.simulation import simulate, simulate_batch
from smismo.simulation.batch import BatchResult
from smismo.simulation.setup import STATUSES
from smismo.study.comparison import build_controller, summarise
from smismo.study.uncertainty import (
    AXIS_PARAMETERS,
    PARAMETERS,
    UncertainParameters,
    apply,
    apply_to_axis,
    apply_to_system,
    check_axis_draws,
    uncertainty_to_document,
)
from smismo.study.workers import RunsStoppedError

__all__ = [
    "ENERGIES",
    "MAX_RUNS",
    "METRICS",
    "STATUSES",
    "SUPPLY_METRICS",
    "RunSpec",
    "StudyDefinition",
    "evaluate_runs",
    "run_plants",
]

Kind = Literal["montecarlo", "sensitivity"]
MAX_RUNS = 10_000_000
"""The most runs a study may have."""
ENERGIES = (*POWER_FLOWS, "kinetic_energy", "residual")
"""The energy columns (``energy_<name>`` [J]): the integrated power flows, the kinetic
energy gained and what the balance leaves over (:class:`~smismo.metrics.EnergyBalance`)."""

METRICS = (
    "velocity_rmse",
    "rod_pressure_rmse",
    "saturation_time",
    "settling_time",
    "rise_time",
    "time_constant",
    "overshoot",
    "undershoot",
    "steady_state_error",
    "lowest_pressure",
    "highest_pressure",
    *(f"energy_{name}" for name in ENERGIES),
)
"""Metric columns of a study's table (SI units: m/s, Pa, s, %, J)."""
SUPPLY_METRICS = ("energy_shaft", "energy_supplied", "energy_relief", "supply_residual")
"""The columns a study on a supply of its own adds [J]: into the pump's shaft, out of the
pump into the line, through the relief valve, and what the machine's balance leaves over
(:class:`~smismo.simulation.result.MachineEnergy`: ``shaft``, ``hydraulic``,
``relief_loss``, ``residual``)."""
METRIC_UNITS = {
    "velocity_rmse": "m/s",
    "rod_pressure_rmse": "Pa",
    "saturation_time": "s",
    "settling_time": "s",
    "rise_time": "s",
    "time_constant": "s",
    "overshoot": "%",
    "undershoot": "%",
    "steady_state_error": "%",
    "lowest_pressure": "Pa",
    "highest_pressure": "Pa",
    **{f"energy_{name}": "J" for name in ENERGIES},
    **{name: "J" for name in SUPPLY_METRICS},
}
"""Unit of each metric column."""


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a study.

    Attributes
    ----------
    index : int
        Run number, from 0.
    controller : str
    sample : int
        Draw (Monte Carlo) or level (sensitivity) number.
    varied : str
        The parameter varied alone (sensitivity), ``""`` for Monte Carlo.
    values : dict of str to float
        Uncertain parameters of this run (SI units).
    noise_seed : tuple of int
        Entropy of the run's noise generator.
    """

    index: int
    controller: str
    sample: int
    varied: str
    values: dict[str, float]
    noise_seed: tuple[int, ...]


@dataclass(frozen=True, kw_only=True, slots=True)
class StudyDefinition:
    """Everything a robustness study depends on (see the module notes).

    Attributes
    ----------
    kind : {"montecarlo", "sensitivity"}
    controllers : tuple of str
    samples : int
        Monte Carlo draws, or sensitivity levels per parameter.
    seed : int
    uncertainty : UncertainParameters
    scenario : Scenario
    system : SystemParameters
        The nominal system.
    condition : OperatingCondition
        The linearisation point.
    anti_windup : bool
    files : tuple of ControllerSource
        Exported controllers, studied as they are; each named in ``controllers`` by its
        label (``file:<name>``), its text part of the definition.
    """

    kind: Kind
    controllers: tuple[str, ...]
    samples: int
    seed: int
    uncertainty: UncertainParameters
    scenario: Scenario
    system: SystemParameters = field(default_factory=SystemParameters)
    condition: OperatingCondition = field(default_factory=OperatingCondition)
    anti_windup: bool = False
    files: tuple[ControllerSource, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("montecarlo", "sensitivity"):
            raise ParameterError(f"study kind {self.kind!r}: allowed montecarlo, sensitivity")
        if not self.controllers:
            raise ParameterError("no controllers to study")
        labels = [source.label for source in self.files]
        if len(set(labels)) != len(labels):
            raise ParameterError(f"controller files share a label: {', '.join(labels)}")
        for name in self.controllers:
            if name not in labels:
                catalogue.entry(name)  # raises for a name the catalogue does not have
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ParameterError(
                f"samples N = {self.samples!r} is out of range: allowed [1, inf) integers"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed = {self.seed!r} is out of range: allowed [0, inf) integers")
        if self.kind == "sensitivity" and not self.uncertainty.names:
            raise ParameterError("a sensitivity study needs at least one uncertain parameter")
        if self.size > MAX_RUNS:
            raise ParameterError(
                f"samples N = {self.samples:,} make {self.size:,} runs: allowed at most "
                f"{MAX_RUNS:,} runs"
            )
        check_axis_draws(self.uncertainty, self.scenario)

    @property
    def size(self) -> int:
        """Number of runs."""
        per_controller = (
            self.samples
            if self.kind == "montecarlo"
            else self.samples * len(self.uncertainty.names)
        )
        return per_controller * len(self.controllers)

    def identity(self, index: int) -> tuple[str, int, str]:
        """Run ``index``'s controller, sample and varied parameter (without drawing it)."""
        draw, controller = divmod(index, len(self.controllers))
        name = self.controllers[controller]
        if self.kind == "montecarlo":
            return name, draw, ""
        parameter, level = divmod(draw, self.samples)
        return name, level, self.uncertainty.names[parameter]

    def run(self, index: int) -> RunSpec:
        """Run ``index`` (a pure function of the definition and the index)."""
        if not 0 <= index < self.size:
            raise ParameterError(f"run {index} is out of range: allowed [0, {self.size})")
        controllers = len(self.controllers)
        draw, controller = divmod(index, controllers)
        name = self.controllers[controller]
        if self.kind == "montecarlo":
            values = self.uncertainty.sample(np.random.default_rng([self.seed, draw, 0]))
            return RunSpec(index, name, draw, "", values, (self.seed, draw, 1))
        parameter, level = divmod(draw, self.samples)
        varied, distribution = self.uncertainty.items()[parameter]
        values = self.uncertainty.nominal()
        values[varied] = float(distribution.levels(self.samples)[level])
        return RunSpec(index, name, level, varied, values, (self.seed, 0, 1))

    def document(self) -> dict[str, Any]:
        """The definition as plain data (written to ``study.json``)."""
        return {
            "kind": self.kind,
            "controllers": list(self.controllers),
            "samples": self.samples,
            "seed": self.seed,
            "anti_windup": self.anti_windup,
            "uncertainty": uncertainty_to_document(self.uncertainty),
            "scenario": dumps_scenario(self.scenario),
            "configuration": dumps_config(
                Configuration(system=self.system, operating_point=self.condition)
            ),
            **({"controller_files": [f.document() for f in self.files]} if self.files else {}),
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`document`: two studies with the same one give the same table."""
        return hashlib.sha256(json.dumps(self.document(), sort_keys=True).encode()).hexdigest()

    def columns(self) -> list[str]:
        """Header of the study's table, units in brackets."""
        parameters = [f"{name} [{PARAMETERS[name][0]}]" for name in self.uncertainty.names]
        metrics = [f"{name} [{METRIC_UNITS[name]}]" for name in self.metrics()]
        return ["run", "controller", "sample", "varied", *parameters, "status", *metrics]

    def metrics(self) -> tuple[str, ...]:
        """The metric columns: :data:`METRICS`, with :data:`SUPPLY_METRICS` on a supply."""
        return (*METRICS, *SUPPLY_METRICS) if self.system.supply.dynamic else METRICS


@lru_cache(maxsize=64)
def _controller(definition: StudyDefinition, name: str) -> Controller:
    """The controller ``name`` designed at the nominal linearisation point (once per process).

    A controller file's label gives the file's controller.
    """
    for source in definition.files:
        if source.label == name:
            return source.build()
    return build_controller(
        name,
        definition.system,
        definition.condition,
        definition.scenario,
        anti_windup=definition.anti_windup,
    )


def _row(
    spec: RunSpec,
    status: str,
    metrics: dict[str, float],
    names: Sequence[str],
    columns: Sequence[str],
) -> list[Any]:
    return [
        spec.index,
        spec.controller,
        spec.sample,
        spec.varied,
        *(spec.values[name] for name in names),
        status,
        *(metrics.get(m, math.nan) for m in columns),
    ]


def evaluate_runs(
    definition: StudyDefinition,
    indices: Sequence[int],
    stop: Callable[[], bool] | None = None,
) -> list[list[Any]]:
    """Simulate the runs ``indices`` and return their table rows.

    Linear controllers run in the batch kernel (:func:`smismo.simulation.simulate_batch`),
    the others one by one (:func:`smismo.simulation.simulate`: predictive ones in the
    compiled predictive loop, compiled C step by step), and every controller one by one
    on a supply of its own (the machine's kernel; the batch kernel has the constant
    source only). Rows follow
    :meth:`StudyDefinition.columns`; the status is ``ok``, ``diverged`` (the state stopped
    being finite; its metrics are NaN) or ``unreachable`` (the run's plant cannot hold the
    scenario's starting point).

    ``stop``, where given, is asked before each controller's batch and each run
    simulated alone: once it is true, :class:`~smismo.study.workers.RunsStoppedError` is raised.
    """
    specs = [definition.run(int(i)) for i in indices]
    names = definition.uncertainty.names
    rows: dict[int, list[Any]] = {}

    def go_on() -> None:
        if stop is not None and stop():
            raise RunsStoppedError(f"stopped with {len(rows)} of {len(specs)} runs computed")

    for controller_name in definition.controllers:
        group = [spec for spec in specs if spec.controller == controller_name]
        if not group:
            continue
        go_on()
        controller = _controller(definition, controller_name)
        if isinstance(controller, Realisation) and not definition.system.supply.dynamic:
            for spec, status, metrics in run_plants(definition, controller, group):
                rows[spec.index] = _row(spec, status, metrics, names, definition.metrics())
        else:
            for spec in group:
                go_on()
                status, metrics = _simulate_one(definition, controller, spec)
                rows[spec.index] = _row(spec, status, metrics, names, definition.metrics())
    return [rows[spec.index] for spec in specs]


def _simulate_one(
    definition: StudyDefinition, controller: Controller, spec: RunSpec
) -> tuple[str, dict[str, float]]:
    """One run of a controller that is not a realisation (``simulate``): status, metrics.

    The same plant, start and noise as the batch kernel's runs (``simulate`` builds them
    from the run's system and scenario and its noise seed).
    """
    try:
        system, scenario = apply(spec.values, definition.system, definition.scenario)
        result = simulate(system, controller, scenario, seed=spec.noise_seed)
    except SmismoError:
        return "unreachable", {}
    status, _ = result.status
    if status in ("diverged", "unreachable"):
        return status, {}
    summary = summarise(result)
    metrics = {
        "velocity_rmse": summary.velocity_rmse,
        "rod_pressure_rmse": summary.rod_pressure_rmse,
        "saturation_time": summary.saturation_time,
        "lowest_pressure": result.lowest_pressure,
        "highest_pressure": result.highest_pressure,
        **{f"energy_{name}": value for name, value in _energy_columns(summary.energy).items()},
    }
    if scenario.measured_step is not None:
        metrics.update(_step_columns(summary.step))
    if result.supply_energy is not None:
        line = result.supply_energy
        metrics.update(energy_shaft=line.shaft, energy_supplied=line.hydraulic,
                       energy_relief=line.relief_loss, supply_residual=line.residual)  # fmt: skip
    return status, metrics


def _energy_columns(energy: EnergyBalance) -> dict[str, float]:
    """The energy columns of a run (:data:`ENERGIES`) [J]."""
    values = energy.as_dict()
    return {name: values[name] for name in ENERGIES}


def _step_columns(step: StepMetrics) -> dict[str, float]:
    """The step metrics of a run as its table columns."""
    return {
        "settling_time": step.settling_time,
        "rise_time": step.rise_time,
        "time_constant": step.time_constant,
        "overshoot": step.overshoot,
        "undershoot": step.undershoot,
        "steady_state_error": step.steady_state_error,
    }


def run_plants(
    definition: StudyDefinition, controller: Realisation, specs: Sequence[RunSpec]
) -> list[tuple[RunSpec, str, dict[str, float]]]:
    """Runs ``specs`` of one linear controller in the batch kernel: status and metrics each.

    Each run's uncertain values are put into the nominal system; its load level and noise
    level scale the scenario's.
    """
    systems: list[SystemParameters] = []
    axes: list[AxisEffects] = []
    chosen: list[RunSpec] = []
    results: dict[int, tuple[RunSpec, str, dict[str, float]]] = {}
    for spec in specs:
        try:
            system = apply_to_system(spec.values, definition.system)
            axis = apply_to_axis(spec.values, definition.scenario.axis)
        except SmismoError:
            results[spec.index] = (spec, "unreachable", {})
            continue
        systems.append(system)
        axes.append(axis)
        chosen.append(spec)
    uncertain = definition.uncertainty.names
    batch = simulate_batch(
        systems,
        controller,
        definition.scenario,
        seeds=[list(spec.noise_seed) for spec in chosen],
        load_levels=[s.values["load_level"] for s in chosen] if "load_level" in uncertain else None,
        noise_levels=[s.values["noise_level"] for s in chosen]
        if "noise_level" in uncertain
        else None,
        axes=axes if any(name in uncertain for name in AXIS_PARAMETERS) else None,
    )
    columns = _BatchColumns.of(batch)
    for i, spec in enumerate(chosen):
        results[spec.index] = (spec, batch.status[i], columns.metrics(i))
    return [results[spec.index] for spec in specs]


@dataclass(frozen=True)
class _BatchColumns:
    """A batch's columns, each computed once for all its runs (SI units)."""

    batch: BatchResult
    sums: dict[str, NDArray[np.float64]]
    energies: dict[str, NDArray[np.float64]]
    window_time: NDArray[np.float64]
    window_reference: NDArray[np.float64]

    @classmethod
    def of(cls, batch: BatchResult) -> _BatchColumns:
        sums = {
            "velocity_rmse": batch.velocity_rmse,
            "rod_pressure_rmse": batch.rod_pressure_rmse,
            "saturation_time": batch.saturation_time,
            "lowest_pressure": batch.total("lowest_pressure"),
            "highest_pressure": batch.total("highest_pressure"),
            "kinetic_energy": batch.total("kinetic_energy"),
        }
        return cls(batch, sums, batch.energies(), batch.window_time(), batch.window_reference())

    def metrics(self, i: int) -> dict[str, float]:
        """Run ``i``'s table columns (none unless it finished)."""
        if self.batch.status[i] in ("diverged", "unreachable"):
            return {}
        energy = EnergyBalance(
            **{name: float(values[i]) for name, values in self.energies.items()},
            kinetic_energy=float(self.sums["kinetic_energy"][i]),
        )
        metrics = {
            name: float(self.sums[name][i])
            for name in (
                "velocity_rmse", "rod_pressure_rmse", "saturation_time", "lowest_pressure",
                "highest_pressure",
            )
        }  # fmt: skip
        metrics.update({f"energy_{name}": value for name, value in _energy_columns(energy).items()})
        step = self.batch.scenario.measured_step
        if step is not None:
            measured = step_metrics(
                self.window_time, self.batch.window[i], self.window_reference, step_time=step
            )
            metrics.update(_step_columns(measured))
        return metrics
