"""The batch kernel: scenarios side by side in groups, each with its own result."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

from smismo import plant
from smismo.control import Realisation
from smismo.errors import ParameterError
from smismo.params import ModelOptions, SystemParameters
from smismo.scenario import LoadProfile, preset
from smismo.simulation import prepare_batch, simulate, simulate_batch
from smismo.simulation.batch import PreparedBatch
from smismo.simulation.batch_kernel import LANES, SUMS
from smismo.study.comparison import summarise
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.uncertainty import apply, default_uncertainty

SHORT = dataclasses.replace(preset("thesis-horizontal"), duration=2.5, metrics_step=2.0)
MASS, BULK_MODULUS = 5, 13
"""Columns of :func:`smismo.plant.constants_row`."""
MAX_SUBSTEPS = 40
"""Steps per sample allowed here."""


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


def _prepared(definition: StudyDefinition) -> PreparedBatch:
    controller = _controller(definition, "lqi")
    assert isinstance(controller, Realisation)
    specs = [definition.run(i) for i in range(definition.size)]
    systems = [apply(s.values, definition.system, definition.scenario)[0] for s in specs]
    return prepare_batch(
        systems, controller, definition.scenario, [list(s.noise_seed) for s in specs],
        load_levels=[s.values["load_level"] for s in specs],
        noise_levels=[s.values["noise_level"] for s in specs],
    )  # fmt: skip


def _change(constants: np.ndarray, row: int, **changes: float) -> None:
    """Change primary plant constants of a batch's row, its derived ones with them."""
    c = plant.PlantConstants(*constants[row])
    constants[row] = plant.constants_row(plant.constants_with(c, **changes))


def _run(prepared: PreparedBatch, rows: slice) -> tuple[np.ndarray, np.ndarray]:
    """Run the scenarios ``rows`` alone; their (window, sums)."""
    result = prepared.select(rows).run()
    return result.window, result.sums


def test_each_scenario_of_a_batch_gets_its_own_result() -> None:
    """Full and partial groups, a scenario taking more Runge-Kutta steps per sample than
    its group and a diverging one: every scenario's result is that of its run alone,
    bit for bit, on any number of threads."""
    definition = _definition(LANES + 3)
    prepared = dataclasses.replace(_prepared(definition), max_substeps=MAX_SUBSTEPS)
    constants = prepared.runs.constants
    _change(constants, 2, mass=1e-6)  # diverges
    _change(constants, 5, bulk_modulus=1000.0 * constants[5, BULK_MODULUS])  # more steps

    window, sums = _run(prepared, slice(None))
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        window_one, sums_one = _run(prepared, slice(None))
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(sums, sums_one)
    np.testing.assert_array_equal(window, window_one)

    completed = sums[:, SUMS.index("completed")]
    assert completed[2] < SHORT.samples
    assert all(completed[i] == SHORT.samples for i in range(definition.size) if i != 2)
    assert prepared.run().status[2] == "diverged"
    one_step = dataclasses.replace(prepared, max_substeps=1)  # the stiff one took more
    assert not np.array_equal(_run(one_step, slice(5, 6))[1][0], sums[5])
    for i in range(definition.size):
        alone_window, alone_sums = _run(prepared, slice(i, i + 1))
        np.testing.assert_array_equal(sums[i], alone_sums[0])
        np.testing.assert_array_equal(window[i], alone_window[0])


def test_front_door_names_its_sums_and_reports_bad_input() -> None:
    definition = _definition(2)
    controller = _controller(definition, "lqi")
    assert isinstance(controller, Realisation)
    system = SystemParameters()
    result = simulate_batch([system, system], controller, SHORT, seeds=[1, 1])
    np.testing.assert_array_equal(result.sums[0], result.sums[1])  # same plant, same seed
    assert result.total("pump")[0] == result.energies()["pump"][0] > 0.0
    assert result.velocity_rmse[0] == pytest.approx(
        np.sqrt(result.total("squared_velocity_error")[0] / SHORT.samples)
    )
    with pytest.raises(ParameterError, match="no batch sum 'pumps'"):
        result.total("pumps")
    with pytest.raises(ParameterError, match="seeds: 1 seeds for 2 runs"):
        simulate_batch([system, system], controller, SHORT, seeds=[1])
    with pytest.raises(ParameterError, match="sample time"):
        simulate_batch([system], controller, dataclasses.replace(SHORT, sample_time=2e-3), [1])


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
        assert value["lowest_pressure [Pa]"] == result.lowest_pressure
        assert value["highest_pressure [Pa]"] == result.highest_pressure
        for name, energy in summary.energy.as_dict().items():
            if name != "residual_share":
                assert value[f"energy_{name} [J]"] == pytest.approx(energy, rel=1e-9, abs=1e-6)
        assert abs(value["energy_residual [J]"]) < 5e-3 * value["energy_pump [J]"]


def test_a_batch_does_not_simulate_a_start_it_cannot_hold() -> None:
    definition = _definition(2)
    controller = _controller(definition, "lqi")
    assert isinstance(controller, Realisation)
    system = SystemParameters()
    held = dataclasses.replace(SHORT, load=LoadProfile.constant(1e6))  # 1 MN
    result = simulate_batch([system, system], controller, held, seeds=[1, 2])
    assert result.status == ("unreachable", "unreachable")
    assert "p_p would be" in result.errors[0]
    assert np.isnan(result.sums).all()


@pytest.mark.parametrize(
    "system",
    [SystemParameters(), SystemParameters(model=ModelOptions(spool_dynamics=True))],
    ids=["fixed-lqi", "spool-dynamics"],
)
def test_batch_runs_are_the_single_runs_bit_for_bit(system: SystemParameters) -> None:
    """The velocity around the measured step and the extreme pressures, exactly."""
    controller = _controller(_definition(1, system), "lqi")
    assert isinstance(controller, Realisation)
    seeds = [11, 12, 13]
    batch = simulate_batch([system] * 3, controller, SHORT, seeds=seeds)
    start, end = batch.window_samples
    assert end > start
    for i, seed in enumerate(seeds):
        single = simulate(system, controller, SHORT, seed=seed)
        assert np.array_equal(batch.window[i], single.velocity[start:end])
        assert batch.total("lowest_pressure")[i] == single.lowest_pressure
        assert batch.total("highest_pressure")[i] == single.highest_pressure
