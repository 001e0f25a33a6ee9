from __future__ import annotations

import math

import numpy as np
import pytest

from smismo.errors import ParameterError
from smismo.metrics import energy_balance, power_flows, rmse, saturation_time, step_metrics

T = np.linspace(0.0, 4.0, 40_001)
STEP = 1.0


def _reference(before: float = -0.03, after: float = 0.03) -> np.ndarray:
    return np.where(T < STEP, before, after)


def _first_order(tau: float, before: float = -0.03, after: float = 0.03) -> np.ndarray:
    rise = 1.0 - np.exp(-(T - STEP) / tau)
    return np.where(T < STEP, before, before + (after - before) * rise)


def test_first_order_response() -> None:
    m = step_metrics(T, _first_order(0.1), _reference(), step_time=STEP)
    assert m.step_size == pytest.approx(0.06)
    assert m.time_constant == pytest.approx(0.1, abs=2e-4)
    assert m.rise_time == pytest.approx(math.log(9) * 0.1, abs=2e-4)
    assert m.settling_time == pytest.approx(-math.log(0.02) * 0.1, abs=2e-4)
    assert m.overshoot == 0.0 and m.undershoot == 0.0
    assert m.steady_state_error < 1e-6


def test_second_order_overshoot() -> None:
    zeta, omega = 0.5, 20.0
    tt = np.clip(T - STEP, 0.0, None)
    wd = omega * math.sqrt(1 - zeta**2)
    unit = 1 - np.exp(-zeta * omega * tt) * (
        np.cos(wd * tt) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tt)
    )
    response = -0.03 + 0.06 * unit
    m = step_metrics(T, response, _reference(), step_time=STEP)
    peak = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.overshoot == pytest.approx(100 * peak, rel=1e-3)
    # stepinfo measures from 0 to the final 0.03: the same peak, twice the share
    assert m.overshoot_stepinfo == pytest.approx(200 * peak, rel=1e-3)


def test_stepinfo_convention_starts_from_zero() -> None:
    """A step from -0.03 to 0.03 m/s starts 100 % below stepinfo's initial value 0; one
    from 0 to 0.03 m/s gives both conventions alike."""
    m = step_metrics(T, _first_order(0.1), _reference(), step_time=STEP)
    assert m.undershoot == 0.0 and m.undershoot_stepinfo == pytest.approx(100.0, rel=1e-6)
    assert m.overshoot_stepinfo == 0.0
    from_zero = step_metrics(T, _first_order(0.1, 0.0), _reference(0.0), step_time=STEP)
    assert from_zero.undershoot_stepinfo == from_zero.undershoot == 0.0
    still = step_metrics(T, _first_order(0.1, 0.03, 0.0), _reference(0.03, 0.0), step_time=STEP)
    assert math.isnan(still.overshoot_stepinfo)  # stepinfo has no share of a zero final value


def test_undershoot_and_steady_state_error() -> None:
    dip = -0.012 * np.exp(-(((T - 1.04) / 0.01) ** 2)) * (T >= STEP)
    late = np.clip(T - 1.1, 0.0, None)
    response = np.where(T < STEP, -0.03, -0.03 + dip + 0.057 * (1 - np.exp(-late / 0.05)))
    m = step_metrics(T, response, _reference(), step_time=STEP)
    assert m.undershoot == pytest.approx(20.0, rel=0.05)  # 0.012 of a 0.06 step
    assert m.steady_state_error == pytest.approx(100 * 0.003 / 0.06, rel=1e-3)


def test_never_settling_gives_nan() -> None:
    response = _first_order(0.1) + 0.01 * np.sin(50 * T)
    m = step_metrics(T, response, _reference(), step_time=STEP)
    assert math.isnan(m.settling_time)


def test_window_ends_at_the_next_reference_change() -> None:
    reference = np.where(T < STEP, -0.03, np.where(T < 2.0, 0.03, -0.03))
    m = step_metrics(T, _first_order(0.1), reference, step_time=STEP)
    assert m.steady_state_error < 0.01  # measured before 2 s


def test_no_step_is_an_error() -> None:
    with pytest.raises(ParameterError, match="does not step"):
        step_metrics(T, T, np.zeros_like(T), step_time=STEP)
    with pytest.raises(ParameterError, match="outside the run"):
        step_metrics(T, T, _reference(), step_time=10.0)


def test_rmse_and_saturation() -> None:
    assert rmse([1.0, 2.0, 3.0], [1.0, 2.0, 5.0]) == pytest.approx(math.sqrt(4 / 3))
    commands = np.array([[0.5, 0.2], [1.0, 0.1], [0.3, -1.2], [0.1, 0.1]])
    assert saturation_time(commands, 1e-3) == pytest.approx(2e-3)


def test_power_flows_of_a_steady_state() -> None:
    from smismo.params import SystemParameters
    from smismo.trim import find_operating_point

    system = SystemParameters()
    op = find_operating_point(system, velocity=0.03, external_force=100e3, rod_pressure=20e5)
    flows = power_flows(system, op.state()[None, :], op.command()[None, :], np.array([100e3]))
    # at a steady state the pump's power is spent exactly on the losses, the load, friction
    # and the flow back to the tank
    spent = sum(
        flows[name][0]
        for name in (
            "tank_return",
            "piston_valve_loss",
            "rod_valve_loss",
            "mechanical_work",
            "friction_loss",
        )
    )
    assert flows["pump"][0] == pytest.approx(spent, rel=1e-9)
    assert flows["pump"][0] == pytest.approx(210e5 * op.piston_flow)
    assert flows["mechanical_work"][0] == pytest.approx(100e3 * 0.03)
    balance = energy_balance(
        system,
        [0.0, 1.0],
        np.vstack([op.state()] * 2),
        np.vstack([op.command()] * 2),
        [100e3, 100e3],
    )
    assert balance.pump == pytest.approx(flows["pump"][0])
    assert 0 < balance.efficiency < 1
