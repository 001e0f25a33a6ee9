"""Several axes on one supply: the machine's kernel, its supply models and its energy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smismo.control import Realisation
from smismo.control.catalogue import build
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import prepare_batch, simulate
from smismo.simulation.machine import MachineAxis, MachineResult, simulate_machine
from smismo.simulation.result import MachineEnergy
from smismo.study.comparison import summarise
from smismo.study.savings import build_metered
from smismo.supply import SUPPLY_KINDS, Supply
from smismo.units import BAR

SYSTEM = SystemParameters()


@pytest.fixture(scope="module")
def horizontal() -> MachineAxis:
    scenario = preset("thesis-horizontal")
    controller = build("lqi", SYSTEM, OperatingCondition(), sample_time=scenario.sample_time)
    return MachineAxis("boom", SYSTEM, controller, scenario)


@pytest.fixture(scope="module")
def vertical() -> MachineAxis:
    scenario = preset("thesis-vertical")
    mounted = SYSTEM.with_mounting(vertical=True)
    controller = build("lqr", mounted, OperatingCondition(), sample_time=scenario.sample_time)
    return MachineAxis("arm", SYSTEM, controller, scenario)


@pytest.fixture(scope="module")
def runs(horizontal: MachineAxis) -> dict[str, MachineResult]:
    return {kind: simulate_machine([horizontal], Supply(kind=kind)) for kind in SUPPLY_KINDS}


def test_one_axis_on_the_constant_source_is_the_single_run_to_the_last_bit(
    horizontal: MachineAxis, runs: dict[str, MachineResult]
) -> None:
    single = simulate(SYSTEM, horizontal.controller, horizontal.scenario)
    run = runs["constant"].axes["boom"]
    assert run.completed == single.completed == horizontal.scenario.samples
    np.testing.assert_array_equal(run.state, single.state)
    np.testing.assert_array_equal(run.command, single.command)
    np.testing.assert_array_equal(run.raw_command, single.raw_command)


def test_two_axes_on_the_constant_source_run_as_they_do_alone(
    horizontal: MachineAxis, vertical: MachineAxis
) -> None:
    machine = simulate_machine([horizontal, vertical], Supply())
    for axis in (horizontal, vertical):
        alone = simulate(axis.system, axis.controller, axis.scenario)
        np.testing.assert_array_equal(machine.axes[axis.name].state, alone.state)


@pytest.mark.parametrize("kind", SUPPLY_KINDS)
def test_the_energy_balance_closes_from_the_shaft_to_the_work(
    kind: str, runs: dict[str, MachineResult]
) -> None:
    run = runs[kind]
    energy = run.energy
    assert run.axes["boom"].completed == run.line.shape[0]
    assert energy.residual_share <= 1e-4  # the target is 0.5 %
    assert energy.shaft >= energy.hydraulic > 0.0
    if kind != "constant":  # the shaft's energy again, from the logged line (trapezoid)
        supply = Supply(kind=kind)
        p_s, displacement, charging = run.line[:, 0], run.line[:, 1], run.line[:, 3]
        share = {"fixed-relief": np.ones_like(p_s), "accumulator": charging}
        geometric = share.get(kind, np.clip(displacement, 0.0, 1.0)) * supply.pump_flow
        power = geometric * p_s / supply.hydromechanical_efficiency
        step = run.axes["boom"].scenario.sample_time
        logged = float(np.sum(0.5 * (power[1:] + power[:-1])) * step)
        assert logged == pytest.approx(energy.shaft, rel=0.02)


def test_the_pumps_that_follow_the_load_take_less_than_the_fixed_one(
    runs: dict[str, MachineResult],
) -> None:
    shaft = {kind: run.energy.shaft for kind, run in runs.items()}
    assert shaft["load-sensing"] < shaft["pressure-compensated"] < shaft["fixed-relief"]
    assert runs["fixed-relief"].energy.relief_loss > 0.5 * shaft["fixed-relief"]


def test_load_sensing_holds_its_margin_over_the_load(runs: dict[str, MachineResult]) -> None:
    supply = Supply(kind="load-sensing")
    line = runs["load-sensing"].line
    wanted = np.minimum(line[:, 2] + supply.margin, supply.supply_pressure)
    gap = np.median(line[:, 0] - wanted)
    assert 0.0 <= gap <= supply.regulation_band  # a proportional regulator's droop


def test_a_planned_set_point_is_held(horizontal: MachineAxis) -> None:
    planned = np.full(horizontal.scenario.samples, 150.0 * BAR)
    run = simulate_machine([horizontal], Supply(kind="pressure-compensated"), planned=planned)
    median = np.median(run.supply_pressure)
    assert 150.0 * BAR <= median <= 150.0 * BAR + Supply().regulation_band + 2.0 * BAR


def test_the_accumulator_is_charged_between_its_cut_in_and_cut_out(
    runs: dict[str, MachineResult],
) -> None:
    supply = Supply(kind="accumulator")
    line = runs["accumulator"].line
    assert np.count_nonzero(np.diff(line[:, 3])) >= 2  # the pump cut in and out
    assert line[:, 0].min() >= supply.cut_in_pressure - 2.0 * BAR
    assert line[:, 0].max() <= supply.cut_out_pressure + 2.0 * BAR


def test_a_fixed_pump_works_at_its_relief_setting(runs: dict[str, MachineResult]) -> None:
    line = runs["fixed-relief"].line
    supply = Supply(kind="fixed-relief")
    assert np.median(line[:, 0]) >= supply.supply_pressure
    assert line[:, 0].max() <= supply.supply_pressure + supply.relief_override


def test_bad_machines_are_refused(horizontal: MachineAxis) -> None:
    with pytest.raises(ParameterError, match="at least one axis"):
        simulate_machine([], Supply())
    with pytest.raises(ParameterError, match="axis names must differ"):
        simulate_machine([horizontal, horizontal], Supply())
    shorter = dataclasses.replace(horizontal, name="arm", scenario=preset("press-cycle"))
    with pytest.raises(ParameterError, match="same sample time and length"):
        simulate_machine([horizontal, shorter], Supply())
    compensated = Supply(kind="pressure-compensated")
    with pytest.raises(ParameterError, match=r"planned has shape \(3,\)"):
        simulate_machine([horizontal], compensated, planned=np.zeros(3))
    samples = horizontal.scenario.samples
    with pytest.raises(ParameterError, match=r"planned: set points .* out of range"):
        simulate_machine([horizontal], compensated, planned=np.full(samples, -1.0))
    with pytest.raises(ParameterError, match="a set point plan is for"):
        simulate_machine([horizontal], Supply(kind="load-sensing"), planned=np.zeros(samples))
    with pytest.raises(ParameterError, match="step_limit"):
        simulate_machine([horizontal], Supply(), step_limit=3.0)


def test_supply_parameters_are_checked() -> None:
    with pytest.raises(ParameterError, match=r"supply.kind = 'gear' is not a supply kind"):
        Supply(kind="gear")
    with pytest.raises(ParameterError, match=r"relief_pressure .* must be above"):
        Supply(kind="load-sensing", relief_pressure=200.0 * BAR)
    with pytest.raises(ParameterError, match=r"cut_in_pressure .* must be below"):
        Supply(kind="accumulator", cut_in_pressure=225.0 * BAR, cut_out_pressure=220.0 * BAR)
    with pytest.raises(ParameterError, match=r"volumetric_efficiency = 1.2 is out of range"):
        Supply(volumetric_efficiency=1.2)
    with pytest.raises(ParameterError, match=r"above the pump's regulation"):
        Supply(kind="pressure-compensated", relief_pressure=212.0 * BAR)


def test_a_residual_that_cancels_still_counts() -> None:
    """The balance's share adds the residuals' magnitudes: opposite errors cannot hide."""
    energy = MachineEnergy(
        shaft=100.0, pump_loss=10.0, hydraulic=90.0, relief_loss=0.0, stored=0.0,
        axes={"a": 85.0}, axis_residuals={"a": -5.0},
    )  # fmt: skip
    assert energy.residual == 0.0
    assert energy.residual_share == pytest.approx(0.1)


def test_a_line_too_small_for_its_steps_is_stepped_and_flagged(horizontal: MachineAxis) -> None:
    """A tiny line asks for many steps; its pressure stays a pressure, or is flagged."""
    run = simulate_machine([horizontal], Supply(kind="load-sensing", line_volume=1e-5))
    assert run.line_status == "ok" or np.nanmin(run.supply_pressure) < 0.0
    if run.line_status == "ok":
        assert run.energy.residual_share <= 1e-3


def test_simulate_runs_a_supply_of_its_own_as_a_machine_of_one_axis(
    horizontal: MachineAxis, runs: dict[str, MachineResult]
) -> None:
    system = dataclasses.replace(SYSTEM, supply=Supply(kind="load-sensing"))
    result = simulate(system, horizontal.controller, horizontal.scenario)
    machine = runs["load-sensing"].axes["boom"]
    np.testing.assert_array_equal(result.state, machine.state)
    assert result.supply_pressure is not None and result.supply_energy is not None
    # the run's summary integrates its samples' power at the line's pressure by the
    # trapezoid rule, the kernel its Runge-Kutta stages: 0.26 % apart on this run
    summary = summarise(result)
    drawn = result.supply_energy.axes["axis"]
    assert summary.energy.pump - summary.energy.supply_return == pytest.approx(drawn, rel=5e-3)
    with pytest.raises(ParameterError, match="plant = linear is allowed only"):
        simulate(system, horizontal.controller, horizontal.scenario, plant="linear")


def test_the_batch_kernel_refuses_a_supply_of_its_own(horizontal: MachineAxis) -> None:
    system = dataclasses.replace(SYSTEM, supply=Supply(kind="accumulator"))
    assert isinstance(horizontal.controller, Realisation)
    with pytest.raises(ParameterError, match=r"supply.kind = accumulator is not batched"):
        prepare_batch([system], horizontal.controller, horizontal.scenario, [1])


@pytest.fixture(scope="module")
def press_metered() -> MachineAxis:
    scenario = dataclasses.replace(preset("press-cycle"), duration=6.0)
    controller = build_metered("lqi", SYSTEM, OperatingCondition(), scenario, "auto")
    return MachineAxis("left", SYSTEM, controller, scenario)


def test_a_metered_axis_on_the_constant_source_is_its_single_run(
    press_metered: MachineAxis,
) -> None:
    """The sample-by-sample machine: the same physics and steps as a single run's."""
    single = simulate(SYSTEM, press_metered.controller, press_metered.scenario)
    run = simulate_machine([press_metered], Supply()).axes["left"]
    np.testing.assert_array_equal(run.state, single.state)
    np.testing.assert_array_equal(run.command, single.command)
    assert run.mode is not None and single.mode is not None
    np.testing.assert_array_equal(run.mode, single.mode)
    np.testing.assert_array_equal(run.rod_pressure_reference, single.rod_pressure_reference)


def test_metered_and_linear_axes_share_a_load_sensing_pump(
    press_metered: MachineAxis,
) -> None:
    scenario = press_metered.scenario
    linear = build("lqi", SYSTEM, OperatingCondition(), sample_time=scenario.sample_time)
    other = MachineAxis("right", SYSTEM, linear, scenario)
    run = simulate_machine([press_metered, other], Supply(kind="load-sensing"))
    assert all(axis.completed == scenario.samples for axis in run.axes.values())
    assert run.axes["left"].mode is not None and run.axes["right"].mode is None
    assert run.energy.residual_share <= 1e-4
