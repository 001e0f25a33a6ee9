"""Robustness studies: Monte Carlo and one-at-a-time sensitivity over uncertain parameters.

A :class:`StudyDefinition` fixes everything: the nominal system and its linearisation point
(where the controllers are designed, once), the scenario, the controllers, the uncertain
parameters and the seed. Its runs are numbered; run ``i`` is a pure function of the
definition and ``i`` (its parameters and its noise come from
``numpy.random.default_rng([seed, sample, ...])``), so any engine, in any order and any
batch, computes the same row for it.

- Monte Carlo: ``samples`` draws of all uncertain parameters; every controller runs every
  draw (paired: the same plant and the same noise), run ``i`` = draw ``i // controllers``.
- Sensitivity: each uncertain parameter alone over ``levels`` evenly spaced values of its
  range, the others nominal, the same noise for every run.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.config import Configuration, dumps_config
from smismo.control import Realisation
from smismo.control.mpc import PredictiveController
from smismo.control.realisation import COMMAND_LIMIT
from smismo.errors import ParameterError, SmismoError
from smismo.metrics import POWER_FLOWS, StepMetrics, step_metrics
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, dumps_scenario
from smismo.simulate.batch import SUMS, run_batch
from smismo.simulate.run import STEP_LIMIT, bumpless_state, simulate, start_state, substep_bound
from smismo.study.comparison import ALL_CONTROLLERS, build_controller, summarise
from smismo.study.uncertainty import (
    PARAMETERS,
    UncertainParameters,
    apply,
    uncertainty_to_document,
)

__all__ = [
    "METRICS",
    "RunSpec",
    "StudyDefinition",
    "batch_arguments",
    "evaluate_runs",
    "prepare_run",
]

Kind = Literal["montecarlo", "sensitivity"]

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
    *(f"energy_{name}" for name in POWER_FLOWS),
)
"""Metric columns of a study's table (SI units: m/s, Pa, s, %, J)."""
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
    **{f"energy_{name}": "J" for name in POWER_FLOWS},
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

    def __post_init__(self) -> None:
        if self.kind not in ("montecarlo", "sensitivity"):
            raise ParameterError(f"study kind {self.kind!r}: allowed montecarlo, sensitivity")
        if not self.controllers:
            raise ParameterError("no controllers to study")
        unknown = [name for name in self.controllers if name not in ALL_CONTROLLERS]
        if unknown:
            raise ParameterError(
                f"unknown controller {unknown[0]!r}: allowed {', '.join(ALL_CONTROLLERS)}"
            )
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ParameterError(
                f"samples N = {self.samples!r} is out of range: allowed [1, inf) integers"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed = {self.seed!r} is out of range: allowed [0, inf) integers")
        if self.kind == "sensitivity" and not self.uncertainty.names:
            raise ParameterError("a sensitivity study needs at least one uncertain parameter")

    @property
    def size(self) -> int:
        """Number of runs."""
        per_controller = (
            self.samples
            if self.kind == "montecarlo"
            else self.samples * len(self.uncertainty.names)
        )
        return per_controller * len(self.controllers)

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
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`document`: two studies with the same one give the same table."""
        return hashlib.sha256(json.dumps(self.document(), sort_keys=True).encode()).hexdigest()

    def columns(self) -> list[str]:
        """Header of the study's table, units in brackets."""
        parameters = [f"{name} [{PARAMETERS[name][0]}]" for name in self.uncertainty.names]
        metrics = [f"{name} [{METRIC_UNITS[name]}]" for name in METRICS]
        return ["run", "controller", "sample", "varied", *parameters, "status", *metrics]


@lru_cache(maxsize=64)
def _controller(definition: StudyDefinition, name: str) -> Realisation:
    """The controller ``name`` designed at the nominal linearisation point (once per process)."""
    return build_controller(
        name,
        definition.system,
        definition.condition,
        definition.scenario,
        anti_windup=definition.anti_windup,
    )


def _step_window(scenario: Scenario) -> tuple[int, int, float | None]:
    step = scenario.measured_step
    if step is None:
        return 0, 0, None
    references = scenario.references()[:, 0]
    start = int(np.searchsorted(scenario.time(), step - 1e-9))
    changes = np.flatnonzero(references[start + 1 :] != references[start])
    end = start + 1 + int(changes[0]) if changes.size else scenario.samples
    return start - 1, end, step


def _row(spec: RunSpec, status: str, metrics: dict[str, float], names: Sequence[str]) -> list[Any]:
    return [
        spec.index,
        spec.controller,
        spec.sample,
        spec.varied,
        *(spec.values[name] for name in names),
        status,
        *(metrics.get(m, math.nan) for m in METRICS),
    ]


def evaluate_runs(definition: StudyDefinition, indices: Sequence[int]) -> list[list[Any]]:
    """Simulate the runs ``indices`` with the batch kernel and return their table rows.

    Rows follow :meth:`StudyDefinition.columns`; the status is ``ok``, ``diverged`` (the
    state stopped being finite; its metrics are NaN) or ``unreachable`` (the run's plant
    cannot hold the scenario's starting point).
    """
    specs = [definition.run(int(i)) for i in indices]
    names = definition.uncertainty.names
    rows: dict[int, list[Any]] = {}
    for controller_name in definition.controllers:
        group = [spec for spec in specs if spec.controller == controller_name]
        if not group:
            continue
        controller = _controller(definition, controller_name)
        if isinstance(controller, PredictiveController):
            for spec in group:
                status, metrics = _simulate_stepwise(definition, controller, spec)
                rows[spec.index] = _row(spec, status, metrics, names)
            continue
        noise = _noise_buffer(len(group), definition.scenario.samples)
        prepared: list[tuple[Any, ...]] = []
        for spec in group:
            try:
                slot = noise[len(prepared)]
                prepared.append((spec, *prepare_run(definition, controller, spec, slot)))
            except SmismoError:
                rows[spec.index] = _row(spec, "unreachable", {}, names)
        if prepared:
            batch = _simulate_group(definition, controller, prepared, noise[: len(prepared)])
            for spec, status, metrics in batch:
                rows[spec.index] = _row(spec, status, metrics, names)
    return [rows[spec.index] for spec in specs]


_BUFFERS = threading.local()


def _noise_buffer(count: int, samples: int) -> NDArray[np.float64]:
    """An uninitialised (count, samples, 3) array, reused across calls on each thread.

    A fresh array of a batch's noise (some MB) costs more in page faults than drawing the
    noise into it; the buffer is replaced only when too small or of other samples.
    """
    buffer: NDArray[np.float64] | None = getattr(_BUFFERS, "noise", None)
    if buffer is None or buffer.shape[0] < count or buffer.shape[1] != samples:
        buffer = np.empty((count, samples, 3))
        _BUFFERS.noise = buffer
    return buffer[:count]


def _simulate_stepwise(
    definition: StudyDefinition, controller: PredictiveController, spec: RunSpec
) -> tuple[str, dict[str, float]]:
    """One run of a predictive controller on the step-by-step path: status and metrics.

    The same plant, start and noise as the batch kernel's runs (``simulate`` builds them
    from the run's system and scenario and its noise seed).
    """
    try:
        system, scenario = apply(spec.values, definition.system, definition.scenario)
        result = simulate(system, controller, scenario, seed=spec.noise_seed)
    except SmismoError:
        return "unreachable", {}
    if result.diverged:
        return "diverged", {}
    summary = summarise(result)
    metrics = {
        "velocity_rmse": summary.velocity_rmse,
        "rod_pressure_rmse": summary.rod_pressure_rmse,
        "saturation_time": summary.saturation_time,
        **{f"energy_{name}": getattr(summary.energy, name) for name in POWER_FLOWS},
    }
    if scenario.measured_step is not None:
        metrics.update(_step_columns(summary.step))
    return "ok", metrics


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


def prepare_run(
    definition: StudyDefinition,
    controller: Realisation,
    spec: RunSpec,
    noise: NDArray[np.float64] | None = None,
) -> tuple[Any, ...]:
    """What the batch kernel needs of run ``spec``.

    Its mounted system, start state, controller start, noise (SI units, shape (N, 3),
    drawn into ``noise`` if given) and load level [-]. Raises
    :class:`~smismo.errors.SmismoError` where the run's plant cannot hold the scenario's
    starting point.
    """
    system, scenario = apply(spec.values, definition.system, definition.scenario)
    mounted = system.with_mounting(vertical=scenario.vertical)
    start = start_state(mounted, scenario, controller.design.model.operating_point)
    design_op = controller.design.model.operating_point
    scale = np.array([design_op.velocity, design_op.piston_pressure, design_op.rod_pressure])
    noise = scenario.noise(scale, seed=list(spec.noise_seed), out=noise)
    level = spec.values.get("load_level", 1.0)
    return (mounted, start, bumpless_state(controller, start), noise, level)


def batch_arguments(
    definition: StudyDefinition,
    controller: Realisation,
    prepared: list[tuple[Any, ...]],
    noise: NDArray[np.float64] | None = None,
) -> tuple[tuple[Any, ...], NDArray[np.float64], NDArray[np.float64]]:
    """The batch kernel's arguments for prepared runs, and its two output arrays.

    ``prepared`` holds ``(spec, *prepare_run(...))`` per run; ``noise`` (B, N, 3), if
    given, is the array their noise was drawn into (else their noise is stacked).
    Returns ``(arguments, window, sums)``: ``run_batch(*arguments)`` fills ``window`` and
    ``sums`` (the last two arguments).
    """
    scenario = definition.scenario
    window_start, window_end, _ = _step_window(scenario)
    count = len(prepared)
    states = np.stack([item[2].state() for item in prepared])
    constants = np.stack([plant.constants_row(plant.plant_constants(item[1])) for item in prepared])
    controllers = np.stack([item[3] for item in prepared]).reshape(count, controller.order)
    if noise is None:
        noise = np.stack([item[4] for item in prepared])
    levels = np.array([item[5] for item in prepared])
    window = np.full((count, max(window_end - window_start, 0)), np.nan)
    sums = np.zeros((count, len(SUMS)))
    max_substeps = max(substep_bound(item[1], scenario.sample_time) for item in prepared)
    c = controller
    arguments = (
        states, constants, *c.stack(), np.ascontiguousarray(controllers),
        c.measurement_offset, c.reference_offset, c.command_offset,
        COMMAND_LIMIT if scenario.valve_limits else np.inf,
        scenario.references(), scenario.forces(), levels, noise, scenario.sample_time,
        STEP_LIMIT, max_substeps, window_start, window_end, window, sums,
    )  # fmt: skip
    return arguments, window, sums


def _simulate_group(
    definition: StudyDefinition,
    controller: Realisation,
    prepared: list[tuple[Any, ...]],
    noise: NDArray[np.float64],
) -> list[tuple[RunSpec, str, dict[str, float]]]:
    scenario = definition.scenario
    window_start, window_end, step = _step_window(scenario)
    arguments, window, sums = batch_arguments(definition, controller, prepared, noise)
    run_batch(*arguments)
    time = scenario.time()
    references = scenario.references()
    results: list[tuple[RunSpec, str, dict[str, float]]] = []
    for i, item in enumerate(prepared):
        total = sums[i]
        completed = int(total[SUMS.index("completed")])
        if completed < scenario.samples:
            results.append((item[0], "diverged", {}))
            continue
        n = scenario.samples
        metrics = {
            "velocity_rmse": math.sqrt(total[0] / n),
            "rod_pressure_rmse": math.sqrt(total[1] / n),
            "saturation_time": total[2] * scenario.sample_time,
            **{f"energy_{name}": total[3 + j] for j, name in enumerate(POWER_FLOWS)},
        }
        if step is not None:
            measured = step_metrics(
                time[window_start:window_end],
                window[i],
                references[window_start:window_end, 0],
                step_time=step,
            )
            metrics.update(_step_columns(measured))
        results.append((item[0], "ok", metrics))
    return results
