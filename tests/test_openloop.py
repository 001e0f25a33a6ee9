"""The solve_ivp reference path, and the thesis' linear-model validation (section 5.3)."""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np
import pytest

from smismo.errors import ParameterError
from smismo.linear import linearise
from smismo.openloop import Trajectory, simulate_open_loop
from smismo.params import SystemParameters
from smismo.trim import OperatingPoint, steady_state

BAR = 1e5
# Thesis 5.3 / Table 5.1: x_vp stepped from 0.5 to 0.55 (here in three equal steps),
# x_vr = 0.25, F_ext = 100 kN, horizontal, mid-stroke.
STEP_TIMES = [0.0, 2.0, 4.0, 6.0, 8.0]
PISTON_OPENINGS = [0.5, 0.5 + 0.05 / 3, 0.5 + 0.10 / 3, 0.55]


@pytest.fixture(scope="module")
def validation() -> tuple[OperatingPoint, Trajectory, np.ndarray]:
    system = SystemParameters()
    op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
    commands = [[x_vp, 0.25] for x_vp in PISTON_OPENINGS]
    run = simulate_open_loop(
        system, op.state(), breakpoints=STEP_TIMES, commands=commands, external_force=100e3
    )
    model = linearise(op, include_position=True)
    response = ct.forced_response(model, T=run.time, U=(run.command - op.command()).T)
    linear = response.outputs.T + op.state()
    linear[:, 0] += op.velocity * run.time  # x_p of the operating point moves on
    return op, run, linear


def _at(run: Trajectory, time: float) -> int:
    return int(np.searchsorted(run.time, time - 1e-9)) - 1


def test_steady_state_is_held_by_the_nonlinear_plant() -> None:
    system = SystemParameters()
    op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
    run = simulate_open_loop(
        system, op.state(), breakpoints=[0.0, 2.0], commands=[op.command()], external_force=100e3
    )
    assert np.max(np.abs(run.velocity - op.velocity)) < 1e-7  # solver tolerance level
    assert np.max(np.abs(run.piston_pressure - op.piston_pressure)) < 1.0  # Pa, of 131 bar
    np.testing.assert_allclose(run.position, op.position + op.velocity * run.time, atol=1e-9)


def test_linear_and_nonlinear_agree_as_the_thesis_describes(
    validation: tuple[OperatingPoint, Trajectory, np.ndarray],
) -> None:
    op, run, linear = validation
    deviations = []
    for end in STEP_TIMES[1:]:
        i = _at(run, end)
        deviations.append(
            (
                abs(run.velocity[i] - linear[i, 1]),
                abs(run.piston_pressure[i] - linear[i, 2]) / BAR,
                abs(run.rod_pressure[i] - linear[i, 3]) / BAR,
            )
        )
    # before the first step both sit at the operating point
    assert deviations[0] == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    # the deviation grows with the distance from the linearisation point ...
    for column in range(3):
        values = [d[column] for d in deviations]
        assert values == sorted(values)
    # ... and stays small: thesis 5.3 reports about 0.4 bar on both pressures after the last
    # step, and velocity "in the decimal range"
    velocity_error, piston_error, rod_error = deviations[-1]
    assert piston_error < 0.6 and rod_error < 0.6
    assert velocity_error < 0.01 * op.velocity * 1.2
    # position: "the linear model follows the nonlinear precisely"
    assert np.max(np.abs(run.position - linear[:, 0])) < 1e-3


def test_nonlinear_run_settles_at_the_new_steady_state(
    validation: tuple[OperatingPoint, Trajectory, np.ndarray],
) -> None:
    _, run, _ = validation
    final = steady_state(SystemParameters(), openings=(0.55, 0.25), external_force=100e3)
    assert run.velocity[-1] == pytest.approx(final.velocity, rel=1e-4)
    assert run.piston_pressure[-1] == pytest.approx(final.piston_pressure, rel=1e-4)


def test_solvers_agree() -> None:
    system = SystemParameters()
    op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
    kwargs: dict[str, Any] = {
        "breakpoints": [0.0, 0.3, 1.0],
        "commands": [[0.5, 0.25], [0.6, 0.2]],
        "external_force": [100e3, 80e3],
    }
    explicit = simulate_open_loop(system, op.state(), **kwargs)
    implicit = simulate_open_loop(system, op.state(), method="Radau", **kwargs)
    np.testing.assert_allclose(explicit.velocity, implicit.velocity, atol=1e-8)
    np.testing.assert_allclose(explicit.rod_pressure, implicit.rod_pressure, rtol=1e-7)


def test_samples_and_held_inputs_line_up() -> None:
    system = SystemParameters()
    op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
    run = simulate_open_loop(
        system,
        op.state(),
        breakpoints=[0.0, 0.0105, 0.02],
        commands=[[0.5, 0.25], [0.6, 0.25]],
        external_force=1e5,
        sample_time=1e-3,
    )
    assert run.time.shape == (21,) and run.state.shape == (21, 4)
    assert run.command[10, 0] == 0.5 and run.command[11, 0] == 0.6
    np.testing.assert_array_equal(run.state[0], op.state())


def test_bad_shapes_are_rejected() -> None:
    system = SystemParameters()
    with pytest.raises(ParameterError, match="strictly increasing"):
        simulate_open_loop(
            system, np.zeros(4), breakpoints=[0.0, 0.0], commands=[[0, 0]], external_force=0
        )
    with pytest.raises(ParameterError, match="commands must have shape"):
        simulate_open_loop(
            system, np.zeros(4), breakpoints=[0.0, 1.0], commands=[[0, 0], [1, 1]], external_force=0
        )
    with pytest.raises(ParameterError, match="initial_state must have 4"):
        simulate_open_loop(
            system, np.zeros(3), breakpoints=[0.0, 1.0], commands=[[0, 0]], external_force=0
        )
