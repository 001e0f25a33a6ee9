"""The linear model: thesis poles, the docs' closed form, and the numerical Jacobian."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.typing import NDArray

from smismo import plant
from smismo.linear import linearise, modes
from smismo.params import ModelOptions, SystemParameters
from smismo.thesis.numbers import THESIS as _THESIS
from smismo.trim import OperatingPoint, find_operating_point, steady_state

THESIS = _THESIS["poles"]


def _system(air: float = 0.01, *, vertical: bool = False, spool: bool = False) -> SystemParameters:
    system = SystemParameters().with_mounting(vertical=vertical)
    return dataclasses.replace(
        system,
        fluid=dataclasses.replace(system.fluid, air_content=air),
        model=ModelOptions(spool_dynamics=spool),
    )


def _point(
    system: SystemParameters, velocity: float = 0.03, position: float | None = None
) -> OperatingPoint:
    if velocity > 0:
        return find_operating_point(
            system, velocity=velocity, external_force=100e3, position=position, rod_pressure=20e5
        )
    piston_pressure = 155e5 if system.load.vertical else 80e5  # thesis Tables A.2, A.3
    return find_operating_point(
        system,
        velocity=velocity,
        external_force=100e3,
        position=position,
        piston_pressure=piston_pressure,
    )


def test_poles_at_the_linearisation_point_with_one_percent_air() -> None:
    expected = THESIS["air_1_percent_linearisation_point"]
    found = modes(linearise(_point(_system(0.01))))
    real = found.poles[np.abs(found.poles.imag) < 1e-9]
    complex_ = found.poles[found.poles.imag > 0]
    assert len(real) == 1 and len(complex_) == 1
    assert real[0].real == pytest.approx(expected["real"], rel=0.02)
    assert complex_[0].real == pytest.approx(expected["complex"][0], rel=0.02)
    assert complex_[0].imag == pytest.approx(expected["complex"][1], rel=0.02)


@pytest.mark.parametrize("position", ["0.185", "0.928"])
def test_complex_pole_frequency_along_the_stroke_without_air(position: str) -> None:
    found = modes(linearise(_point(_system(0.0), position=float(position))))
    complex_frequency = found.natural_frequency[np.abs(found.poles.imag) > 0][0]
    assert complex_frequency == pytest.approx(
        THESIS["air_0_complex_pole_frequency"][position], rel=0.02
    )


def test_damping_and_frequency_are_consistent() -> None:
    found = modes(linearise(_point(_system())))
    np.testing.assert_allclose(found.natural_frequency, np.abs(found.poles))
    np.testing.assert_allclose(found.damping, -found.poles.real / np.abs(found.poles))
    assert np.all(found.poles.real < 0)


def test_matches_spec_section_3_closed_form(linearisation_point: OperatingPoint) -> None:
    op = linearisation_point
    s = op.system
    A_p, A_r = s.cylinder.piston_area, s.cylinder.rod_area
    m, B_v, k_v = s.load.mass, s.load.viscous_friction, s.piston_valve.flow_gain
    p_s, p_t = s.supply.supply_pressure, s.supply.tank_pressure
    c = plant.plant_constants(s)
    beta_p, beta_r = (
        plant.bulk_modulus(op.piston_pressure, c),
        plant.bulk_modulus(op.rod_pressure, c),
    )
    V_p = s.cylinder.dead_volume_piston + A_p * op.position
    V_r = s.cylinder.dead_volume_rod + A_r * (s.cylinder.stroke - op.position)
    p_p, p_r, x_vp, x_vr = op.piston_pressure, op.rod_pressure, op.piston_opening, op.rod_opening
    A = np.array(
        [
            [-B_v / m, A_p / m, -A_r / m],
            [-beta_p * A_p / V_p, -beta_p / V_p * k_v * x_vp / (2 * math.sqrt(p_s - p_p)), 0],
            [beta_r * A_r / V_r, 0, -beta_r / V_r * k_v * x_vr / (2 * math.sqrt(p_r - p_t))],
        ]
    )
    B = np.array(
        [
            [0, 0],
            [beta_p / V_p * k_v * math.sqrt(p_s - p_p), 0],
            [0, -beta_r / V_r * k_v * math.sqrt(p_r - p_t)],
        ]
    )
    model = linearise(op)
    np.testing.assert_allclose(model.A, A, rtol=1e-12)
    np.testing.assert_allclose(model.B, B, rtol=1e-12)
    np.testing.assert_array_equal(model.C, np.eye(3))
    np.testing.assert_array_equal(model.D, np.zeros((3, 2)))


def test_named_signals_and_variants(linearisation_point: OperatingPoint) -> None:
    model = linearise(linearisation_point)
    assert model.state_labels == ["v", "p_p", "p_r"]
    assert model.input_labels == ["x_vp", "x_vr"]
    assert model.output_labels == ["v", "p_p", "p_r"]
    full = linearise(linearisation_point, include_position=True, include_load=True)
    assert full.state_labels == ["x_p", "v", "p_p", "p_r"]
    assert full.input_labels == ["x_vp", "x_vr", "F_ext"]
    # at a steady state x_p is a pure integrator of v: its column is zero
    np.testing.assert_allclose(full.A[:, 0], 0.0, atol=1e-6)  # vs. entries of 1e9 beside it
    assert full.A[0, 1] == 1.0
    assert full.B[1, 2] == pytest.approx(-1 / 12_000)
    np.testing.assert_allclose(full.A[1:, 1:], model.A)


def _numerical_jacobian(
    x: NDArray[np.float64], u: NDArray[np.float64], force: float, c: plant.PlantConstants
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Central differences with steps scaled to each variable."""
    scale = np.array([1.0, 0.1, 1e7, 1e7, 1.0, 100.0, 1.0, 100.0])[: x.size]
    a = np.empty((x.size, x.size))
    for j in range(x.size):
        h = 1e-6 * max(abs(x[j]), scale[j])
        step = np.zeros_like(x)
        step[j] = h
        a[:, j] = (
            plant.state_derivative(x + step, u, force, c)
            - plant.state_derivative(x - step, u, force, c)
        ) / (2 * h)
    b = np.empty((x.size, 2))
    for j in range(2):
        h = 1e-6
        step = np.zeros(2)
        step[j] = h
        b[:, j] = (
            plant.state_derivative(x, u + step, force, c)
            - plant.state_derivative(x, u - step, force, c)
        ) / (2 * h)
    return a, b


def _assert_columns_close(
    analytic: NDArray[np.float64], numeric: NDArray[np.float64], rtol: float
) -> None:
    """Each column agrees to ``rtol`` relative to that column's largest entry."""
    for j in range(analytic.shape[1]):
        scale = max(np.max(np.abs(numeric[:, j])), 1e-300)
        np.testing.assert_allclose(
            analytic[:, j], numeric[:, j], rtol=0, atol=rtol * scale, err_msg=f"column {j}"
        )


CASES = [
    pytest.param(0.03, False, False, id="outwards-horizontal"),
    pytest.param(-0.03, False, False, id="inwards-horizontal"),
    pytest.param(0.03, True, False, id="outwards-vertical"),
    pytest.param(-0.03, True, False, id="inwards-vertical"),
    pytest.param(0.03, False, True, id="outwards-spool-dynamics"),
]


@pytest.mark.parametrize(("velocity", "vertical", "spool"), CASES)
def test_analytic_jacobian_equals_numerical_at_trimmed_points(
    velocity: float, vertical: bool, spool: bool
) -> None:
    system = _system(0.01, vertical=vertical, spool=spool)
    op = _point(system, velocity)
    c = plant.plant_constants(system)
    a, b, _ = plant.state_jacobian(op.state(), op.command(), op.external_force, c)
    a_num, b_num = _numerical_jacobian(op.state(), op.command(), op.external_force, c)
    _assert_columns_close(a, a_num, 1e-5)
    _assert_columns_close(b, b_num, 1e-5)
    np.testing.assert_allclose(
        plant.state_derivative(op.state(), op.command(), op.external_force, c)[1:], 0.0, atol=1e-6
    )


@pytest.mark.parametrize("air", [0.0, 0.01])
def test_analytic_jacobian_equals_numerical_away_from_steady_state(air: float) -> None:
    """Off equilibrium the bulk-modulus slope and volume terms count too."""
    system = _system(air)
    c = plant.plant_constants(system)
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = np.array(
            [
                rng.uniform(0.05, 1.8),
                rng.uniform(-0.1, 0.1),
                rng.uniform(5e5, 2e7),
                rng.uniform(5e5, 2e7),
            ]
        )
        u = rng.uniform(-0.95, 0.95, size=2)
        a, b, _ = plant.state_jacobian(x, u, 50e3, c)
        a_num, b_num = _numerical_jacobian(x, u, 50e3, c)
        _assert_columns_close(a, a_num, 1e-5)
        _assert_columns_close(b, b_num, 1e-5)


def test_linearise_at_fixed_openings_point() -> None:
    op = steady_state(_system(), openings=(0.5, 0.25), external_force=100e3)
    model = linearise(op)
    assert np.all(modes(model).poles.real < 0)
