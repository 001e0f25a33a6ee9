"""The supplies compared on a machine's duty cycle, and the planned supply pressure."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from smismo.analysis.mode_ranges import MODES, lines_mode
from smismo.cli import main
from smismo.control.metering_modes import PressurePlanner
from smismo.control.supply_plan import required_supply_pressure, supply_plan
from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.scenario.machines import MACHINES, machine_duty
from smismo.study.supplies import BASELINE, SUPPLY_CASES, SupplyRun, supply_comparison
from smismo.units import BAR

SYSTEM = SystemParameters()


def test_the_need_of_an_extending_axis_is_its_load_pressure_and_valve_drop() -> None:
    cylinder, valve = SYSTEM.cylinder, SYSTEM.piston_valve
    v, force, p_r = 0.03, 100e3, 20.0 * BAR
    need = required_supply_pressure(SYSTEM, np.array([v]), np.array([force]), np.array([p_r]))
    friction = SYSTEM.load.viscous_friction * v + SYSTEM.load.coulomb_friction
    load_pressure = (force + friction + cylinder.rod_area * p_r) / cylinder.piston_area
    opening = PressurePlanner().opening
    drop = (cylinder.piston_area * v / (valve.flow_gain * opening)) ** 2
    assert need[0] == pytest.approx(load_pressure + drop, rel=1e-12)


def test_a_retracting_axis_needs_only_its_rod_pressure_and_drop() -> None:
    need = required_supply_pressure(
        SYSTEM, np.array([-0.03]), np.array([100e3]), np.array([20.0 * BAR])
    )
    assert 20.0 * BAR < need[0] < 30.0 * BAR


def test_the_plan_is_the_highest_need_ahead_within_the_supply() -> None:
    samples = 1000
    velocities = np.zeros((2, samples))
    velocities[0, 600:] = 0.03  # the first axis starts extending at 0.6 s
    forces = np.full((2, samples), 50e3)
    rods = np.full((2, samples), 20.0 * BAR)
    plan = supply_plan([SYSTEM, SYSTEM], velocities, forces, rods, 1e-3, lead=0.1)
    assert plan[599] == plan[500] > plan[499]  # risen 0.1 s before the motion
    assert plan.max() <= SYSTEM.supply.supply_pressure
    with pytest.raises(ParameterError, match="lead"):
        supply_plan([SYSTEM], velocities[:1], forces[:1], rods[:1], 1e-3, lead=-1.0)


def test_every_machine_s_axes_share_one_clock() -> None:
    for name in MACHINES:
        duty = machine_duty(name)
        assert len(duty) == 2
        assert len({(a.scenario.sample_time, a.scenario.samples) for a in duty}) == 1
    with pytest.raises(ParameterError, match="unknown machine 'crane'"):
        machine_duty("crane")


@pytest.fixture(scope="module")
def press() -> list[SupplyRun]:
    return supply_comparison("twin-press")


def test_every_case_runs_the_whole_cycle_and_its_balance_closes(press: list[SupplyRun]) -> None:
    assert [run.case for run in press] == list(SUPPLY_CASES)
    for run in press:
        assert run.completed, run.label
        assert run.result.energy.residual_share <= 5e-3, run.label  # the 0.5 %


def test_the_supply_that_follows_the_load_takes_the_least(press: list[SupplyRun]) -> None:
    shaft = {run.case: run.result.energy.shaft for run in press}
    sensing = ("lqi", "load-sensing", False)
    fixed = ("lqi", "fixed-relief", False)
    assert shaft[sensing] < shaft[("lqi", "constant", False)] < shaft[fixed]
    assert shaft[BASELINE] < shaft[("lqi", "constant", False)]
    # what the docs say of the press: SMISMO on load sensing takes less than the baseline
    assert shaft[sensing] < 0.8 * shaft[BASELINE]


def test_smismo_machine_prints_and_writes_the_comparison(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "press"
    assert main(["machine", "--machine", "twin-press", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "shaft energy saved against coupled metering on load sensing [%]" in printed
    with (out / "supplies.csv").open(newline="") as handle:
        rows = {row[0]: row[1:] for row in csv.reader(handle)}
    assert len(rows["quantity"]) == len(SUPPLY_CASES)
    assert rows["shaft energy saved against coupled metering on load sensing [%]"][-1] == "0.0"
    assert (out / "supplies.png").stat().st_size > 0
    assert (out / "supply_detail.svg").stat().st_size > 0


def test_the_valves_lines_name_their_metering_mode() -> None:
    openings = np.array([[0.5, 0.3], [-0.5, -0.3], [0.5, -0.3], [-0.5, 0.3], [-0.5, 0.3],
                         [0.0, 0.3]])  # fmt: skip
    velocity = np.array([0.1, -0.1, 0.1, 0.1, -0.1, 0.0])
    names = [list(MODES)[k] if k >= 0 else "held" for k in lines_mode(openings, velocity)]
    assert names == ["extension", "retraction", "high-side regeneration",
                     "low-side regeneration, extending", "low-side regeneration, retracting",
                     "held"]  # fmt: skip
