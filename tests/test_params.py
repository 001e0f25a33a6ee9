from __future__ import annotations

import dataclasses
import math

import pytest

from smismo.errors import ParameterError
from smismo.params import (
    Cylinder,
    Fluid,
    Load,
    ModelOptions,
    OperatingCondition,
    Supply,
    SystemParameters,
    Valve,
)


def test_thesis_preset_is_the_default() -> None:
    system = SystemParameters()
    assert system.cylinder.piston_area == pytest.approx(1.5394e-2, rel=1e-4)
    assert system.cylinder.rod_area == pytest.approx(9.0321e-3, rel=1e-4)
    assert system.cylinder.mid_stroke == pytest.approx(0.928)
    assert system.piston_valve.flow_gain == pytest.approx(3.5635e-7, rel=1e-4)
    assert system.rod_valve.flow_gain == system.piston_valve.flow_gain
    assert system.piston_valve.spool_natural_frequency**2 == pytest.approx(1.24e5)
    assert system.fluid.air_content == 0.01
    assert system.supply.supply_pressure == 210e5 and system.supply.tank_pressure == 3e5
    assert system.load.mass == 12_000 and system.load.weight_force == 0.0
    assert system.with_mounting(vertical=True).load.weight_force == pytest.approx(12_000 * 9.81)
    assert system.with_mounting(vertical=True).load.vertical


def test_parameters_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        SystemParameters().load.mass = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (
            lambda: Cylinder(piston_diameter=0.0),
            r"cylinder.piston_diameter = 0 m is out of range: allowed \(0, inf\)",
        ),
        (lambda: Cylinder(rod_diameter=-0.01), r"cylinder.rod_diameter = -0.01 m is out of range"),
        (
            lambda: Cylinder(rod_diameter=0.14),
            r"cylinder.rod_diameter = 0.14 m: must be smaller than "
            r"cylinder.piston_diameter = 0.14 m",
        ),
        (lambda: Cylinder(stroke=math.nan), r"cylinder.stroke = nan m is out of range"),
        (lambda: Cylinder(dead_volume_rod=0.0), r"cylinder.dead_volume_rod"),
        (lambda: Load(mass=0.0), r"load.mass = 0 kg is out of range: allowed \(0, inf\)"),
        (lambda: Load(mass=math.inf), r"load.mass = inf kg"),
        (
            lambda: Load(viscous_friction=-1.0),
            r"load.viscous_friction = -1 N s/m is out of range: allowed \[0, inf\)",
        ),
        (
            lambda: Load(inclination=2.0),
            r"load.inclination = 2 rad is out of range: allowed \[-1.5708, 1.5708\]",
        ),
        (
            lambda: Fluid(air_content=1.0),
            r"fluid.air_content = 1 is out of range: allowed \[0, 1\)",
        ),
        (
            lambda: Fluid(air_content=-0.1),
            r"fluid.air_content = -0.1 is out of range: allowed \[0, 1\)",
        ),
        (lambda: Fluid(bulk_modulus=math.nan), r"fluid.bulk_modulus = nan Pa"),
        (
            lambda: Supply(tank_pressure=210e5),
            r"supply.tank_pressure = 2.1e\+07 Pa: must be below supply.supply_pressure",
        ),
        (lambda: Supply(supply_pressure=-1.0), r"supply.supply_pressure = -1 Pa is out of range"),
        (lambda: Valve(nominal_flow=0.0), r"valve.nominal_flow = 0 m\^3/s is out of range"),
        (lambda: ModelOptions(laminar_pressure=0.0), r"model.laminar_pressure = 0 Pa"),
        (
            lambda: ModelOptions(spool_dynamics="yes"),  # type: ignore[arg-type]
            r"model.spool_dynamics = 'yes' is not true or false",
        ),
        (
            lambda: Load(mass="heavy"),  # type: ignore[arg-type]
            r"load.mass = 'heavy' is not a number",
        ),
        (lambda: Load(mass=True), r"load.mass = True is not a number"),
        (
            lambda: OperatingCondition(rod_pressure=None),
            r"exactly one of rod_pressure and piston_pressure",
        ),
        (
            lambda: OperatingCondition(position=-1.0),
            r"operating_point.position = -1 m is out of range",
        ),
    ],
)
def test_invalid_values_name_parameter_value_and_range(factory: object, message: str) -> None:
    assert callable(factory)
    with pytest.raises(ParameterError, match=message):
        factory()


def test_integers_are_accepted_as_floats() -> None:
    load = Load(mass=1000)
    assert isinstance(load.mass, float) and load.mass == 1000.0


def test_operating_condition_given_pressure() -> None:
    condition = OperatingCondition().with_given_pressure(piston=80e5)
    assert condition.piston_pressure == 80e5 and condition.rod_pressure is None
    assert OperatingCondition().with_given_pressure() == OperatingCondition()


def test_without_friction() -> None:
    load = SystemParameters().without_friction().load
    assert load.viscous_friction == 0.0 and load.coulomb_friction == 0.0
