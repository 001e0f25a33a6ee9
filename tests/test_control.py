"""Controller synthesis and realisation, cross-checked against scipy and the design."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_discrete_are

from smismo.control import (
    ControllerDesign,
    design,
    design_fsf,
    design_lqi,
    design_lqr,
    design_model,
    realise,
)
from smismo.control.catalogue import names
from smismo.control.model import DesignModel
from smismo.control.presets import FSF_I_POLES, FSF_POLES, LQI_WEIGHTS, LQR_WEIGHTS
from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.trim import find_operating_point

T = 1e-3


@pytest.fixture(scope="module")
def model() -> DesignModel:
    """The design model of thesis chapter 7: air content 1 %, Table 7.5."""
    op = find_operating_point(
        SystemParameters(), velocity=0.03, external_force=100e3, rod_pressure=20e5
    )
    return design_model(op)


def _gain(designed: ControllerDesign) -> np.ndarray:
    assert designed.state_gain is not None
    return designed.state_gain


def _augmented(model: DesignModel) -> tuple[np.ndarray, np.ndarray]:
    a = np.block([[model.a, np.zeros((3, 2))], [-model.tracked, np.zeros((2, 2))]])
    return a, np.vstack([model.b, np.zeros((2, 2))])


def test_open_loop_poles_of_the_design_model(model: DesignModel) -> None:
    poles = np.linalg.eigvals(model.a)
    real = poles[np.abs(poles.imag) < 1e-9]
    assert real[0].real == pytest.approx(-6.834, rel=0.02)
    assert np.max(poles.imag) == pytest.approx(52.4, rel=0.02)


def test_lqr_gain_equals_the_riccati_solution(model: DesignModel) -> None:
    q, r = np.diag(LQR_WEIGHTS[0]), np.diag(LQR_WEIGHTS[1])
    p = solve_continuous_are(model.a, model.b, q, r)
    expected = np.linalg.solve(r, model.b.T @ p)
    np.testing.assert_allclose(_gain(design_lqr(model, *LQR_WEIGHTS)), expected, rtol=1e-6)


def test_lqi_gain_equals_the_riccati_solution(model: DesignModel) -> None:
    a, b = _augmented(model)
    q, r = np.diag(LQI_WEIGHTS[0]), np.diag(LQI_WEIGHTS[1])
    p = solve_continuous_are(a, b, q, r)
    expected = np.linalg.solve(r, b.T @ p)
    result = design_lqi(model, *LQI_WEIGHTS)
    assert result.integral_gain is not None
    np.testing.assert_allclose(
        np.hstack([_gain(result), result.integral_gain]), expected, rtol=1e-6
    )


def test_discrete_lqr_gain_equals_the_discrete_riccati_solution(model: DesignModel) -> None:
    a_d, b_d = model.discrete(T)
    q, r = np.diag(LQR_WEIGHTS[0]), np.diag(LQR_WEIGHTS[1])
    p = solve_discrete_are(a_d, b_d, q, r)
    expected = np.linalg.solve(r + b_d.T @ p @ b_d, b_d.T @ p @ a_d)
    np.testing.assert_allclose(
        _gain(design_lqr(model, *LQR_WEIGHTS, domain="discrete")), expected, rtol=1e-5
    )


def test_fsf_places_the_thesis_poles(model: DesignModel) -> None:
    result = design_fsf(model, FSF_POLES)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(model.a - model.b @ _gain(result))),
        np.sort_complex(np.array(FSF_POLES)),
        rtol=1e-6,
    )
    discrete = design_fsf(model, FSF_POLES, domain="discrete")
    a_d, b_d = model.discrete(T)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(a_d - b_d @ _gain(discrete))),
        np.sort_complex(np.exp(np.array(FSF_POLES) * T)),
        rtol=1e-9,
    )


def test_fsf_i_places_the_thesis_poles(model: DesignModel) -> None:
    result = design("fsf-i", model, domain="continuous")
    assert result.integral_gain is not None
    a, b = _augmented(model)
    gain = np.hstack([_gain(result), result.integral_gain])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(a - b @ gain)),
        np.sort_complex(np.array(FSF_I_POLES)),
        rtol=1e-6,
    )


@pytest.mark.parametrize("name", ["fsf", "lqr"])
@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_prefilter_gives_unit_dc_gain(model: DesignModel, name: str, domain: str) -> None:
    result = design(name, model, domain=domain)  # type: ignore[arg-type]
    assert result.prefilter is not None
    k = _gain(result)
    if domain == "continuous":
        gain = -model.tracked @ np.linalg.solve(model.a - model.b @ k, model.b @ result.prefilter)
    else:
        a_d, b_d = model.discrete(T)
        gain = model.tracked @ np.linalg.solve(np.eye(3) - a_d + b_d @ k, b_d @ result.prefilter)
    np.testing.assert_allclose(gain, np.eye(2), atol=1e-6)  # off-diagonals in Pa per m/s


def _interconnection(design_: ControllerDesign, anti_windup: bool = False) -> np.ndarray:
    """Closed loop of the realisation and the ZOH plant (r = 0, no saturation)."""
    controller = realise(design_, anti_windup=anti_windup)
    a_d, b_d = design_.model.discrete(T)
    d_y, b_y = controller.d[:, :3], controller.b[:, :3]
    return np.block([[a_d + b_d @ d_y, b_d @ controller.c], [b_y, controller.a]])


@pytest.mark.parametrize("name", names(thesis=True))
def test_discrete_realisation_closes_the_designed_loop(model: DesignModel, name: str) -> None:
    result = design(name, model, domain="discrete")
    expected = result.closed_loop_poles
    if result.observer_poles is not None:  # separation principle
        expected = np.concatenate([expected, result.observer_poles])
    found = np.linalg.eigvals(_interconnection(result))
    np.testing.assert_allclose(np.sort_complex(found), np.sort_complex(expected), atol=1e-6)


@pytest.mark.parametrize("name", ["fsf", "fsf-i", "lqi", "lqg-i"])
def test_continuous_designs_emulated_at_1khz_stay_near_their_poles(
    model: DesignModel, name: str
) -> None:
    result = design(name, model, domain="continuous")
    found = np.sort_complex(np.log(np.linalg.eigvals(_interconnection(result)).astype(complex)) / T)
    expected = result.closed_loop_poles
    if result.observer_poles is not None:
        expected = np.concatenate([expected, result.observer_poles])
    assert np.all(np.abs(np.linalg.eigvals(_interconnection(result))) < 1.0)
    for pole in expected:
        # within 15 %: LQG-I's near-coincident LQI and observer poles (-22.8, -19.6)
        # become a pair -20.9 +- 2.2j in the sampled loop
        assert np.min(np.abs(found - pole)) < 0.15 * abs(pole) + 1.0


def test_continuous_lqr_cannot_run_at_1khz(model: DesignModel) -> None:
    """Its pressure poles lie near -1.3e5 rad/s: far beyond a 1 kHz controller."""
    continuous = design("lqr", model, domain="continuous")
    assert np.min(continuous.closed_loop_poles.real) < -1e5
    assert np.max(np.abs(np.linalg.eigvals(_interconnection(continuous)))) > 1.0
    discrete = design("lqr", model, domain="discrete")
    assert np.max(np.abs(np.linalg.eigvals(_interconnection(discrete)))) < 1.0


def test_lqg_i_observer(model: DesignModel) -> None:
    result = design("lqg-i", model, domain="continuous")
    assert result.observer_gain is not None and result.observer_poles is not None
    c = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(model.a - result.observer_gain @ c)),
        np.sort_complex(result.observer_poles),
        rtol=1e-9,
    )
    assert np.all(result.observer_poles.real < 0)
    assert result.measured == ("v", "p_r")


def test_anti_windup_only_with_an_integrator(model: DesignModel) -> None:
    with pytest.raises(ParameterError, match="no integrator"):
        realise(design("lqr", model), anti_windup=True)
    plain, wound = realise(design("lqi", model)), realise(design("lqi", model), anti_windup=True)
    assert np.all(plain.e == 0) and np.any(wound.e != 0)
    # the anti-windup term does not change the unsaturated loop
    np.testing.assert_array_equal(plain.a, wound.a)


def test_bad_designs_are_rejected(model: DesignModel) -> None:
    with pytest.raises(ParameterError, match="unknown controller"):
        design("pid", model)
    with pytest.raises(ParameterError, match="3 poles"):
        design_fsf(model, [-1.0, -2.0])
    with pytest.raises(ParameterError, match="left half-plane"):
        design_fsf(model, [1.0, -2.0, -3.0])
    with pytest.raises(ParameterError, match="positive definite"):
        design_lqr(model, [1, 1, 1], [0, 1])
    with pytest.raises(ParameterError, match="sample_time"):
        design_lqr(model, [1, 1, 1], [1, 1], domain="discrete", sample_time=0.0)


def test_margins_lqi_keeps_lq_guarantees_estimator_and_placement_lose_them(
    model: DesignModel,
) -> None:
    from smismo.control.margins import loop_margins

    lqi = loop_margins(realise(design("lqi", model)))
    lqg = loop_margins(realise(design("lqg-i", model)))
    fsf = loop_margins(realise(design("fsf", model)))
    assert lqi.input_peak < 1.2  # |S_i| <= 1 for continuous LQ with diagonal R
    assert lqi.phase_margin > 50 and lqi.gain_margin[0] < 0.55
    assert lqi.input_peak < lqg.input_peak < fsf.input_peak
    for margins in (lqi, lqg, fsf):
        assert math.isfinite(margins.output_peak)
        assert margins.gain_margin[0] < 1 < margins.gain_margin[1]


def test_the_bumpless_start_meets_the_command_exactly_and_the_fixed_point_at_best() -> None:
    from smismo.control.bumpless import hold_state

    rng = np.random.default_rng(3)
    units = np.array([1.0, 1e-6, 1e3, 1.0, 1e-4])  # states in m/s, Pa, m, ...: mixed sizes
    states = rng.normal(size=(5, 5)) * units
    constraints = rng.normal(size=(2, 5)) * units
    exact = rng.normal(size=5) / units
    z = hold_state(states, states @ exact, constraints, constraints @ exact)
    np.testing.assert_allclose(z, exact, rtol=1e-9)  # consistent: the one solution
    targets = rng.normal(size=5)  # inconsistent: 7 equations, 5 unknowns
    z = hold_state(states, targets, constraints, constraints @ exact)
    np.testing.assert_allclose(constraints @ z, constraints @ exact, rtol=1e-12)
    residual = np.linalg.norm(states @ z - targets)
    for _ in range(20):  # no other z meeting the commands fits the fixed point better
        null = np.linalg.svd(constraints)[2][2:]
        other = z + null.T @ rng.normal(size=3) * 1e-3
        assert np.linalg.norm(states @ other - targets) >= residual * (1 - 1e-12)
