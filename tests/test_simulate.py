"""The closed-loop simulator: compiled kernel against the solve_ivp reference, determinism,
robustness, and the thesis' comparisons (Tables 7.4, 7.6, 7.8)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smismo.control import Realisation, design, design_model, realise
from smismo.control.catalogue import names
from smismo.control.synthesis import Domain
from smismo.params import ModelOptions, OperatingCondition, SystemParameters
from smismo.scenario import LoadProfile, ReferenceSegment, Scenario, preset
from smismo.simulation import simulate, simulate_reference
from smismo.simulation.setup import run_start
from smismo.study import compare_controllers, design_point
from smismo.study.comparison import build_controller
from smismo.thesis.numbers import THESIS

SYSTEM = SystemParameters()
TABLE_7_4 = THESIS["controllers"]["table_7_4"]


def _controller(
    name: str, scenario: Scenario, *, anti_windup: bool = False, domain: Domain = "discrete"
) -> Realisation:
    op = design_point(SYSTEM, OperatingCondition(), scenario)
    return realise(design(name, design_model(op), domain=domain), anti_windup=anti_windup)


@pytest.mark.slow
def test_kernel_matches_the_solve_ivp_reference_over_20_s() -> None:
    scenario = preset("thesis-horizontal")  # load changes, 10 % noise, saturation
    controller = _controller("lqi", scenario, anti_windup=True)
    fast = simulate(SYSTEM, controller, scenario)
    slow = simulate_reference(SYSTEM, controller, scenario)
    assert np.max(np.abs(fast.velocity - slow.velocity)) < 1e-6
    assert np.max(np.abs(fast.rod_pressure - slow.rod_pressure)) < 10.0  # Pa
    assert np.max(np.abs(fast.command - slow.command)) < 1e-4
    assert np.count_nonzero(np.abs(fast.raw_command) >= 1) > 100  # the run did saturate


def test_kernel_matches_the_reference_with_spool_dynamics_vertically() -> None:
    system = dataclasses.replace(SYSTEM, model=ModelOptions(spool_dynamics=True))
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=2.5, metrics_step=None)
    controller = _controller("lqg-i", scenario)
    fast = simulate(system, controller, scenario)
    slow = simulate_reference(system, controller, scenario)
    assert fast.state.shape[1] == 8
    assert np.max(np.abs(fast.velocity - slow.velocity)) < 1e-6


def test_same_seed_bit_identical_other_seed_different() -> None:
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=3.0, metrics_step=2.0)
    controller = _controller("lqg-i", scenario)
    first = simulate(SYSTEM, controller, scenario)
    again = simulate(SYSTEM, controller, scenario)
    other = simulate(SYSTEM, controller, scenario, seed=7)
    for name, signal in first.signals().items():
        assert np.array_equal(signal, again.signals()[name]), name
    assert not np.array_equal(first.velocity, other.velocity)
    assert other.seed == 7 and first.seed == scenario.seed


def test_bumpless_start_holds_the_operating_point() -> None:
    scenario = Scenario(duration=2.0, load=LoadProfile.constant(100e3))
    for name in ("fsf-i", "lqi", "lqg-i"):
        controller = _controller(name, scenario)
        for plant in ("nonlinear", "linear"):
            result = simulate(SYSTEM, controller, scenario, plant=plant)
            assert np.max(np.abs(result.velocity - 0.03)) < 1e-8, (name, plant)
            assert np.max(np.abs(result.rod_pressure - 20e5)) < 1e-2, (name, plant)


@pytest.mark.parametrize("name", ["fsf-i", "lqi", "lqg-i", "hinf", "lqi-gs", "lqg-i-gs", "mpc-kf"])
def test_a_start_away_from_the_linearisation_point_is_bumpless(name: str) -> None:
    """A run starting at 60 kN, linearised at 100 kN: the state that holds the start
    solves its equations (in every unit), and the noise-free run stays put."""
    scenario = dataclasses.replace(
        preset("thesis-horizontal"), duration=0.5, metrics_step=None, noise_level=0.0,
        load=LoadProfile.constant(60e3),
    )  # fmt: skip
    controller = build_controller(name, SYSTEM, OperatingCondition(), scenario)
    start = run_start(SYSTEM, controller, scenario).start
    assert start.external_force != controller.design.model.operating_point.external_force
    result = simulate(SYSTEM, controller, scenario)
    np.testing.assert_allclose(result.command[0], start.command(), rtol=0, atol=1e-12)
    # a fixed controller holds its start; a scheduled one drifts slowly as its matrices follow
    # the moving piston (not a bump: the command starts where it should)
    assert np.max(np.abs(result.velocity - start.velocity)) < 1e-4  # m/s


@pytest.mark.parametrize(
    "scenario",
    [
        pytest.param(
            dataclasses.replace(preset("thesis-vertical"), duration=5.0, metrics_step=2.0),
            id="vertical",
        ),
        pytest.param(
            Scenario(
                duration=5.0,
                velocity_reference=(ReferenceSegment(start=0.0, value=0.2),),
                load=LoadProfile.constant(250e3),
            ),
            id="unreachable-speed",
        ),
        pytest.param(
            Scenario(
                duration=4.0,
                start_position=0.02,
                velocity_reference=(ReferenceSegment(start=0.0, value=-0.05),),
                noise_level=0.3,
            ),
            id="into-the-end-stop",
        ),
    ],
)
def test_nonlinear_runs_stay_finite(scenario: Scenario) -> None:
    for name in names(thesis=True):
        result = simulate(SYSTEM, _controller(name, scenario), scenario)
        assert not result.diverged
        assert np.all(np.isfinite(result.state)) and np.all(np.isfinite(result.command))
        assert np.all(result.piston_pressure > -1e5) and np.all(result.rod_pressure > -1e5)
        assert np.all(np.abs(result.command) <= 1.0)


def test_end_stop_holds_the_piston() -> None:
    scenario = Scenario(
        duration=4.0,
        start_position=0.02,
        velocity_reference=(ReferenceSegment(start=0.0, value=-0.05),),
    )
    result = simulate(SYSTEM, _controller("lqi", scenario), scenario)
    assert result.position.min() > -1e-3  # m: the stop is stiff
    assert abs(result.velocity[-1]) < 1e-3


def test_continuous_lqr_at_1khz_is_flagged_not_nan() -> None:
    scenario = dataclasses.replace(
        preset("thesis-linear"), duration=3.0, valve_limits=False, metrics_step=None
    )
    result = simulate(
        SYSTEM, _controller("lqr", scenario, domain="continuous"), scenario, plant="linear"
    )
    assert result.diverged
    assert np.all(np.isfinite(result.state[: result.completed]))


@pytest.fixture(scope="module")
def linear_comparison() -> dict[str, object]:
    runs = compare_controllers(
        SYSTEM, OperatingCondition(), names(thesis=True), preset("thesis-linear"), plant="linear"
    )
    return {run.summary.label: run.summary for run in runs}


def test_table_7_4_shape_integral_action_removes_the_steady_state_error(
    linear_comparison: dict[str, object],
) -> None:
    for name in ("fsf-i", "lqi", "lqg-i"):
        assert linear_comparison[name].step.steady_state_error < 1e-6  # type: ignore[attr-defined]


def test_table_7_4_shape_no_overshoot(linear_comparison: dict[str, object]) -> None:
    for summary in linear_comparison.values():
        assert summary.step.overshoot < 1.0  # type: ignore[attr-defined]


def test_table_7_4_shape_lq_faster_than_fsf(linear_comparison: dict[str, object]) -> None:
    tau = {name: s.step.time_constant for name, s in linear_comparison.items()}  # type: ignore[attr-defined]
    assert tau["lqi"] < tau["fsf"] and tau["lqr"] < tau["fsf"]
    assert tau["lqi"] < tau["fsf-i"]


@pytest.mark.parametrize("name", ["fsf", "lqr", "lqi"])
def test_table_7_4_time_constants_within_30_percent(
    linear_comparison: dict[str, object], name: str
) -> None:
    tau = linear_comparison[name].step.time_constant  # type: ignore[attr-defined]
    assert tau == pytest.approx(TABLE_7_4[name]["tau"], rel=0.3)


@pytest.mark.parametrize("scenario", ["thesis-horizontal", "thesis-vertical"])
def test_nonlinear_comparisons_run_with_and_without_anti_windup(scenario: str) -> None:
    runs = compare_controllers(
        SYSTEM,
        OperatingCondition(),
        ["fsf-i", "lqi", "lqg-i"],
        preset(scenario),
        anti_windup=(False, True),
    )
    names = [run.summary.label for run in runs]
    assert names == ["fsf-i", "fsf-i+aw", "lqi", "lqi+aw", "lqg-i", "lqg-i+aw"]
    for run in runs:
        summary = run.summary
        assert not summary.diverged
        assert np.isfinite(summary.velocity_rmse) and summary.velocity_rmse < 0.03
        assert np.isfinite(summary.step.time_constant)
        assert summary.energy.pump > summary.energy.piston_valve_loss > 0
        assert abs(summary.energy.residual_share) < 5e-3  # the balance closes
        assert summary.status == "ok"


def test_scheduling_holds_the_whole_stroke_where_the_mid_stroke_design_does_not() -> None:
    """From 0.02 m to L - 0.02 m and back: the mid-stroke LQG-I oscillates near the cap end,
    where the piston chamber is small; scheduled on the position it does not."""
    scenario = preset("full-stroke")
    runs = compare_controllers(
        SYSTEM, OperatingCondition(), ["lqg-i", "lqg-i-gs", "lqi-gs"], scenario
    )
    by_name = {run.summary.label: run for run in runs}
    for run in runs:
        assert not run.summary.diverged
    assert (
        by_name["lqg-i"].result.position.min() < 0.03
        and by_name["lqg-i"].result.position.max() > 1.8
    )

    def cap_end(name: str) -> tuple[float, float]:
        result = by_name[name].result
        near = (result.position < 0.1) & (result.time > 2.0)
        error = result.velocity[near] - result.velocity_reference[near]
        return float(np.sqrt(np.mean(error**2))), float(np.ptp(result.piston_pressure[near]))

    mid_rmse, mid_swing = cap_end("lqg-i")
    gs_rmse, gs_swing = cap_end("lqg-i-gs")
    assert mid_rmse > 3 * gs_rmse
    assert mid_swing > 1.5 * gs_swing  # bar of p_p oscillation near the cap end
    assert by_name["lqg-i-gs"].summary.end_rmse < by_name["lqg-i"].summary.end_rmse
    assert by_name["lqi-gs"].summary.velocity_rmse < 0.01


def _loaded(profile: tuple[float, ...], times: tuple[float, ...], duration: float) -> Scenario:
    return dataclasses.replace(
        preset("thesis-horizontal"), duration=duration, metrics_step=None, noise_level=0.0,
        load=LoadProfile(times=times, forces=profile),
    )  # fmt: skip


def test_runs_say_when_their_start_cannot_be_held_or_their_pressures_leave_the_range() -> None:
    controller = _controller("lqi", preset("thesis-horizontal"))
    held = simulate(SYSTEM, controller, _loaded((100e3,), (0.0,), 1.0))
    assert held.status == ("ok", "")
    assert held.lowest_pressure > 0 and held.highest_pressure < SYSTEM.supply.supply_pressure
    unreachable = simulate(SYSTEM, controller, _loaded((1e6,), (0.0,), 0.5))
    status, why = unreachable.status
    assert status == "unreachable" and "p_p would be 662.4 bar" in why
    pushed = simulate(SYSTEM, controller, _loaded((100e3, 100e3, 500e3), (0.0, 0.2, 0.4), 1.5))
    status, why = pushed.status
    assert status == "overpressure" and "above the supply 210 bar by more than 10 %" in why
    assert pushed.highest_pressure > 1.1 * SYSTEM.supply.supply_pressure


def test_run_status_names_cavitation() -> None:
    from smismo.simulation.setup import run_status

    status, why = run_status(SYSTEM, "", False, -0.95e5, 50e5)
    assert status == "cavitation" and "0.05 bar absolute" in why
    assert run_status(SYSTEM, "", True, 0.0, 1e9)[0] == "diverged"


def test_a_run_in_pieces_with_progress_is_the_same_run() -> None:
    scenario = preset("thesis-horizontal")
    controller = _controller("lqg-i", scenario, anti_windup=True)
    whole = simulate(SYSTEM, controller, scenario)
    seen: list[tuple[int, int]] = []
    pieces = simulate(SYSTEM, controller, scenario, progress=lambda d, t: seen.append((d, t)))
    np.testing.assert_array_equal(whole.state, pieces.state)
    np.testing.assert_array_equal(whole.raw_command, pieces.raw_command)
    np.testing.assert_array_equal(whole.estimate, pieces.estimate)
    assert seen[0][0] == 1000 and seen[-1] == (scenario.samples, scenario.samples)
