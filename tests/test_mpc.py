"""Predictive control: the LQI law when the limits are inactive, the exact QP when not."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from smismo._jit import CYCLE_COUNTER
from smismo.control import design, design_model, realise
from smismo.control.model import DesignModel
from smismo.control.mpc import PredictiveController, PredictiveSession, predictive_controller
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import AxisEffects, Scenario, preset
from smismo.simulate import simulate, simulate_reference
from smismo.simulate.kernel import RunLog
from smismo.simulate.predictive import run_predictive
from smismo.simulate.run import _NO_LINEAR_PLANT, _linear_plant, _linear_start, axis_run
from smismo.simulate.setup import run_start, substep_bound
from smismo.simulate.stepwise import run_stepwise
from smismo.study.comparison import design_point
from smismo.study.real_axis import REALISTIC
from smismo.trim import OperatingPoint

pytest.importorskip("osqp")


@pytest.fixture(scope="module")
def model(linearisation_point: OperatingPoint) -> DesignModel:
    return design_model(linearisation_point)


def _random_inputs(
    controller: PredictiveController, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    integrators = np.array([1e-4, 1e3])  # [m, Pa s]
    estimate = np.array([1e-3, 1e5, 1e5])  # [m/s, Pa, Pa]
    scale = integrators if controller.order == 2 else np.concatenate([estimate, integrators])
    z = rng.normal(size=controller.order) * scale
    measurement = controller.measurement_offset * (1 + 0.05 * rng.normal(size=3))
    reference = controller.reference_offset * (1 + 0.1 * rng.normal(size=2))
    return z, measurement, reference


@pytest.mark.parametrize(("estimator", "name"), [(False, "lqi"), (True, "lqg-i")])
def test_without_limits_it_is_the_lq_controller(
    model: DesignModel, estimator: bool, name: str
) -> None:
    predictive = predictive_controller(model, estimator=estimator)
    assert predictive.name == ("mpc-kf" if estimator else "mpc")
    assert predictive.estimates == estimator
    linear = realise(design(name, model))
    session = predictive.session(limit=np.inf)
    rng = np.random.default_rng(3)
    for _ in range(50):
        z, measurement, reference = _random_inputs(predictive, rng)
        u, _, z_next, _ = session.step(z, measurement, reference)
        u_lq, _, z_lq, _ = linear.step(z, measurement, reference, limit=np.inf)
        np.testing.assert_allclose(u, u_lq, rtol=0, atol=1e-9)
        np.testing.assert_allclose(z_next, z_lq, rtol=1e-12, atol=1e-12)
    assert not session.solve_times  # the free optimum was always feasible


def test_constrained_move_is_the_bounded_least_squares_solution(model: DesignModel) -> None:
    """Against scipy's bounded-variable least squares on H = L L' (an independent solver)."""
    controller = predictive_controller(model, horizon=10)
    cholesky = np.linalg.cholesky(controller.hessian)
    session = controller.session()
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(40):
        z, measurement, reference = _random_inputs(controller, rng)
        z = z * 30.0  # large integrator states: plans far beyond the limits
        u, raw, _, _ = session.step(z, measurement, reference)
        dr = reference - controller.reference_offset
        xi = np.concatenate([measurement - controller.measurement_offset, z])
        steady = controller.steady_command @ dr
        q = controller.gradient @ (xi - controller.steady_state @ dr)
        low = np.tile(-1.0 - controller.command_offset - steady, controller.horizon)
        high = np.tile(1.0 - controller.command_offset - steady, controller.horizon)
        if np.all(controller.free_plan @ (xi - controller.steady_state @ dr) <= high) and np.all(
            controller.free_plan @ (xi - controller.steady_state @ dr) >= low
        ):
            continue
        solved += 1
        reference_solution = lsq_linear(
            cholesky.T, -np.linalg.solve(cholesky, q), bounds=(low, high), method="bvls"
        )
        expected = controller.command_offset + steady + reference_solution.x[:2]
        np.testing.assert_allclose(raw, expected, atol=1e-4)
        assert np.all(np.abs(u) <= 1.0)
    assert solved > 10 and session.fallbacks == 0
    assert session.excess < 1e-5


def test_runs_within_the_limits_on_the_nonlinear_plant() -> None:
    system = SystemParameters()
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=4.0, metrics_step=None)
    model = design_model(_design_point(system, scenario))
    controller = predictive_controller(model)
    result = simulate(system, controller, scenario)
    assert not result.diverged
    assert np.max(np.abs(result.raw_command)) <= 1.0 + 1e-9
    assert result.step_time is not None and np.all(result.step_time > 0)
    lqi = simulate(system, realise(design("lqi", model)), scenario)
    assert np.max(np.abs(lqi.raw_command)) > 1.5  # the clipped LQI asks for far more
    again = simulate(system, controller, scenario)
    np.testing.assert_array_equal(again.state, result.state)  # same seed, same run


def test_stepwise_path_matches_the_reference_solver() -> None:
    system = SystemParameters()
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=1.0, metrics_step=None)
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    fast = simulate(system, controller, scenario)
    reference = simulate_reference(system, controller, scenario)
    assert np.max(np.abs(fast.velocity - reference.velocity)) < 1e-6  # [m/s]


def test_linear_scenario_reproduces_the_lqi_run() -> None:
    system, scenario = SystemParameters(), preset("thesis-linear")  # no valve limits
    scenario = dataclasses.replace(scenario, duration=3.0, metrics_step=None)
    model = design_model(_design_point(system, scenario))
    predictive = simulate(system, predictive_controller(model), scenario, plant="linear")
    lqi = simulate(system, realise(design("lqi", model)), scenario, plant="linear")
    np.testing.assert_allclose(predictive.state, lqi.state, rtol=1e-9, atol=1e-9)


def _design_point(system: SystemParameters, scenario: Scenario) -> OperatingPoint:
    return design_point(system, OperatingCondition(), scenario)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": 0}, "horizon"),
        ({"horizon": 500}, "horizon"),
        ({"horizon": 2.5}, "horizon"),
    ],
)
def test_bad_settings_are_rejected(
    model: DesignModel, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ParameterError, match=message):
        predictive_controller(model, **kwargs)  # type: ignore[arg-type]


def test_a_ctrl_c_osqp_caught_during_a_solve_is_passed_on(model: DesignModel) -> None:
    """OSQP's SIGINT handler ends a solve with its own status; the session raises it on."""
    from types import SimpleNamespace

    controller = predictive_controller(model, horizon=10)
    session = controller.session()
    info = SimpleNamespace(status_val=session._interrupted, solve_time=0.0, iter=0)
    session._solver.solve = lambda **_: SimpleNamespace(info=info, x=None)
    rng = np.random.default_rng(7)

    def run() -> None:  # plans far beyond the limits: the first that needs a solve
        for _ in range(40):
            z, measurement, reference = _random_inputs(controller, rng)
            session.step(z * 30.0, measurement, reference)

    with pytest.raises(KeyboardInterrupt):
        run()


_LOST_CTRL_C = """
import os, signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # also where the tests ignore it
import smismo  # first, as the command line does: the threads it starts block SIGINT
import numpy as np
from smismo.control import design_model
from smismo.control.mpc import predictive_controller
from smismo.params import SystemParameters
from smismo.trim import find_operating_point

op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
                          rod_pressure=20e5)
controller = predictive_controller(design_model(op), horizon=10)
session = controller.session()
real = session._solver.solve

def solve(**kwargs):  # as OSQP: a handler of its own for the length of the solve
    previous = signal.signal(signal.SIGINT, lambda *_: None)
    try:
        os.kill(os.getpid(), signal.SIGINT)  # after the solver's last look at its flag
        return real(**kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)

session._solver.solve = solve
rng = np.random.default_rng(7)
try:
    for _ in range(40):  # plans far beyond the limits: the first that needs a solve
        z = rng.normal(size=controller.order) * np.array([1e-4, 1e3]) * 30.0
        session.step(z, controller.measurement_offset, controller.reference_offset)
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(0 if session.solve_times else 3)
"""


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks here")
def test_a_ctrl_c_a_solver_s_own_handler_would_lose_reaches_python() -> None:
    """A Ctrl-C while OSQP's handler is in place, after its last check, is not lost."""
    done = subprocess.run([sys.executable, "-c", _LOST_CTRL_C], capture_output=True, timeout=300)
    assert done.returncode == 130, done.stderr.decode()[-2000:]


def test_the_libraries_threads_leave_ctrl_c_to_the_main_thread() -> None:
    """Every thread smismo's import starts blocks SIGINT (the kernel picks the main one)."""
    script = (
        "import os, smismo.cli\n"
        "ts = os.listdir('/proc/self/task')\n"
        "masks = [int(next(l for l in open(f'/proc/self/task/{t}/status') if"
        " l.startswith('SigBlk')).split()[1], 16) for t in sorted(ts, key=int)]\n"
        "print(len(ts), *[(m >> 1) & 1 for m in masks])\n"
    )
    if not Path("/proc/self/task").is_dir():
        pytest.skip("no /proc here")
    # without the thread limits distributed's import sets for its workers (os.environ)
    limits = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    env = {name: value for name, value in os.environ.items() if name not in limits}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    count, main, *others = (int(x) for x in done.stdout.split())
    assert count > 1 and main == 0 and others and all(others), done.stdout


def _both_loops(
    controller: PredictiveController, scenario: Scenario, linear: bool = False
) -> tuple[RunLog, RunLog, PredictiveSession, PredictiveSession, np.ndarray]:
    """The same run on the compiled predictive loop and on the step-by-step loop."""
    system = SystemParameters()
    begin = run_start(system, controller, scenario)
    n = scenario.samples
    if linear:
        op, model = _linear_plant(controller, begin.system)
        initial = _linear_start(op, begin.start, model.transition, model.inputs)
    else:
        model, initial = _NO_LINEAR_PLANT, begin.start.state()
    width = initial.size
    bound = substep_bound(begin.system, scenario.sample_time)
    logs, sessions, times = [], [], np.full(n, np.nan)
    for compiled in (True, False):
        log = RunLog(np.full((n, width), np.nan), np.full((n, 2), np.nan),
                     np.full((n, 2), np.nan), np.full((n, controller.order), np.nan),
                     np.full((n, 5), np.nan), np.full(width, np.nan),
                     np.full(controller.order, np.nan))  # fmt: skip
        session = controller.session(begin.limit)
        assert isinstance(session, PredictiveSession)
        arguments = (
            session, initial, begin.constants, linear, model, begin.controller_state,
            scenario.references(), scenario.forces(), scenario.noise(begin.noise_scale),
            scenario.sample_time, 1.0, bound, log,
        )  # fmt: skip
        axis = axis_run(scenario, begin, scenario.seed)  # each loop advances its own
        if compiled:
            done = run_predictive(*arguments, times, axis)
        else:
            done = run_stepwise(*arguments, np.empty(n), None, axis)
        assert done == n
        logs.append(log)
        sessions.append(session)
    return logs[0], logs[1], sessions[0], sessions[1], times


@pytest.mark.parametrize("axis", [False, True])
def test_the_compiled_loop_runs_the_step_by_step_loop_s_samples(axis: bool) -> None:
    """Same law (the compiled plan), same plant steps: equal to round-off, same solves."""
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=2.0, metrics_step=None,
                                   axis=REALISTIC if axis else AxisEffects())  # fmt: skip
    system = SystemParameters()
    controller = predictive_controller(design_model(_design_point(system, scenario)),
                                       anti_windup=True)  # fmt: skip
    compiled, stepwise, fast, slow, times = _both_loops(controller, scenario)
    assert len(fast.solve_times) == len(slow.solve_times) > 100  # the limits bind
    assert fast.fallbacks == slow.fallbacks == 0
    np.testing.assert_allclose(compiled.states, stepwise.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(compiled.commands, stepwise.commands, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.controller, stepwise.controller, rtol=1e-9, atol=1e-12)
    assert np.all(np.isfinite(times)) == CYCLE_COUNTER
    solved = times[np.isfinite(times)]
    assert np.all(solved > 0.0)
    # a step with a solve takes at least OSQP's own time for it
    assert np.sum(solved) >= sum(fast.solve_times)


def test_the_compiled_loop_runs_the_linear_model() -> None:
    system, scenario = SystemParameters(), preset("thesis-linear")
    scenario = dataclasses.replace(scenario, duration=2.0, metrics_step=None)
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    compiled, stepwise, _, _, _ = _both_loops(controller, scenario, linear=True)
    np.testing.assert_allclose(compiled.states, stepwise.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(compiled.end_state, stepwise.end_state, rtol=1e-12, atol=1e-12)


def test_a_run_in_pieces_is_the_whole_run_to_the_last_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr("smismo.simulate.predictive.PROGRESS_PERIOD", 0.0)  # report each piece
    system = SystemParameters()
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=3.0, metrics_step=None)
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    shown: list[int] = []
    whole = simulate(system, controller, scenario)
    pieces = simulate(system, controller, scenario, progress=lambda done, _: shown.append(done))
    np.testing.assert_array_equal(whole.state, pieces.state)
    np.testing.assert_array_equal(whole.raw_command, pieces.raw_command)
    assert len(shown) >= 2 and shown == sorted(shown) and shown[-1] < scenario.samples
