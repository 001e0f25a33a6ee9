"""Operating points against the thesis (its Tables 4.1, 6.1-6.11, A.2-A.6)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smismo import plant
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import SystemParameters
from smismo.thesis.numbers import THESIS as _THESIS
from smismo.trim import find_operating_point, steady_state

BAR = 1e5
THESIS = {**_THESIS["operating_points"], "table_4_1": _THESIS["table_4_1"]}


def _solve(system: SystemParameters, row: dict[str, Any]) -> Any:
    given_pressure = {
        f"{'rod' if row['given'] == 'p_r' else 'piston'}_pressure": row[row["given"]] * BAR
    }
    return find_operating_point(
        system.with_mounting(vertical=row["vertical"]),
        velocity=row["v"],
        external_force=row["F_ext"] * 1e3,
        **given_pressure,
    )


@pytest.mark.parametrize("row", THESIS["rows"], ids=[row["case"] for row in THESIS["rows"]])
def test_operating_points_reproduce_the_thesis(
    thesis: SystemParameters, row: dict[str, Any]
) -> None:
    op = _solve(thesis, row)
    # bar; the thesis' vertical numbers imply a weight of about 118.5 kN, not 117.7 kN
    pressure_tolerance = 1.0 if row["vertical"] else 0.3
    assert op.piston_pressure / BAR == pytest.approx(row["p_p"], abs=pressure_tolerance)
    assert op.rod_pressure / BAR == pytest.approx(row["p_r"], abs=pressure_tolerance)
    assert op.piston_opening == pytest.approx(row["x_vp"], abs=0.006)
    assert op.rod_opening == pytest.approx(row["x_vr"], abs=0.006)


@pytest.mark.parametrize("row", THESIS["rows"], ids=[row["case"] for row in THESIS["rows"]])
def test_plant_is_at_rest_at_every_trimmed_point(
    thesis: SystemParameters, row: dict[str, Any]
) -> None:
    op = _solve(thesis, row)
    c = plant.plant_constants(op.system)
    rate = plant.state_derivative(op.state(), op.command(), op.external_force, c)
    assert rate[0] == op.velocity
    assert abs(rate[1]) < 1e-12  # m/s^2
    assert abs(rate[2]) < 1e-6 and abs(rate[3]) < 1e-6  # Pa/s, of pressures ~1e7 Pa


def test_table_4_1_fully_open_valves(thesis: SystemParameters) -> None:
    expected = THESIS["table_4_1"]
    op = steady_state(thesis.without_friction(), openings=(1.0, 1.0), external_force=0.0)
    assert round(op.piston_pressure / BAR, 2) == expected["p_p"]
    assert round(op.rod_pressure / BAR, 2) == expected["p_r"]
    assert round(op.piston_flow, 5) == expected["Q_p"]
    assert round(op.rod_flow, 5) == expected["Q_r"]
    assert round(op.velocity, 3) == expected["v"]


def test_fixed_openings_agree_with_velocity_trim(thesis: SystemParameters) -> None:
    target = find_operating_point(thesis, velocity=0.03, external_force=100e3, rod_pressure=20e5)
    settled = steady_state(
        thesis, openings=(target.piston_opening, target.rod_opening), external_force=100e3
    )
    assert settled.velocity == pytest.approx(0.03, rel=1e-9)
    assert settled.piston_pressure == pytest.approx(target.piston_pressure, rel=1e-9)
    assert settled.rod_pressure == pytest.approx(target.rod_pressure, rel=1e-9)


def test_negative_openings_move_inwards(thesis: SystemParameters) -> None:
    op = steady_state(thesis, openings=(-0.25, -0.5), external_force=100e3)
    assert op.velocity < 0
    rate = plant.state_derivative(
        op.state(), op.command(), op.external_force, plant.plant_constants(thesis)
    )
    assert np.max(np.abs(rate[1:])) < 1e-5


def test_one_valve_closed_holds_still(thesis: SystemParameters) -> None:
    op = steady_state(thesis, openings=(0.0, 0.5), external_force=50e3)
    assert op.velocity == 0.0
    assert op.rod_pressure == pytest.approx(thesis.supply.tank_pressure)
    rate = plant.state_derivative(
        op.state(), op.command(), op.external_force, plant.plant_constants(thesis)
    )
    np.testing.assert_allclose(rate, 0.0, atol=1e-9)


def test_unreachable_speed_at_270kn_is_rejected_with_the_limit(thesis: SystemParameters) -> None:
    with pytest.raises(UnreachableOperatingPoint) as caught:
        find_operating_point(thesis, velocity=0.05, external_force=270e3, rod_pressure=20e5)
    error = caught.value
    assert error.quantity == "x_vp"
    assert error.limit == 1.0
    assert error.value == pytest.approx(1.48, abs=0.01)
    assert "x_vp" in str(error) and "+1" in str(error) and "0.48" in str(error)


def test_pressure_beyond_supply_is_rejected(thesis: SystemParameters) -> None:
    with pytest.raises(UnreachableOperatingPoint, match="above the supply 210 bar") as caught:
        find_operating_point(thesis, velocity=0.01, external_force=400e3, rod_pressure=20e5)
    assert caught.value.quantity == "p_p"


def test_negative_pressure_is_rejected(thesis: SystemParameters) -> None:
    with pytest.raises(UnreachableOperatingPoint, match="below 0 bar") as caught:
        find_operating_point(thesis, velocity=-0.03, external_force=300e3, piston_pressure=80e5)
    assert caught.value.quantity == "p_r"


def test_rod_pressure_at_tank_cannot_drain(thesis: SystemParameters) -> None:
    with pytest.raises(UnreachableOperatingPoint, match="rod valve cannot pass"):
        find_operating_point(thesis, velocity=0.03, external_force=0.0, rod_pressure=2e5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"velocity": 0.03, "external_force": 1e5, "rod_pressure": 20e5, "position": 2.0},
            "outside the stroke",
        ),
        ({"velocity": 0.03, "external_force": 1e5}, "exactly one"),
        (
            {"velocity": 0.03, "external_force": 1e5, "rod_pressure": 2e5, "piston_pressure": 8e6},
            "exactly one",
        ),
        (
            {"velocity": 0.03, "external_force": 1e5, "rod_pressure": 300e5},
            "allowed \\[0, 210\\] bar",
        ),
    ],
)
def test_bad_requests_are_parameter_errors(
    thesis: SystemParameters, kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ParameterError, match=message):
        find_operating_point(thesis, **kwargs)


def test_bad_openings_are_parameter_errors(thesis: SystemParameters) -> None:
    with pytest.raises(ParameterError, match=r"x_vp = 1\.5 is out of range"):
        steady_state(thesis, openings=(1.5, 0.5), external_force=0.0)
    with pytest.raises(ParameterError, match="both valves closed"):
        steady_state(thesis, openings=(0.0, 0.0), external_force=0.0)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-0.06, 0.06).filter(lambda v: abs(v) > 1e-4),
    st.floats(0.0, 200e3),
    st.floats(0.05, 1.8),
    st.booleans(),
)
def test_trim_is_a_rest_point_wherever_it_succeeds(
    velocity: float, load: float, position: float, vertical: bool
) -> None:
    system = SystemParameters().with_mounting(vertical=vertical)
    given_pressure: dict[str, Any] = (
        {"rod_pressure": 20e5} if velocity > 0 else {"piston_pressure": 80e5}
    )
    try:
        op = find_operating_point(
            system, velocity=velocity, external_force=load, position=position, **given_pressure
        )
    except UnreachableOperatingPoint:
        return
    rate = plant.state_derivative(op.state(), op.command(), load, plant.plant_constants(system))
    assert abs(rate[1]) < 1e-9
    assert abs(rate[2]) < 1e-5 * max(1.0, abs(op.piston_pressure)) and abs(rate[3]) < 1e-5 * max(
        1.0, op.rod_pressure
    )
