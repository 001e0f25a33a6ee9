"""The front door of the batch kernel: many runs of one controller, named results.

:func:`simulate_batch` runs one linear controller through one scenario on many plants, each
with its own noise seed, load level and noise level, in the batch kernel
(:mod:`smismo.simulation.batch_kernel`), parallel over the cores. Each run starts as a single
run does (:func:`smismo.simulation.setup.run_start`); its result is the single run's up to
what the kernel keeps: the velocity around the measured step and running sums (squared
tracking errors, saturated samples, energies), bit for bit the same in any batch.

:func:`prepare_batch` does the set-up alone, for timing the kernel on its own.

Examples
--------
>>> from smismo.control.catalogue import build
>>> from smismo.params import OperatingCondition, SystemParameters
>>> from smismo.scenario import preset
>>> scenario = dataclasses.replace(preset("thesis-horizontal"), duration=1.0, metrics_step=None)
>>> system = SystemParameters()
>>> lqi = build("lqi", system, OperatingCondition())
>>> result = simulate_batch([system, system], lqi, scenario, seeds=[1, 2])
>>> result.status, result.velocity_rmse.shape
(('ok', 'ok'), (2,))
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo._jit import compile_shared
from smismo._signals import threads_without_interrupts
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError, SmismoError
from smismo.params import SystemParameters
from smismo.plant import POWER_FLOWS
from smismo.scenario import AxisEffects, Scenario
from smismo.simulation import axis as real_axis
from smismo.simulation.batch_kernel import SUMS, BatchOutputs, BatchRuns, BatchShared, run_batch
from smismo.simulation.setup import (
    STEP_LIMIT,
    RunStart,
    check_sample_time,
    run_start,
    run_status,
    substep_bound,
)

__all__ = [
    "BatchResult",
    "PreparedBatch",
    "measured_step_window",
    "prepare_batch",
    "simulate_batch",
]

Seed = int | Sequence[int]


def measured_step_window(scenario: Scenario) -> tuple[int, int, float | None]:
    """Samples ``[start, end)`` around the scenario's measured step, and the step's time [s].

    From the sample before the step to the next change of the reference; ``(0, 0, None)``
    without a measured step.
    """
    step = scenario.measured_step
    if step is None:
        return 0, 0, None
    references = scenario.references()[:, 0]
    start = int(np.searchsorted(scenario.time(), step - 1e-9))
    changes = np.flatnonzero(references[start + 1 :] != references[start])
    end = start + 1 + int(changes[0]) if changes.size else scenario.samples
    return start - 1, end, step


@dataclass(frozen=True, slots=True)
class BatchResult:
    """What the batch kernel kept of each run (SI units).

    Attributes
    ----------
    scenario : Scenario
        The shared scenario.
    status : tuple of str
        Per run, one of :data:`smismo.simulation.setup.STATUSES`: ``"unreachable"`` runs
        (their set-up failed or their start cannot be held) are not simulated.
    errors : tuple of str
        Per run: why it is not ``ok``, or ``""``.
    sums : ndarray, shape (B, len(SUMS))
        The kernel's running sums (:data:`~smismo.simulation.batch_kernel.SUMS`); NaN for
        runs that were not simulated.
    window : ndarray, shape (B, W)
        The velocity in :attr:`window_samples` [m/s].
    window_samples : tuple of int
        ``(start, end)`` of :func:`measured_step_window`.
    """

    scenario: Scenario
    status: tuple[str, ...]
    errors: tuple[str, ...]
    sums: NDArray[np.float64]
    window: NDArray[np.float64]
    window_samples: tuple[int, int]

    def total(self, name: str) -> NDArray[np.float64]:
        """The running sum ``name`` of every run, shape (B,)."""
        if name not in SUMS:
            raise ParameterError(f"no batch sum {name!r}: allowed {', '.join(SUMS)}")
        return self.sums[:, SUMS.index(name)]

    @property
    def completed(self) -> NDArray[np.float64]:
        """Samples each run completed (NaN where it was not simulated)."""
        return self.total("completed")

    @property
    def velocity_rmse(self) -> NDArray[np.float64]:
        """RMSE of the velocity against its reference over the run [m/s]."""
        return np.sqrt(self.total("squared_velocity_error") / self.scenario.samples)

    @property
    def rod_pressure_rmse(self) -> NDArray[np.float64]:
        """RMSE of the rod pressure against its reference over the run [Pa]."""
        return np.sqrt(self.total("squared_rod_pressure_error") / self.scenario.samples)

    @property
    def saturation_time(self) -> NDArray[np.float64]:
        """Time with a valve command at or beyond its limit [s]."""
        return self.total("saturated_samples") * self.scenario.sample_time

    def energies(self) -> dict[str, NDArray[np.float64]]:
        """The integrals of the power flows by :data:`smismo.plant.POWER_FLOWS` [J]."""
        return {name: self.total(name) for name in POWER_FLOWS}

    def window_time(self) -> NDArray[np.float64]:
        """Times of the window's samples [s]."""
        start, end = self.window_samples
        return self.scenario.time()[start:end]

    def window_reference(self) -> NDArray[np.float64]:
        """The velocity reference in the window [m/s]."""
        start, end = self.window_samples
        return self.scenario.references()[start:end, 0]


@dataclass(frozen=True, slots=True)
class PreparedBatch:
    """A batch set up for the kernel: :meth:`run` simulates it (any number of times)."""

    controller: Realisation
    scenario: Scenario
    status: tuple[str, ...]
    errors: tuple[str, ...]
    simulated: NDArray[np.int64]
    systems: tuple[SystemParameters, ...]
    runs: BatchRuns
    step_limit: float
    max_substeps: int
    limit: float
    axis: bool = False
    ring: int = 1

    def select(self, rows: slice | Sequence[int]) -> PreparedBatch:
        """The batch of the simulated runs ``rows`` alone (positions among them)."""
        chosen = np.arange(self.simulated.size)[rows]
        runs = BatchRuns._make(np.ascontiguousarray(array[chosen]) for array in self.runs)
        return dataclasses.replace(
            self,
            status=tuple("ok" for _ in chosen),
            errors=tuple("" for _ in chosen),
            simulated=np.arange(chosen.size, dtype=np.int64),
            systems=tuple(self.systems[i] for i in chosen),
            runs=runs,
        )

    def run(self) -> BatchResult:
        """Run the simulated runs in the batch kernel."""
        start, end, _ = measured_step_window(self.scenario)
        count = len(self.status)
        outputs = BatchOutputs(
            window=np.full((self.simulated.size, max(end - start, 0)), np.nan),
            sums=np.zeros((self.simulated.size, len(SUMS))),
        )
        shared = BatchShared(
            references=self.scenario.references(), base_forces=self.scenario.forces(),
            command_limit=self.limit, sample_time=self.scenario.sample_time,
            step_limit=self.step_limit, max_substeps=self.max_substeps, window_start=start,
            window_end=end, axis=self.axis, ring=self.ring,
        )  # fmt: skip
        if self.simulated.size:
            arguments = (self.runs, self.controller.arrays(), shared, outputs)
            compile_shared(run_batch, *arguments)  # once per machine, not per worker
            # its OpenMP team, started by the first call, leaves Ctrl-C to the main thread
            with threads_without_interrupts():  # (which waits for the kernel)
                run_batch(*arguments)
        sums = np.full((count, len(SUMS)), np.nan)
        window = np.full((count, outputs.window.shape[1]), np.nan)
        sums[self.simulated] = outputs.sums
        window[self.simulated] = outputs.window
        status, errors = list(self.status), list(self.errors)
        for row, i in enumerate(self.simulated):
            total = outputs.sums[row]
            status[i], errors[i] = run_status(
                self.systems[row], "", total[SUMS.index("completed")] < self.scenario.samples,
                total[SUMS.index("lowest_pressure")], total[SUMS.index("highest_pressure")],
            )  # fmt: skip
        return BatchResult(
            scenario=self.scenario,
            status=tuple(status),
            errors=tuple(errors),
            sums=sums,
            window=window,
            window_samples=(start, end),
        )


def _levels(values: Sequence[float] | None, count: int, what: str) -> list[float | None]:
    if values is None:
        return [None] * count
    if len(values) != count:
        raise ParameterError(f"{what}: {len(values)} values for {count} runs")
    return [float(value) for value in values]


def prepare_batch(
    systems: Sequence[SystemParameters],
    controller: Realisation,
    scenario: Scenario,
    seeds: Sequence[Seed],
    *,
    load_levels: Sequence[float] | None = None,
    noise_levels: Sequence[float] | None = None,
    step_limit: float = STEP_LIMIT,
    axes: Sequence[AxisEffects] | None = None,
) -> PreparedBatch:
    """Set up a batch of runs for the kernel (see :func:`simulate_batch`).

    Each run's noise is drawn in the kernel from its seed's key
    (:meth:`smismo.scenario.Scenario.noise_key`): the numbers of
    :meth:`~smismo.scenario.Scenario.noise`, without an array of them.
    """
    count = len(systems)
    fed = next((system.supply.kind for system in systems if system.supply.dynamic), None)
    if fed is not None:
        raise ParameterError(
            f"supply.kind = {fed} is not batched: allowed constant (simulate runs a supply "
            "of its own, a run at a time)"
        )
    if len(seeds) != count:
        raise ParameterError(f"seeds: {len(seeds)} seeds for {count} runs")
    if not 0.0 < step_limit <= 2.5:
        raise ParameterError(f"step_limit = {step_limit:g} is out of range: allowed (0, 2.5]")
    check_sample_time(controller, scenario)
    loads = _levels(load_levels, count, "load_levels")
    noises = _levels(noise_levels, count, "noise_levels")
    if axes is not None and len(axes) != count:
        raise ParameterError(f"axes: {len(axes)} sets of axis effects for {count} runs")
    effects = [scenario.axis] * count if axes is None else list(axes)
    keys: list[int] = []
    factors: list[NDArray[np.float64]] = []
    status: list[str] = []
    errors: list[str] = []
    simulated: list[int] = []
    starts: list[RunStart] = []
    levels: list[float] = []
    scenarios: list[Scenario] = []
    seeds_used: list[Seed] = []
    for i, system in enumerate(systems):
        load, noise_level = loads[i], noises[i]
        changes: dict[str, object] = {}
        if load is not None:
            changes["load"] = scenario.load.scaled(load)
        if noise_level is not None:
            changes["noise_level"] = noise_level
        if effects[i] is not scenario.axis:
            changes["axis"] = effects[i]
        try:
            run_scenario = dataclasses.replace(scenario, **changes) if changes else scenario  # type: ignore[arg-type]
            begin = run_start(system, controller, run_scenario)
        except SmismoError as error:
            status.append("unreachable")
            errors.append(" ".join(str(error).split()))
            continue
        if begin.unreachable:
            status.append("unreachable")
            errors.append(f"the scenario's start cannot be held ({begin.unreachable})")
            continue
        seed = seeds[i]
        keys.append(run_scenario.noise_key(seed if isinstance(seed, int) else list(seed)))
        factors.append(run_scenario.noise_factors(begin.noise_scale))
        status.append("ok")
        errors.append("")
        simulated.append(i)
        starts.append(begin)
        levels.append(1.0 if load is None else load)
        scenarios.append(run_scenario)
        seeds_used.append(seed)
    chosen = len(simulated)
    on = any(s.axis.active for s in scenarios)
    t = scenario.sample_time
    sensors = np.zeros((chosen, 4, 7))
    delays = np.zeros(chosen)
    jitter = any(s.axis.timing.jitter for s in scenarios)
    offsets = np.zeros((chosen, scenario.samples + 1 if jitter else 1))
    for row, run_scenario in enumerate(scenarios):
        sensors[row] = real_axis.sensor_table(run_scenario.axis, t)  # an ideal one: no-ops
        delays[row] = real_axis.command_delay(run_scenario.axis, t)
        if jitter:
            seed = seeds_used[row]
            offsets[row] = run_scenario.sample_offsets(
                seed if isinstance(seed, int) else list(seed)
            )
    ring = real_axis.ring_size(np.append(sensors[:, :, real_axis.DELAY].ravel(), delays))
    runs = BatchRuns(
        initial_states=_rows([begin.start.state() for begin in starts], chosen),
        constants=_rows([plant.constants_row(begin.constants) for begin in starts], chosen),
        initial_controllers=np.stack(
            [begin.controller_state for begin in starts]
        ).reshape(chosen, controller.order) if chosen else np.zeros((0, controller.order)),
        load_levels=np.array(levels),
        noise_keys=np.array(keys, dtype=np.uint64),
        noise_factors=np.array(factors).reshape(chosen, 3),
        initial_commands=np.array([begin.start.command() for begin in starts]).reshape(chosen, 2),
        sensors=sensors,
        command_delays=delays,
        offsets=offsets,
    )  # fmt: skip
    bound = max(
        (substep_bound(b.system, scenario.sample_time, constants=b.constants) for b in starts),
        default=1,
    )
    return PreparedBatch(
        controller=controller,
        scenario=scenario,
        status=tuple(status),
        errors=tuple(errors),
        simulated=np.array(simulated, dtype=np.int64),
        systems=tuple(begin.system for begin in starts),
        runs=runs,
        step_limit=float(step_limit),
        max_substeps=bound,
        limit=starts[0].limit if starts else 1.0,
        axis=on,
        ring=ring if on else 1,
    )


def _rows(rows: list[NDArray[np.float64]], count: int) -> NDArray[np.float64]:
    return np.stack(rows) if count else np.zeros((0, 0))


def simulate_batch(
    systems: Sequence[SystemParameters],
    controller: Realisation,
    scenario: Scenario,
    seeds: Sequence[Seed],
    *,
    load_levels: Sequence[float] | None = None,
    noise_levels: Sequence[float] | None = None,
    step_limit: float = STEP_LIMIT,
    axes: Sequence[AxisEffects] | None = None,
) -> BatchResult:
    """Run ``controller`` through ``scenario`` on each of ``systems`` in the batch kernel.

    Parameters
    ----------
    systems : sequence of SystemParameters
        One plant per run; the scenario's mounting is applied to each.
    controller : Realisation
        A linear controller at the scenario's sample time, shared by every run.
    scenario : Scenario
        References, load profile, noise level, mounting, duration (shared).
    seeds : sequence of int or sequence of int
        Each run's noise seed (entropy for ``numpy.random.SeedSequence``).
    load_levels : sequence of float, optional
        Factors on the scenario's load profile [-], one per run (1 by default).
    noise_levels : sequence of float, optional
        Each run's noise level [-] (the scenario's by default).
    step_limit : float
        As for :func:`smismo.simulation.simulate`.
    axes : sequence of AxisEffects, optional
        Each run's axis effects (the scenario's by default).

    Returns
    -------
    BatchResult
    """
    return prepare_batch(
        systems, controller, scenario, seeds, load_levels=load_levels,
        noise_levels=noise_levels, step_limit=step_limit, axes=axes,
    ).run()  # fmt: skip
