"""Metering modes in the loop: the pressure planner, the supervisor, the switching controller.

The planner's levels are checked against hand calculations of the valves' drops; the
closed loop on the press cycle (with resistive and overrunning phases) against the thesis'
LQI at 20 bar: the same tracking or better, the energy balance closed per mode, no
cavitation, a bumpless switch between modes of one direction, no chattering.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import pickle
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import numpy as np
import pytest

from smismo.control.catalogue import build
from smismo.control.metered import MeteredController, metered_controller
from smismo.control.metering_modes import MODE_NAMES, ModeSupervisor, PressurePlanner, valve_box
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.metrics import energy_balance, energy_by_mode, line_volumes, switching, valve_flows
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import SimulationResult, simulate
from smismo.study.engines import worker_pool
from smismo.study.savings import (
    QueuedSavings,
    build_metered,
    mode_summary,
    saving,
    saving_study,
)
from smismo.trim import find_operating_point
from smismo.units import BAR

SYSTEM = SystemParameters()
BASE = OperatingCondition()


def _drop(area: float, velocity: float, opening: float) -> float:
    """A valve's drop [Pa] passing ``area * velocity`` at ``opening`` of full (by hand)."""
    return float((area * velocity / (SYSTEM.rod_valve.flow_gain * opening)) ** 2)


def test_the_planned_levels_are_the_hand_calculations() -> None:
    planner = PressurePlanner()
    rod = SYSTEM.cylinder.rod_area
    supply, tank = SYSTEM.supply.supply_pressure, SYSTEM.supply.tank_pressure
    # Extension against 100 kN: the rod valve meters out to tank at 0.8 of its opening,
    # plus the least drop of 5 bar (the piston side needs less: 68 bar at most).
    extension = planner.target("extension", SYSTEM, 100e3, 0.03)
    assert extension == pytest.approx(tank + _drop(rod, 0.03, 0.8) + 5 * BAR, rel=1e-12)
    assert extension / BAR == pytest.approx(17.03, abs=0.01)
    # High-side regeneration: the rod chamber above the supply by its valve's drop.
    high_side = planner.target("high-side regeneration", SYSTEM, 0.0, 0.03)
    assert high_side == pytest.approx(supply + _drop(rod, 0.03, 0.8) + 5 * BAR, rel=1e-12)
    # Low-side regeneration, retracting at 10 mm/s: the rod chamber fills from the 3 bar
    # tank line, the least rod pressure is the cavitation margin's.
    low_side = planner.interval("low-side regeneration, retracting", SYSTEM, 100e3, -0.01)
    lowest = SYSTEM.model.cavitation_pressure + 2 * BAR - SYSTEM.fluid.atmospheric_pressure
    assert low_side == pytest.approx((lowest, tank - _drop(rod, 0.01, 0.8)), rel=1e-12)
    # ... which 30 mm/s cannot hold: the drop (9 bar) exceeds the tank pressure.
    assert math.isnan(planner.target("low-side regeneration, retracting", SYSTEM, 100e3, -0.03))
    # A fixed level replaces the powered modes' planned one only.
    fixed = PressurePlanner(level=20 * BAR)
    assert fixed.target("retraction", SYSTEM, 100e3, -0.03) == 20 * BAR
    assert fixed.target("high-side regeneration", SYSTEM, 0.0, 0.03) == high_side


def test_the_reference_moves_at_its_rates_and_under_the_mode_s_top() -> None:
    planner = PressurePlanner(rate=100 * BAR)
    t = 1e-3
    assert planner.step(20 * BAR, 50 * BAR, (0.0, 300 * BAR), t) == pytest.approx(20.1 * BAR)
    assert planner.step(20 * BAR, 10 * BAR, (0.0, 300 * BAR), t) == pytest.approx(19.9 * BAR)
    # a rise only the motion can make goes at its rate (here 20 bar/s)
    slow = planner.step(20 * BAR, 50 * BAR, (0.0, 300 * BAR), t, passive=(1, 20 * BAR))
    assert slow == pytest.approx(20.02 * BAR)
    # a load that lowers the top of the interval moves the reference at once
    assert planner.step(200 * BAR, 5 * BAR, (5 * BAR, 150 * BAR), t) == 150 * BAR
    assert planner.step(20 * BAR, math.nan, (math.nan, math.nan), t) == 20 * BAR


def test_the_supervisor_picks_the_cheapest_mode_with_hysteresis() -> None:
    planner, supervisor = PressurePlanner(), ModeSupervisor()
    assert supervisor.cheapest(+1, SYSTEM, planner, 0.0, 0.03) == "high-side regeneration"
    assert supervisor.cheapest(+1, SYSTEM, planner, 150e3, 0.03) == "extension"
    assert supervisor.cheapest(-1, SYSTEM, planner, 100e3, -0.01).startswith("low-side")
    assert supervisor.cheapest(-1, SYSTEM, planner, 0.0, -0.01) == "retraction"
    _, top = planner.interval("high-side regeneration", SYSTEM, 0.0, 0.03)
    high = next(
        f for f in np.arange(0.0, 200e3, 100.0)
        if not planner.holds("high-side regeneration", SYSTEM, f, 0.03, 0.0)
    )  # fmt: skip
    near = high - 5e3  # inside by 5 kN: kept when in use (exit 3 kN), not entered (10 kN)
    assert supervisor.cheapest(+1, SYSTEM, planner, near, 0.03) == "extension"
    current = "high-side regeneration"
    assert supervisor.cheapest(+1, SYSTEM, planner, near, 0.03, current) == current
    assert top > SYSTEM.supply.supply_pressure
    assert ModeSupervisor(modes=()).cheapest(+1, SYSTEM, planner, 0.0, 0.03) == "extension"


@pytest.mark.parametrize("level", [None, 25 * BAR])
def test_the_planner_bound_to_a_system_gives_the_planner_s_numbers(level: float | None) -> None:
    planner = PressurePlanner(level=level)
    for system in (SYSTEM, SYSTEM.with_mounting(vertical=True)):
        bound = planner.bound(system)
        # the same and new velocities in turn, either sign of zero: kept pressures reused
        for velocity in (0.03, 0.03, -0.02, 0.03, 0.0, -0.0, 0.05, -0.02):
            for force in (-50e3, 0.0, 100e3, 250e3):
                for mode in MODE_NAMES:
                    expected = planner.interval(mode, system, force, velocity)
                    found = bound.interval(mode, force, velocity)
                    np.testing.assert_array_equal(found, expected)
                    assert bound.target(mode, force, velocity) == expected[0] or math.isnan(
                        expected[0]
                    )
                    for margin in (0.0, 10e3):
                        held = planner.holds(mode, system, force, velocity, margin)
                        assert bound.holds(mode, force, velocity, margin) is held
                for direction in (1, -1):
                    cheapest = ModeSupervisor().cheapest(
                        direction, system, planner, force, velocity
                    )
                    assert (
                        ModeSupervisor().cheapest_of(direction, bound, force, velocity) == cheapest
                    )
    with pytest.raises(ParameterError, match="metering mode"):
        planner.bound(SYSTEM).interval("sideways", 0.0, 0.03)


def test_valve_lines_of_each_mode() -> None:
    assert valve_box("extension", 1.0) == ((0.0, 1.0), (0.0, 1.0))
    assert valve_box("retraction", 1.0) == ((-1.0, 0.0), (-1.0, 0.0))
    assert valve_box("high-side regeneration", 1.0) == ((0.0, 1.0), (-1.0, 0.0))
    assert valve_box("low-side regeneration, retracting", 1.0) == ((-1.0, 0.0), (0.0, 1.0))


def test_an_operating_point_on_given_lines() -> None:
    # High-side regeneration: the rod chamber above the supply, its valve on the supply line.
    op = find_operating_point(
        SYSTEM, velocity=0.03, external_force=50e3, rod_pressure=220 * BAR,
        lines=("supply", "supply"), over_pressure=0.1,
    )  # fmt: skip
    assert op.rod_opening < 0.0 < op.piston_opening
    assert op.rod_pressure > SYSTEM.supply.supply_pressure
    # the default picks the smaller opening: at this pressure, the tank line
    free = find_operating_point(
        SYSTEM, velocity=0.03, external_force=50e3, rod_pressure=200 * BAR
    )  # fmt: skip
    assert free.rod_opening > 0.0
    with pytest.raises(ParameterError, match="valve line 'pump'"):
        find_operating_point(SYSTEM, velocity=0.03, external_force=0.0, rod_pressure=20e5,
                             lines=("pump", None))  # type: ignore[arg-type]  # fmt: skip


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: PressurePlanner(opening=0.0), r"planner.opening = 0 .*allowed \(0, 1\]"),
        (lambda: PressurePlanner(rate=-1.0), "planner.rate"),
        (lambda: ModeSupervisor(modes=("float",)), "supervisor.modes: 'float' is not allowed"),
        (lambda: ModeSupervisor(exit_margin=2e4), "exit_margin.*at most force_hysteresis"),
        (lambda: metered_controller("mpc", SYSTEM, BASE), "mpc is not"),
        (lambda: valve_box("float", 1.0), "metering mode 'float': allowed extension"),
        (lambda: PressurePlanner().interval("up", SYSTEM, 0.0, 0.03), "metering mode 'up'"),
        (lambda: ModeSupervisor(modes=None), "supervisor.modes = None is not a list"),  # type: ignore[arg-type]
        (lambda: ModeSupervisor(modes="extension"), "is not a list of mode names"),  # type: ignore[arg-type]
        (
            lambda: ModeSupervisor().cheapest(0, SYSTEM, PressurePlanner(), 0.0, 0.0),
            r"direction = 0: allowed \+1",
        ),
    ],
)
def test_bad_settings_are_refused(make: object, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        make()  # type: ignore[operator]


@pytest.fixture(scope="module")
def press() -> tuple[SimulationResult, SimulationResult]:
    """The press cycle with the thesis' LQI (anti-windup) at 20 bar and with modes."""
    scenario = preset("press-cycle")
    normal = simulate(SYSTEM, build("lqi", SYSTEM, BASE, anti_windup=True), scenario)
    modes = simulate(SYSTEM, build_metered("lqi", SYSTEM, BASE, scenario, "auto",
                                           anti_windup=True), scenario)  # fmt: skip
    return normal, modes


def test_the_press_cycle_saves_energy_at_the_same_tracking(
    press: tuple[SimulationResult, SimulationResult],
) -> None:
    normal, modes = press
    assert modes.mode is not None and normal.mode is None
    used = {MODE_NAMES[c] for c in np.unique(modes.mode)}
    assert {"high-side regeneration", "low-side regeneration, retracting"} <= used
    error = [np.sqrt(np.mean((r.velocity - r.velocity_reference) ** 2)) for r in press]
    assert error[1] <= 1.1 * error[0]
    assert saving(modes, normal) > 0.1
    summary = mode_summary(modes, normal)
    assert summary.lowest_absolute_pressure > SYSTEM.model.cavitation_pressure + 1 * BAR
    assert summary.volumes["supply_regenerated"] > 1e-4  # m^3: high-side regeneration
    assert summary.volumes["tank_drawn"] > 1e-5  # low-side regeneration
    assert summary.switching.rate < 1.0  # per second, with the thesis' 10 % noise


def test_switches_within_a_direction_nearly_match_the_flow_without_noise() -> None:
    """The crossing to the new line passes nearly the same flow (at the filtered pressures).

    Without noise: with the thesis' 10 % noise the jump depends on the draws at the
    switch (0.1 to 26 l/min over six seeds of the press cycle).
    """
    scenario = dataclasses.replace(preset("press-cycle"), noise_level=0.0)
    normal = simulate(SYSTEM, build("lqi", SYSTEM, BASE, anti_windup=True), scenario)
    modes = simulate(SYSTEM, build_metered("lqi", SYSTEM, BASE, scenario, "auto",
                                           anti_windup=True), scenario)  # fmt: skip
    switching = mode_summary(modes, normal).switching
    assert switching.count >= 4
    assert switching.largest_flow_jump < 5e-5  # m^3/s (3 l/min; full flow at 30 mm/s 27.7)


def test_the_energy_balance_closes_in_each_mode(
    press: tuple[SimulationResult, SimulationResult],
) -> None:
    _, modes = press
    assert modes.mode is not None
    args = (modes.system, modes.time, modes.state, modes.openings, modes.external_force)
    total = energy_balance(*args)
    by_mode = energy_by_mode(*args, modes.mode, MODE_NAMES)
    for name in ("pump", "piston_valve_loss", "rod_valve_loss", "mechanical_work"):
        assert sum(getattr(e, name) for e in by_mode.values()) == pytest.approx(
            getattr(total, name), rel=1e-9
        )
    assert abs(total.residual) < 0.005 * total.pump
    for energy in by_mode.values():
        assert abs(energy.residual) < 0.005 * total.pump
    assert by_mode["low-side regeneration, retracting"].pump < 0.01 * total.pump


def test_each_valve_keeps_its_mode_s_line_while_moving(
    press: tuple[SimulationResult, SimulationResult],
) -> None:
    _, modes = press
    assert modes.mode is not None
    moving = np.abs(modes.velocity_reference) > ModeSupervisor().hold_velocity
    for code, name in enumerate(MODE_NAMES):
        inside = moving & (modes.mode == code)
        inside[np.nonzero(np.diff(modes.mode))[0] + 1] = False  # a switch's own sample
        (p_low, p_high), (r_low, r_high) = valve_box(name, 1.0)
        assert np.all((modes.command[inside, 0] >= p_low) & (modes.command[inside, 0] <= p_high))
        assert np.all((modes.command[inside, 1] >= r_low) & (modes.command[inside, 1] <= r_high))


def test_the_planned_reference_is_in_the_result(
    press: tuple[SimulationResult, SimulationResult],
) -> None:
    normal, modes = press
    assert np.all(normal.rod_pressure_reference == 20 * BAR)
    planned = modes.rod_pressure_reference
    # it starts at the scenario's 20 bar, one sample's rate limit away at most
    assert abs(planned[0] - 20 * BAR) <= 300 * BAR * 1e-3 * (1 + 1e-9)
    assert planned.max() > SYSTEM.supply.supply_pressure
    # it rises at the rate limit at most, but where a switch starts it at the pressure
    rises = np.diff(planned)
    assert modes.mode is not None
    rises[np.diff(modes.mode) != 0] = 0.0
    assert rises.max() <= 300 * BAR * 1e-3 * (1 + 1e-9)
    assert rises.max() > 0.9 * 300 * BAR * 1e-3


def test_volumes_and_switching_on_hand_made_arrays() -> None:
    time = np.arange(5) * 0.1
    mode = np.array([0, 0, 2, 2, 0])
    command = np.array([[0.5, 0.2], [0.5, 0.2], [0.5, -0.8], [0.5, -0.8], [0.5, 0.1]])
    v = np.full(5, 0.03)
    found = switching(time, mode, command, v, v, window=0.05)
    assert found.count == 2 and found.largest_command_jump == pytest.approx(1.0)
    assert found.most_in_a_second == 2 and found.largest_deviation == 0.0
    # one valve to supply passing in, the rod to supply passing out: all but the tank's
    state = np.tile([0.5, 0.03, 100e5, 215e5], (5, 1))
    openings = np.tile([0.5, -0.5], (5, 1))
    volumes = line_volumes(SYSTEM, time, state, openings)
    flows = valve_flows(SYSTEM, state, openings)
    assert volumes["supply_drawn"] == pytest.approx(flows[0, 0] * 0.4, rel=1e-12)
    assert volumes["supply_regenerated"] == pytest.approx(flows[0, 1] * 0.4, rel=1e-12)
    assert volumes["tank_drawn"] == 0.0


def test_the_controller_is_a_controller_of_its_own_kind() -> None:
    controller = build_metered("lqi", SYSTEM, BASE, preset("thesis-horizontal"), "powered")
    assert isinstance(controller, MeteredController)
    assert controller.name == "lqi-powered" and set(controller.laws) == {"extension", "retraction"}
    # its linear-law fields are its extension law's, designed at the planned pressure
    assert controller.reference_offset[1] == pytest.approx(
        PressurePlanner().target("extension", SYSTEM, BASE.external_force, BASE.velocity)
    )


def test_a_mode_that_cannot_be_designed_is_not_used() -> None:
    # Planning within 0.3 of a valve's opening, the rod chamber cannot fill from the 3 bar
    # tank line at any of the design speeds tried (a quarter of 30 mm/s needs a 4 bar drop).
    planner = PressurePlanner(opening=0.3)
    controller = metered_controller("lqi", SYSTEM, BASE, planner=planner)
    assert "low-side regeneration, retracting" not in controller.laws
    assert "low-side regeneration, retracting" not in controller.supervisor.modes
    assert "high-side regeneration" in controller.supervisor.modes


def test_a_diverged_run_saves_nothing_it_can_state(
    press: tuple[SimulationResult, SimulationResult],
) -> None:
    normal, modes = press
    cut = dataclasses.replace(modes, completed=modes.completed - 1)
    assert cut.diverged and math.isnan(saving(cut, normal))
    assert math.isnan(saving(normal, cut))


def test_the_flow_jump_counts_switches_within_a_direction() -> None:
    time = np.arange(6) * 0.1
    mode = np.array([0, 2, 2, 1, 1, 1])  # extension -> high-side (+1 both) -> retraction
    directions = np.array([1, 1, 1, -1, -1, -1])
    command = np.zeros((6, 2))
    flows = np.array([[1.0, 0.5], [1.2, 0.4], [1.2, 0.4], [-3.0, -2.0], [-3.0, -2.0], [0, 0]])
    v = np.full(6, 0.03)
    found = switching(time, mode, command, v, v, window=0.05, flows=flows, directions=directions)
    assert found.count == 2
    assert found.largest_flow_jump == pytest.approx(0.2)  # the reversal's 4.2 left out
    assert math.isnan(switching(time, mode, command, v, v).largest_flow_jump)


class _BrokenPool(concurrent.futures.Executor):
    """A pool whose workers were lost before the study began."""

    def submit(self, *_: object, **__: object) -> concurrent.futures.Future[Any]:
        raise BrokenProcessPool("the pool's workers were lost")


@pytest.mark.slow
def test_the_saving_study_on_worker_processes_is_the_one_run_here() -> None:
    scenario = dataclasses.replace(preset("press-cycle"), duration=6.0)
    here = saving_study(SYSTEM, BASE, scenario, 2, 11)
    with worker_pool(2) as pool:
        there = saving_study(SYSTEM, BASE, scenario, 2, 11, executor=pool)
        # queued on the pool, the draws wait there while this process goes on
        queued = QueuedSavings(SYSTEM, BASE, scenario, 2, 11, executor=pool)
        withdrawn = QueuedSavings(SYSTEM, BASE, scenario, 2, 12, executor=pool)
        withdrawn.close()  # its draws no worker had taken are withdrawn
        waiting = queued.finish()
        assert pool.submit(sum, (1, 2)).result() == 3  # the pool still works
    lost = saving_study(SYSTEM, BASE, scenario, 2, 11, executor=_BrokenPool())  # run here
    for field in ("saving", "rmse_ratio", "lowest_absolute_pressure", "residual_share"):
        np.testing.assert_array_equal(getattr(there, field), getattr(here, field))
        np.testing.assert_array_equal(getattr(waiting, field), getattr(here, field))
        np.testing.assert_array_equal(getattr(lost, field), getattr(here, field))
    assert here.saving.shape == (2,) and np.all(np.isfinite(here.saving))
    assert here.saving[0] != here.saving[1]  # two draws, two plants


@pytest.mark.parametrize("workers", [0, -1, 2.5, True])
def test_a_worker_pool_of_no_workers_is_refused(workers: object) -> None:
    with pytest.raises(ParameterError, match="workers"):
        worker_pool(workers)  # type: ignore[arg-type]


def test_an_unreachable_point_reaches_the_parent_process_as_it_was_raised() -> None:
    error = UnreachableOperatingPoint("beyond the valve", quantity="x_vr", value=1.2, limit=1.0)
    again = pickle.loads(pickle.dumps(error))
    assert isinstance(again, UnreachableOperatingPoint) and str(again) == "beyond the valve"
    assert (again.quantity, again.value, again.limit) == ("x_vr", 1.2, 1.0)
