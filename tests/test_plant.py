"""The plant equations: regularisations, physics, and robustness over the domain."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smismo import plant
from smismo.params import ModelOptions, SystemParameters
from smismo.plant import PlantConstants

BAR = 1e5
WIDTH = 1e5


@given(st.floats(-5e7, 5e7))
def test_signed_sqrt_is_exact_outside_the_laminar_region(dp: float) -> None:
    if abs(dp) >= WIDTH:
        assert plant.signed_sqrt(dp, WIDTH) == math.copysign(math.sqrt(abs(dp)), dp)


def test_signed_sqrt_is_continuous_with_continuous_slope_at_the_boundary() -> None:
    for edge in (WIDTH, -WIDTH):
        inside, outside = edge * (1 - 1e-12), edge * (1 + 1e-12)
        assert plant.signed_sqrt(inside, WIDTH) == pytest.approx(
            plant.signed_sqrt(outside, WIDTH), rel=1e-9
        )
        assert plant.signed_sqrt_slope(inside, WIDTH) == pytest.approx(
            plant.signed_sqrt_slope(outside, WIDTH), rel=1e-9
        )
    assert plant.signed_sqrt_slope(0.0, WIDTH) == pytest.approx(1.25 / math.sqrt(WIDTH))


@given(st.floats(-1e4, 1e4))
def test_signed_sqrt_inverse_inverts(y: float) -> None:
    dp = plant.signed_sqrt_inverse(y, WIDTH)
    assert plant.signed_sqrt(dp, WIDTH) == pytest.approx(y, rel=1e-9, abs=1e-9)


@given(st.floats(-1e6, 1e6))
def test_signed_sqrt_slope_matches_finite_difference(dp: float) -> None:
    h = 1e-3 * max(abs(dp), WIDTH) * 1e-3
    numeric = (plant.signed_sqrt(dp + h, WIDTH) - plant.signed_sqrt(dp - h, WIDTH)) / (2 * h)
    if abs(abs(dp) - WIDTH) > 2 * h:  # away from the (C1) joint
        assert plant.signed_sqrt_slope(dp, WIDTH) == pytest.approx(numeric, rel=1e-5)


def test_smooth_sign_is_exact_outside_and_odd_inside() -> None:
    width = 1e-3
    assert plant.smooth_sign(0.03, width) == 1.0
    assert plant.smooth_sign(-0.03, width) == -1.0
    assert plant.smooth_sign(0.0, width) == 0.0
    assert plant.smooth_sign(0.5e-3, width) == -plant.smooth_sign(-0.5e-3, width)
    assert plant.smooth_sign(width * (1 - 1e-9), width) == pytest.approx(1.0, abs=1e-12)


def test_bulk_modulus_without_air_is_beta_0() -> None:
    c = plant.plant_constants(_with_air(0.0))
    for p in (0.0, 20 * BAR, 200 * BAR):
        assert plant.bulk_modulus(p, c) == 1.6e9
        assert plant.bulk_modulus_slope(p, c) == 0.0


def test_bulk_modulus_with_air_follows_thesis_eq_4_9(constants: PlantConstants) -> None:
    # eq. 4.9 evaluated by hand at 20 bar gauge, 1 % air, p_atm = 1 bar
    p, p_atm, eps_a = 20 * BAR, 1 * BAR, 0.01
    eps = 1 / ((1 - eps_a) / eps_a * (p_atm / (p_atm + p)) ** (-1 / 1.4) + 1)
    expected = 1 / (1 / 1.6e9 + eps / (1.4 * (p_atm + p)))
    assert plant.bulk_modulus(p, constants) == pytest.approx(expected, rel=1e-12)
    # beta_e grows with pressure towards beta_0, and air lowers it a lot at low pressure
    values = [plant.bulk_modulus(q * BAR, constants) for q in (0, 10, 50, 100, 200)]
    assert values == sorted(values)
    assert values[0] < 0.05 * 1.6e9 and values[-1] > 0.9 * 1.6e9


@pytest.mark.parametrize("air", [0.0, 0.01, 0.2])
def test_bulk_modulus_slope_matches_finite_difference(air: float) -> None:
    c = plant.plant_constants(_with_air(air))
    for p in (-0.95 * BAR, -0.5 * BAR, 0.0, 3 * BAR, 20 * BAR, 150 * BAR):
        h = 1.0
        numeric = (plant.bulk_modulus(p + h, c) - plant.bulk_modulus(p - h, c)) / (2 * h)
        assert plant.bulk_modulus_slope(p, c) == pytest.approx(numeric, rel=1e-5, abs=1e-3)


def test_bulk_modulus_vanishes_at_absolute_vacuum(constants: PlantConstants) -> None:
    assert plant.bulk_modulus(-1.0 * BAR, constants) == 0.0
    assert plant.bulk_modulus(-2.0 * BAR, constants) == 0.0
    c0 = plant.plant_constants(_with_air(0.0))
    assert plant.bulk_modulus(-1.0 * BAR + 1.0, c0) < 1e-3 * 1.6e9


def test_valve_flows_follow_spec_branches(constants: PlantConstants) -> None:
    c = constants
    k = c.piston_flow_gain
    p_s, p_t = c.supply_pressure, c.tank_pressure
    q_p, q_r = plant.valve_flows(0.5, 0.25, 80 * BAR, 20 * BAR, c)
    assert q_p == pytest.approx(k * 0.5 * math.sqrt(p_s - 80 * BAR))
    assert q_r == pytest.approx(k * 0.25 * math.sqrt(20 * BAR - p_t))
    q_p, q_r = plant.valve_flows(-0.5, -0.25, 80 * BAR, 20 * BAR, c)
    assert q_p == pytest.approx(-k * 0.5 * math.sqrt(80 * BAR - p_t))  # chamber -> tank
    assert q_r == pytest.approx(-k * 0.25 * math.sqrt(p_s - 20 * BAR))  # supply -> chamber
    # k_v = Q_n / sqrt(dp_n): the rated flow at the rated pressure drop
    q_rated, _ = plant.valve_flows(1.0, 0.0, p_s - 35 * BAR, 0.0, c)
    assert q_rated == pytest.approx(40e-3 / 60)


def test_commands_are_clipped_to_the_valve_range(constants: PlantConstants) -> None:
    state = np.array([0.9, 0.0, 80 * BAR, 20 * BAR])
    wide = plant.state_derivative(state, np.array([3.0, -7.0]), 0.0, constants)
    full = plant.state_derivative(state, np.array([1.0, -1.0]), 0.0, constants)
    np.testing.assert_array_equal(wide, full)


def test_end_stops_push_back_and_only_push(constants: PlantConstants) -> None:
    assert plant.end_stop_force(0.5, 0.1, constants) == 0.0
    assert plant.end_stop_force(-1e-4, 0.0, constants) > 0.0
    assert plant.end_stop_force(constants.stroke + 1e-4, 0.0, constants) < 0.0
    # leaving the stop quickly: the damper would pull, but a stop only pushes
    assert plant.end_stop_force(-1e-6, 1.0, constants) == 0.0
    v_p, v_r = plant.chamber_volumes(-0.01, constants)
    assert v_p == constants.dead_volume_piston
    v_p, v_r = plant.chamber_volumes(constants.stroke + 0.01, constants)
    assert v_r == constants.dead_volume_rod


def test_vertical_mounting_adds_the_weight(thesis: SystemParameters) -> None:
    horizontal = plant.plant_constants(thesis)
    vertical = plant.plant_constants(thesis.with_mounting(vertical=True))
    args = (0.9, 0.03, 100 * BAR, 20 * BAR, 0.0)
    difference = plant.piston_force(*args, horizontal) - plant.piston_force(*args, vertical)
    assert difference == pytest.approx(12_000 * 9.81)


def test_spool_dynamics_follow_the_d633_transfer_function() -> None:
    system = dataclasses.replace(SystemParameters(), model=ModelOptions(spool_dynamics=True))
    c = plant.plant_constants(system)
    state = np.array([0.9, 0.0, 80 * BAR, 20 * BAR, 0.2, 0.0, 0.3, 0.0])
    rate = plant.state_derivative(state, np.array([0.7, 0.3]), 0.0, c)
    assert rate[5] == pytest.approx(1.24e5 * (0.7 - 0.2))
    assert rate[7] == pytest.approx(0.0)
    assert c.piston_spool_damping * 2 * c.piston_spool_frequency == pytest.approx(498.0)


# --- robustness over the physical domain (property-based) ---------------------------

_STROKE = SystemParameters().cylinder.stroke
_SUPPLY = SystemParameters().supply.supply_pressure
_positions = st.one_of(
    st.floats(0.0, _STROKE), st.sampled_from([0.0, _STROKE, -1e-3, _STROKE + 1e-3])
)
_pressures = st.one_of(
    st.floats(0.0, _SUPPLY), st.sampled_from([0.0, 3 * BAR, _SUPPLY, -0.99 * BAR, -1 * BAR])
)
_openings = st.one_of(st.floats(-1.0, 1.0), st.sampled_from([-1.0, 0.0, 1.0]))
_velocities = st.one_of(st.floats(-1.0, 1.0), st.just(0.0))
_air = st.sampled_from([0.0, 0.01, 0.5])


@settings(max_examples=400, deadline=None)
@given(_positions, _velocities, _pressures, _pressures, _openings, _openings, _air, st.booleans())
def test_plant_is_finite_everywhere_in_the_domain(
    x_p: float,
    v: float,
    p_p: float,
    p_r: float,
    x_vp: float,
    x_vr: float,
    air: float,
    spool: bool,
) -> None:
    system = _with_air(air)
    system = dataclasses.replace(system, model=ModelOptions(spool_dynamics=spool))
    c = plant.plant_constants(system)
    state = [x_p, v, p_p, p_r] + ([x_vp, 0.0, x_vr, 0.0] if spool else [])
    x = np.array(state)
    u = np.array([x_vp, x_vr])
    rate = plant.state_derivative(x, u, 100e3, c)
    a, b, e = plant.state_jacobian(x, u, 100e3, c)
    for array in (rate, a, b, e):
        assert np.all(np.isfinite(array))


@given(_pressures, _pressures, _openings, _openings)
def test_zero_pressure_difference_gives_zero_flow_and_finite_slope(
    p_p: float, p_r: float, x_vp: float, x_vr: float
) -> None:
    c = plant.plant_constants(SystemParameters())
    # pressures equal to the line each valve connects to: no flow
    line_p = c.supply_pressure if x_vp >= 0 else c.tank_pressure
    line_r = c.tank_pressure if x_vr >= 0 else c.supply_pressure
    q_p, q_r = plant.valve_flows(x_vp, x_vr, line_p, line_r, c)
    assert q_p == 0.0 and q_r == 0.0
    a, _, _ = plant.state_jacobian(
        np.array([0.9, 0.0, line_p, line_r]), np.array([x_vp, x_vr]), 0.0, c
    )
    assert np.all(np.isfinite(a))


def _with_air(air: float) -> SystemParameters:
    system = SystemParameters()
    return dataclasses.replace(system, fluid=dataclasses.replace(system.fluid, air_content=air))
