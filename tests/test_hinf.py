"""H-infinity mixed sensitivity: the controller meets its weights, checked independently."""

from __future__ import annotations

import numpy as np
import pytest

from smismo.control import design, design_model, realise
from smismo.control.hinf import MixedSensitivityWeights, design_hinf
from smismo.control.margins import loop_margins
from smismo.control.model import DesignModel
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study.comparison import design_point, summarise
from smismo.trim import OperatingPoint

pytest.importorskip("slycot")


@pytest.fixture(scope="module")
def model(linearisation_point: OperatingPoint) -> DesignModel:
    return design_model(linearisation_point)


def _response(system: object, omega: np.ndarray) -> np.ndarray:
    """Frequency response, shape (n_omega, outputs, inputs)."""
    return np.moveaxis(np.asarray(system(1j * omega)), -1, 0)  # type: ignore[operator]


def test_weighted_closed_loop_norm_is_the_reported_gamma(model: DesignModel) -> None:
    """||[W1 S, -W1 S G Wd; W2 K S, -W2 K S G Wd]||_inf <= gamma, on the loop in SI units."""
    weights = MixedSensitivityWeights()
    designed = design_hinf(model)
    gamma = float(designed.tuning["gamma"])  # type: ignore[arg-type]
    optimal = float(designed.tuning["optimal gamma"])  # type: ignore[arg-type]
    scales = designed.tuning["scales [m/s, Pa]"]
    assert isinstance(scales, list)
    v_scale, p_scale = scales
    scale = np.diag([1.0 / v_scale, 1.0 / p_scale])
    omega = np.logspace(-3, 4, 1500)
    import control as ct

    plant = _response(ct.ss(model.a, model.b, model.tracked, 0), omega)
    controller = _response(designed.feedback, omega)
    w1 = _response(weights.performance(), omega)
    peak = 0.0
    for g, k, w in zip(plant, controller, w1, strict=True):
        g_s, k_s = scale @ g, k @ np.linalg.inv(scale)
        s = np.linalg.inv(np.eye(2) + g_s @ k_s)
        sg = s @ g_s * weights.input_disturbance
        block = np.block([[w @ s, -w @ sg], [weights.effort * k_s @ s, -weights.effort * k_s @ sg]])
        peak = max(peak, float(np.linalg.svd(block, compute_uv=False)[0]))
    assert optimal < peak <= gamma * (1 + 1e-3)
    assert gamma < 1.0  # the default weights are met with room to spare


def test_disturbance_weight_damps_the_piston_mass_mode(model: DesignModel) -> None:
    plant_poles = np.linalg.eigvals(model.a)
    resonance = plant_poles[np.argmax(plant_poles.imag)]
    cancelled = design_hinf(model, MixedSensitivityWeights(input_disturbance=0.0))
    distance = np.min(np.abs(cancelled.closed_loop_poles - resonance))
    assert distance < 1e-3 * abs(resonance)  # S/KS alone keeps the -3.7 +- 52j rad/s mode
    damped = design_hinf(model).closed_loop_poles
    oscillatory = damped[np.abs(damped.imag) > 1.0]
    assert np.all(oscillatory.real < -10.0)


def test_margins_against_lqi(model: DesignModel) -> None:
    hinf = loop_margins(realise(design("hinf", model)))
    lqi = loop_margins(realise(design("lqi", model)))
    assert 1.0 <= hinf.input_peak < 1.4 and hinf.phase_margin > 40.0
    assert hinf.output_peak < lqi.output_peak  # error feedback on [v, p_r] only


def test_tracks_the_thesis_step_on_the_linear_plant() -> None:
    system, scenario = SystemParameters(), preset("thesis-linear")
    model = design_model(design_point(system, OperatingCondition(), scenario))
    controller = realise(design("hinf", model))
    assert np.all(np.abs(np.linalg.eigvals(controller.a)) < 1.0)
    summary = summarise(simulate(system, controller, scenario, plant="linear"))
    assert abs(summary.step.steady_state_error) < 0.5  # [%]: near-integral action
    assert summary.step.time_constant < 0.05  # faster than the thesis' LQI [s]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("bandwidth", (10.0, -1.0), "bandwidth"),
        ("sensitivity_peak", 0.5, "sensitivity_peak"),
        ("steady_state_error", 1.5, "steady_state_error"),
        ("effort", 0.0, "effort"),
        ("input_disturbance", -0.1, "input_disturbance"),
        ("headroom", 1.0, "headroom"),
    ],
)
def test_bad_weights_are_rejected(field: str, value: object, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        MixedSensitivityWeights(**{field: value})  # type: ignore[arg-type]


def test_observer_form_anti_windup(model: DesignModel) -> None:
    """The same controller while unsaturated; with the limits, the rod pressure held."""
    plain = realise(design("hinf", model))
    guarded = realise(design("hinf", model), anti_windup=True, tracking_time=0.1)
    expected = np.exp(-1e-3 / 0.1 * (1.0 + 0.2 * np.arange(plain.order)))
    observer = np.linalg.eigvals(guarded.a - guarded.e @ guarded.c)
    np.testing.assert_allclose(np.sort(observer.real), np.sort(expected), rtol=1e-6)
    np.testing.assert_array_equal(guarded.a, plain.a)  # unsaturated: the same controller
    system, scenario = SystemParameters(), preset("valve-capacity")
    capacity = design_model(design_point(system, OperatingCondition(), scenario))
    runs = [
        summarise(simulate(system, realise(design("hinf", capacity), anti_windup=aw), scenario))
        for aw in (False, True)
    ]
    assert runs[1].rod_pressure_rmse < 0.5 * runs[0].rod_pressure_rmse
