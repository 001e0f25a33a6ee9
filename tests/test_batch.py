"""The batch kernel: scenarios side by side in groups, each with its own result."""

from __future__ import annotations

import dataclasses
from typing import Any

import numba
import numpy as np
import pytest

from smismo.params import ModelOptions, SystemParameters
from smismo.scenario import preset
from smismo.simulate import simulate
from smismo.simulate.batch import LANES, SUMS, run_batch
from smismo.study.comparison import summarise
from smismo.study.robustness import (
    StudyDefinition,
    _controller,
    batch_arguments,
    evaluate_runs,
    prepare_run,
)
from smismo.study.uncertainty import apply, default_uncertainty

SHORT = dataclasses.replace(preset("thesis-horizontal"), duration=2.5, metrics_step=2.0)
PER_SCENARIO = (0, 1, 8, 15, 16)
"""Positions of the per-scenario inputs among the kernel's arguments (states, constants,
controller starts, load levels, noise); the last two arguments are its outputs."""
MASS, BULK_MODULUS = 5, 13
"""Columns of :func:`smismo.plant.constants_row`."""
MAX_SUBSTEPS, MAX_SUBSTEPS_AT = 40, 19
"""Steps per sample allowed here, and where the kernel takes that argument."""


def _definition(
    samples: int, system: SystemParameters | None = None, controller: str = "lqi"
) -> StudyDefinition:
    return StudyDefinition(
        kind="montecarlo",
        controllers=(controller,),
        samples=samples,
        seed=5,
        uncertainty=default_uncertainty(),
        scenario=SHORT,
        system=system or SystemParameters(),
    )


def _arguments(definition: StudyDefinition) -> list[Any]:
    controller = _controller(definition, "lqi")
    specs = [definition.run(i) for i in range(definition.size)]
    prepared = [(spec, *prepare_run(definition, controller, spec)) for spec in specs]
    arguments, _, _ = batch_arguments(definition, controller, prepared)
    return list(arguments)


def _run(arguments: list[Any], rows: slice) -> tuple[np.ndarray, np.ndarray]:
    """Run the scenarios ``rows`` of ``arguments`` alone; their (window, sums)."""
    chosen = list(arguments)
    for position in PER_SCENARIO:
        chosen[position] = np.ascontiguousarray(arguments[position][rows])
    count = chosen[0].shape[0]
    window = chosen[-2] = np.full((count, arguments[-2].shape[1]), np.nan)
    sums = chosen[-1] = np.zeros((count, len(SUMS)))
    run_batch(*chosen)
    return window, sums


def test_each_scenario_of_a_batch_gets_its_own_result() -> None:
    """Full and partial groups, a scenario taking more Runge-Kutta steps per sample than
    its group and a diverging one: every scenario's result is that of its run alone,
    bit for bit, on any number of threads."""
    definition = _definition(LANES + 3)
    arguments = _arguments(definition)
    constants = arguments[1]
    constants[2, MASS] = 1e-6  # diverges
    constants[5, BULK_MODULUS] *= 1000.0  # a stiffer fluid: more steps per sample
    arguments[MAX_SUBSTEPS_AT] = MAX_SUBSTEPS

    window, sums = _run(arguments, slice(None))
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        window_one, sums_one = _run(arguments, slice(None))
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(sums, sums_one)
    np.testing.assert_array_equal(window, window_one)

    completed = sums[:, SUMS.index("completed")]
    assert completed[2] < SHORT.samples
    assert all(completed[i] == SHORT.samples for i in range(definition.size) if i != 2)
    one_step = list(arguments)
    one_step[MAX_SUBSTEPS_AT] = 1  # the stiff scenario did take more than one step
    assert not np.array_equal(_run(one_step, slice(5, 6))[1][0], sums[5])
    for i in range(definition.size):
        alone_window, alone_sums = _run(arguments, slice(i, i + 1))
        np.testing.assert_array_equal(sums[i], alone_sums[0])
        np.testing.assert_array_equal(window[i], alone_window[0])


@pytest.mark.parametrize(
    ("controller", "system"),
    [
        ("lqi", SystemParameters(model=ModelOptions(spool_dynamics=True))),
        ("lqi-gs", SystemParameters()),
    ],
    ids=["spool-dynamics", "scheduled"],
)
def test_batch_kernel_matches_the_single_run_path(
    controller: str, system: SystemParameters
) -> None:
    definition = _definition(3, system, controller)
    columns = definition.columns()
    for row in evaluate_runs(definition, [0, 1, 2]):
        spec = definition.run(row[0])
        run_system, scenario = apply(spec.values, definition.system, definition.scenario)
        realisation = _controller(definition, spec.controller)
        result = simulate(run_system, realisation, scenario, seed=list(spec.noise_seed))
        summary = summarise(result)
        value = dict(zip(columns, row, strict=True))
        assert value["status"] == "ok"
        assert value["velocity_rmse [m/s]"] == pytest.approx(summary.velocity_rmse, rel=1e-9)
        assert value["energy_pump [J]"] == pytest.approx(summary.energy.pump, rel=1e-9)
        assert value["saturation_time [s]"] == pytest.approx(summary.saturation_time, abs=1e-12)
