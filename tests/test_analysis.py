"""System analysis (thesis chapter 6): RGA algebra, modes along the stroke, the thesis'
observations checked on the computed numbers."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from smismo.analysis import (
    coupling_along_stroke,
    default_frequencies,
    frequency_response,
    modes_along_stroke,
    pole_zero_map,
    relative_gain_array,
    rga_number,
    step_comparison,
    structural_properties,
)
from smismo.errors import ParameterError
from smismo.linear import linearise, state_matrices
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import find_operating_point, operating_point_for, steady_state

STROKE = 1.856
THESIS_POSITIONS = [0.185, 0.928, 1.67]
OMEGA = default_frequencies()
BASE = OperatingCondition()  # 0.03 m/s, 100 kN, p_r = 20 bar
INWARDS = OperatingCondition(velocity=-0.03, rod_pressure=None, piston_pressure=80e5)


def _system(air: float = 0.0, **load: float) -> SystemParameters:
    """The thesis system; chapter 6 used the constant bulk modulus."""
    system = SystemParameters()
    return dataclasses.replace(
        system,
        fluid=dataclasses.replace(system.fluid, air_content=air),
        load=dataclasses.replace(system.load, **load),
    )


def _peak(
    condition: OperatingCondition,
    positions: list[float],
    system: SystemParameters | None = None,
    outputs: str = "primary",
) -> np.ndarray:
    coupling = coupling_along_stroke(
        system or _system(), condition, positions, OMEGA, outputs=outputs
    )
    return np.asarray(coupling.rga_number.max(axis=1))


# --- RGA algebra ----------------------------------------------------------------------

_matrices = arrays(
    np.complex128,
    (3, 3),
    elements=st.complex_numbers(max_magnitude=10.0, allow_nan=False, allow_infinity=False),
)


_SUBNORMAL = np.full((3, 3), 2.22507386e-311 + 0j)
_SUBNORMAL[0, 0] = 0.0
"""A singular matrix whose determinant numpy computes as nan (found by hypothesis)."""


@settings(max_examples=200, deadline=None)
@given(_matrices)
@example(matrix=_SUBNORMAL)
def test_rga_rows_and_columns_sum_to_one(matrix: np.ndarray) -> None:
    with np.errstate(divide="ignore", invalid="ignore"):
        determinant = np.linalg.det(matrix)
    if not abs(determinant) >= 1e-3:  # singular or nearly: no RGA (nan-safe)
        return
    rga = relative_gain_array(matrix)
    np.testing.assert_allclose(rga.sum(axis=0), 1.0, atol=1e-8)
    np.testing.assert_allclose(rga.sum(axis=1), 1.0, atol=1e-8)


def test_rga_of_a_diagonal_plant_is_the_identity() -> None:
    a = np.diag([-1.0, -5.0])
    g = frequency_response(a, np.eye(2), np.eye(2), OMEGA)
    rga = relative_gain_array(g)
    np.testing.assert_allclose(rga, np.broadcast_to(np.eye(2), rga.shape), atol=1e-14)
    np.testing.assert_allclose(rga_number(rga), 0.0, atol=1e-14)


def test_rga_matches_the_2x2_closed_form() -> None:
    coupling = coupling_along_stroke(_system(), BASE, THESIS_POSITIONS, OMEGA)
    g = coupling.response
    closed = (
        g[..., 0, 0] * g[..., 1, 1] / (g[..., 0, 0] * g[..., 1, 1] - g[..., 0, 1] * g[..., 1, 0])
    )
    np.testing.assert_allclose(coupling.rga[..., 0, 0], closed, rtol=1e-9)
    np.testing.assert_allclose(coupling.rga[..., 0, 1], 1 - closed, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        coupling.rga_number, 2 * np.abs(1 - closed) + 2 * np.abs(1 - closed), rtol=1e-9
    )
    assert np.all(coupling.rga_number >= 0)


def test_dc_rga_matches_the_steady_state_gain_of_the_linear_model() -> None:
    op = operating_point_for(_system(0.01), BASE)
    model = linearise(op)
    dc = np.asarray(ct.dcgain(model))[[0, 2], :]  # outputs v, p_r
    coupling = coupling_along_stroke(_system(0.01), BASE, [op.position], [0.0])
    np.testing.assert_allclose(coupling.response[0, 0].real, dc, rtol=1e-10)
    np.testing.assert_allclose(coupling.rga[0, 0], relative_gain_array(dc), rtol=1e-10)


def test_dc_gain_matches_the_nonlinear_steady_state_sensitivity() -> None:
    """-A^-1 B equals how the fixed-opening steady state moves with the openings."""
    system = _system(0.01)
    op = operating_point_for(system, BASE)
    a, b, _ = state_matrices(op)
    gain = -np.linalg.solve(a, b)
    step = 1e-6
    for column in range(2):
        openings = np.array([op.piston_opening, op.rod_opening])
        up, down = openings.copy(), openings.copy()
        up[column] += step
        down[column] -= step
        plus = steady_state(system, openings=(up[0], up[1]), external_force=op.external_force)
        minus = steady_state(system, openings=(down[0], down[1]), external_force=op.external_force)
        numeric = np.array(
            [
                plus.velocity - minus.velocity,
                plus.piston_pressure - minus.piston_pressure,
                plus.rod_pressure - minus.rod_pressure,
            ]
        ) / (2 * step)
        np.testing.assert_allclose(gain[:, column], numeric, rtol=1e-5)


# --- modes along the stroke (thesis 6.1) -------------------------------------------------


@pytest.mark.parametrize(("position", "expected"), [(0.185, 103.7), (0.928, 57.4)])
def test_complex_pole_frequency_reproduces_the_thesis(position: float, expected: float) -> None:
    result = modes_along_stroke(_system(), BASE, [position])
    frequency, _ = result.complex_pair()
    assert frequency[0] == pytest.approx(expected, rel=0.02)


def test_complex_pole_frequency_has_the_bathtub_shape() -> None:
    result = modes_along_stroke(_system(), BASE, count=200)
    frequency, _ = result.complex_pair()
    lowest = int(np.nanargmin(frequency))
    assert 0.2 * 200 < lowest < 0.8 * 200  # minimum in the middle part
    assert frequency[0] > 2 * frequency[lowest] and frequency[-1] > 1.5 * frequency[lowest]
    assert np.all(np.diff(frequency[: lowest + 1]) < 0) and np.all(np.diff(frequency[lowest:]) > 0)
    assert np.all(result.modes.poles.real < 0)


def test_vertical_mounting_damps_the_complex_poles_slightly_more() -> None:
    horizontal = modes_along_stroke(_system(), BASE, THESIS_POSITIONS).complex_pair()[1]
    vertical = modes_along_stroke(
        _system().with_mounting(vertical=True), BASE, THESIS_POSITIONS
    ).complex_pair()[1]
    assert np.all(vertical >= horizontal - 1e-9)
    assert vertical[0] > horizontal[0]


def test_higher_load_increases_damping() -> None:
    normal = modes_along_stroke(_system(), BASE, THESIS_POSITIONS).complex_pair()[1]
    heavy = modes_along_stroke(
        _system(), dataclasses.replace(BASE, external_force=270e3), THESIS_POSITIONS
    ).complex_pair()[1]
    assert np.all(heavy > normal)


def test_moving_inwards_puts_the_real_pole_closer_to_the_origin() -> None:
    outwards = modes_along_stroke(_system(), BASE, THESIS_POSITIONS).real_pole()
    inwards = modes_along_stroke(_system(), INWARDS, THESIS_POSITIONS).real_pole()
    assert np.all(inwards < 0.5 * outwards)


def test_unreachable_condition_and_bad_positions() -> None:
    from smismo.errors import UnreachableOperatingPoint

    with pytest.raises(UnreachableOperatingPoint):
        modes_along_stroke(
            _system(), dataclasses.replace(BASE, velocity=0.05, external_force=270e3), count=3
        )
    with pytest.raises(ParameterError, match="outside the stroke"):
        modes_along_stroke(_system(), BASE, [0.5, 2.0])
    with pytest.raises(ParameterError, match="no positions"):
        coupling_along_stroke(_system(), BASE, [], OMEGA)
    with pytest.raises(ParameterError, match="empty frequency range"):
        coupling_along_stroke(_system(), BASE, [0.9], [])


# --- coupling (thesis 6.2.1) ------------------------------------------------------------


def test_position_has_the_largest_effect_on_coupling() -> None:
    """Spread (max / min) of the peak RGA number when one parameter varies over the
    thesis' ranges, the others at the linearisation point."""
    mid = [0.928]
    spread = {"position": np.ptp(np.log(_peak(BASE, THESIS_POSITIONS)))}
    spread["load"] = np.ptp(
        np.log([_peak(dataclasses.replace(BASE, external_force=f), mid)[0] for f in (0.0, 270e3)])
    )
    spread["velocity"] = np.ptp(
        np.log([_peak(dataclasses.replace(BASE, velocity=v), mid)[0] for v in (0.01, 0.05)])
    )
    spread["rod pressure"] = np.ptp(
        np.log([_peak(dataclasses.replace(BASE, rod_pressure=p), mid)[0] for p in (20e5, 30e5)])
    )
    spread["mass"] = np.ptp(np.log([_peak(BASE, mid, _system(mass=m))[0] for m in (1e3, 20e3)]))
    assert max(spread, key=lambda k: spread[k]) == "position", spread


def test_less_coupled_at_the_start_of_the_stroke() -> None:
    peaks = _peak(BASE, THESIS_POSITIONS)
    assert peaks[0] < peaks[1] and peaks[0] < peaks[2]


def test_higher_load_increases_the_rga_number_at_low_frequency() -> None:
    low = OMEGA < 5.0
    normal = coupling_along_stroke(_system(), BASE, THESIS_POSITIONS, OMEGA).rga_number
    heavy = coupling_along_stroke(
        _system(), dataclasses.replace(BASE, external_force=270e3), THESIS_POSITIONS, OMEGA
    ).rga_number
    assert np.all(heavy[:, low] > normal[:, low])


def test_negative_velocity_couples_more() -> None:
    outwards = coupling_along_stroke(_system(), BASE, THESIS_POSITIONS, OMEGA).rga_number
    inwards = coupling_along_stroke(_system(), INWARDS, THESIS_POSITIONS, OMEGA).rga_number
    assert np.all(inwards.max(axis=1) > outwards.max(axis=1))
    assert np.all(inwards[:, 0] > 5 * outwards[:, 0])


def test_lower_velocity_couples_more() -> None:
    slow = _peak(dataclasses.replace(BASE, velocity=0.01), THESIS_POSITIONS)
    fast = _peak(dataclasses.replace(BASE, velocity=0.05), THESIS_POSITIONS)
    assert np.all(slow > fast)


def test_higher_rod_pressure_increases_coupling_marginally() -> None:
    normal = _peak(BASE, [0.928])[0]
    higher = _peak(dataclasses.replace(BASE, rod_pressure=30e5), [0.928])[0]
    assert normal < higher < 1.5 * normal


def test_higher_mass_moves_the_intersection_earlier() -> None:
    condition = dataclasses.replace(BASE, rod_pressure=25e5)  # thesis Table 6.7
    light = coupling_along_stroke(_system(mass=1e3), condition, [0.928], OMEGA)
    heavy = coupling_along_stroke(_system(mass=20e3), condition, [0.928], OMEGA)
    assert heavy.crossing_frequency(0) < light.crossing_frequency(0)


def test_rga_numbers_quoted_by_the_thesis() -> None:
    """Thesis 6.2.1: at the start, the secondary pairing's RGA number is above 30 near
    100 rad/s; at mid-stroke the primary stays below 10 and the secondary is about 16;
    the primary's diagonal and off-diagonal cross near 30 rad/s at mid-stroke, the
    secondary is decoupled until about 60 rad/s; at the end both cross near 13 rad/s."""
    primary = coupling_along_stroke(_system(), BASE, THESIS_POSITIONS, OMEGA, outputs="primary")
    secondary = coupling_along_stroke(_system(), BASE, THESIS_POSITIONS, OMEGA, outputs="secondary")
    start = secondary.rga_number[0]
    assert start.max() > 30 and 80 < OMEGA[np.argmax(start)] < 125
    assert primary.rga_number[1].max() < 10
    assert secondary.rga_number[1].max() == pytest.approx(16, rel=0.15)
    assert primary.crossing_frequency(1) == pytest.approx(30, rel=0.25)
    assert secondary.crossing_frequency(1) == pytest.approx(60, rel=0.15)
    assert primary.crossing_frequency(2) == pytest.approx(13, rel=0.25)
    assert secondary.crossing_frequency(2) == pytest.approx(13, rel=0.25)


def test_singular_values_and_scaling() -> None:
    unscaled = coupling_along_stroke(_system(), BASE, [0.928], OMEGA)
    scaled = coupling_along_stroke(_system(), BASE, [0.928], OMEGA, output_scale=[0.03, 210e5])
    sigma = unscaled.singular_values[0]
    assert np.all(sigma[:, 0] >= sigma[:, 1]) and np.all(sigma > 0)
    np.testing.assert_allclose(
        sigma[:, 0] ** 2 + sigma[:, 1] ** 2,
        (np.abs(unscaled.response[0]) ** 2).sum(axis=(1, 2)),
        rtol=1e-9,
    )
    np.testing.assert_allclose(scaled.rga, unscaled.rga)  # the RGA does not depend on scaling
    assert scaled.condition_number.max() < unscaled.condition_number.min()


def test_controllable_and_observable_from_velocity_and_rod_pressure() -> None:
    for position in THESIS_POSITIONS:
        op = operating_point_for(_system(0.01), dataclasses.replace(BASE, position=position))
        full = structural_properties(op)
        partial = structural_properties(op, ("v", "p_r"))
        assert full.controllable and full.observable and partial.observable
        assert np.isfinite(full.controllability_condition) and full.controllability_condition > 1
        assert partial.observability_condition >= full.observability_condition
        assert np.all(np.diff(full.hankel_singular_values) <= 0)
    velocity_only = structural_properties(operating_point_for(_system(0.01), BASE), ("v",))
    assert velocity_only.observable  # p_p and p_r both act on v


def test_pole_zero_map_channels_match_python_control() -> None:
    op = find_operating_point(
        _system(0.01), velocity=0.03, external_force=100e3, rod_pressure=20e5, position=0.185
    )
    result = pole_zero_map(op)
    model = linearise(op)
    for (output, valve), zeros in result.channel_zeros.items():
        i, j = ["v", "p_p", "p_r"].index(output), ["x_vp", "x_vr"].index(valve)
        expected = ct.ss(model.A, model.B[:, [j]], model.C[[i], :], 0).zeros()
        np.testing.assert_allclose(np.sort_complex(zeros), np.sort_complex(expected), rtol=1e-6)
    np.testing.assert_allclose(
        np.sort_complex(result.poles), np.sort_complex(model.poles()), rtol=1e-9
    )


def test_step_comparison_stages_and_limits() -> None:
    op = steady_state(_system(0.01), openings=(0.5, 0.25), external_force=100e3)
    result = step_comparison(op, step=0.05, stages=3, stage_duration=1.0)
    assert result.stage_ends.tolist() == pytest.approx([1.2, 2.2, 3.2])
    deviations = result.deviations()
    assert np.all(np.diff(deviations, axis=0) > 0)  # further from the point, further apart
    assert deviations[-1, 1] < 0.6e5 and deviations[-1, 2] < 0.6e5  # Pa; thesis: about 0.4 bar
    with pytest.raises(ParameterError, match="out of range"):
        step_comparison(op, step=0.6)
    with pytest.raises(ParameterError, match="unknown valve"):
        step_comparison(op, valve="x_v")
