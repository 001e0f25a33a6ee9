"""Predictive control: the LQI law when the limits are inactive, the exact QP when not."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from smismo.control import design, design_model, realise
from smismo.control.model import DesignModel
from smismo.control.mpc import (
    PredictiveController,
    PredictiveSession,
    QpSolver,
    predictive_controller,
)
from smismo.control.programme import BoxProgramme, Solution
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import AxisEffects, Scenario, preset
from smismo.simulation import simulate, simulate_reference
from smismo.simulation.kernel import AxisRun, RunLog
from smismo.simulation.predictive import run_predictive
from smismo.simulation.run import _NO_LINEAR_PLANT, _linear_plant, _linear_start, axis_run
from smismo.simulation.setup import run_start, substep_bound
from smismo.simulation.stepwise import LoopInputs, run_stepwise
from smismo.study.comparison import design_point
from smismo.study.real_axis import REALISTIC
from smismo.trim import OperatingPoint

needs_osqp = pytest.mark.skipif(
    importlib.util.find_spec("osqp") is None, reason="OSQP (the [mpc] extra) is not installed"
)
SOLVERS = ["active-set", pytest.param("osqp", marks=needs_osqp)]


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


@pytest.mark.parametrize(
    ("qp_solver", "within"),
    [("active-set", 1e-9), pytest.param("osqp", 1e-4, marks=needs_osqp)],
)
def test_constrained_move_is_the_bounded_least_squares_solution(
    model: DesignModel, qp_solver: QpSolver, within: float
) -> None:
    """Against scipy's bounded-variable least squares on H = L L' (an independent solver).

    The active-set solver meets it to round-off, OSQP to its tolerance.
    """
    controller = predictive_controller(model, horizon=10, qp_solver=qp_solver)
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
            cholesky.T, -np.linalg.solve(cholesky, q), bounds=(low, high), method="bvls",
            tol=1e-15, lsmr_tol=None,
        )  # fmt: skip
        expected = controller.command_offset + steady + reference_solution.x[:2]
        np.testing.assert_allclose(raw, expected, atol=within)
        assert np.all(np.abs(u) <= 1.0)
    assert solved > 10 and session.fallbacks == 0
    assert session.excess < (1e-5 if qp_solver == "osqp" else 1e-15)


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
        ({"qp_solver": "cvxopt"}, "qp_solver 'cvxopt': allowed active-set, osqp"),
    ],
)
def test_bad_settings_are_rejected(
    model: DesignModel, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ParameterError, match=message):
        predictive_controller(model, **kwargs)  # type: ignore[arg-type]


@needs_osqp
def test_the_solver_object_solves_as_osqp_s_interface_does(model: DesignModel) -> None:
    """Solves through OSQP's solver object give its interface's solutions, bit for bit."""
    controller = predictive_controller(model, horizon=10)
    direct, public = (BoxProgramme(controller.hessian, 1e-7, 4000) for _ in range(2))
    assert direct.direct
    public._direct = None  # the interface's own update and solve
    rng = np.random.default_rng(3)
    moves = controller.hessian.shape[0]
    for k in range(30):  # warm-started from one another, as in a run
        gradient = np.asarray(rng.normal(size=moves) * 50.0)
        low = np.asarray(-rng.uniform(0.1, 1.0, moves))
        high = np.asarray(rng.uniform(0.1, 1.0, moves))
        if k == 5:
            low[:] = -np.inf  # clamped onto OSQP's infinity, as the interface does
        if k == 9:
            high[:] = np.inf
        ours, theirs = direct.solve(gradient, low, high), public.solve(gradient, low, high)
        assert ours.status == theirs.status == direct.solved
        assert ours.iterations == theirs.iterations
        assert np.array_equal(ours.x, theirs.x)
        assert np.all(ours.x >= low - 1e-6) and np.all(ours.x <= high + 1e-6)


@needs_osqp
def test_a_ctrl_c_osqp_caught_during_a_solve_is_passed_on(model: DesignModel) -> None:
    """OSQP's SIGINT handler ends a solve with its own status; the session raises it on."""
    controller = predictive_controller(model, horizon=10, qp_solver="osqp")
    session = controller.session()
    assert session._programme is not None
    interrupted = Solution(session._programme.interrupted, 0, 0.0, np.zeros(20))
    session._programme.solve = lambda *_: interrupted  # type: ignore[method-assign]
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
controller = predictive_controller(design_model(op), horizon=10, qp_solver="osqp")
session = controller.session()
real = session._programme.solve

def solve(*arguments):  # as OSQP: a handler of its own for the length of the solve
    previous = signal.signal(signal.SIGINT, lambda *_: None)
    try:
        os.kill(os.getpid(), signal.SIGINT)  # after the solver's last look at its flag
        return real(*arguments)
    finally:
        signal.signal(signal.SIGINT, previous)

session._programme.solve = solve
rng = np.random.default_rng(7)
try:
    for _ in range(40):  # plans far beyond the limits: the first that needs a solve
        z = rng.normal(size=controller.order) * np.array([1e-4, 1e3]) * 30.0
        session.step(z, controller.measurement_offset, controller.reference_offset)
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(0 if session.solve_times else 3)
"""


@pytest.mark.slow
@needs_osqp
@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks here")
def test_a_ctrl_c_a_solver_s_own_handler_would_lose_reaches_python() -> None:
    """A Ctrl-C while OSQP's handler is in place, after its last check, is not lost."""
    done = subprocess.run([sys.executable, "-c", _LOST_CTRL_C], capture_output=True, timeout=300)
    assert done.returncode == 130, done.stderr.decode()[-2000:]


_LOOP_CTRL_C = """
import os, signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # also where the tests ignore it
import smismo
from smismo.control.mpc import PredictiveSession
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study.comparison import build_controller

scenario = preset("thesis-vertical")
controller = build_controller("mpc", SystemParameters(), OperatingCondition(), scenario)
controller = controller.with_solver("osqp")  # the loop returns to Python for its solves
solves = []
real = PredictiveSession.solve

def solve(self, **options):  # a Ctrl-C at the first solve, while OSQP's handler is in place
    if not solves:
        previous = signal.signal(signal.SIGINT, lambda *_: None)
        try:
            os.kill(os.getpid(), signal.SIGINT)
        finally:
            signal.signal(signal.SIGINT, previous)
    solves.append(1)
    return real(self, **options)

PredictiveSession.solve = solve
try:
    simulate(SystemParameters(), controller, scenario)
except KeyboardInterrupt:
    # raised at the end of the piece (1 000 samples) the Ctrl-C came in, not later
    sys.exit(130 if 0 < len(solves) <= 1000 else 4)
sys.exit(0 if solves else 3)
"""


@pytest.mark.slow
@needs_osqp
@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks here")
def test_a_ctrl_c_during_the_compiled_loop_s_solves_stops_the_run() -> None:
    """The compiled loop holds a Ctrl-C back over a piece and its solves, then raises it."""
    done = subprocess.run([sys.executable, "-c", _LOOP_CTRL_C], capture_output=True, timeout=300)
    assert done.returncode == 130, done.stderr.decode()[-2000:]


@pytest.mark.slow
@needs_osqp
def test_the_libraries_threads_leave_ctrl_c_to_the_main_thread() -> None:
    """Every thread smismo's modules and its parallel kernel start blocks SIGINT."""
    script = (
        "import os, pkgutil, importlib, smismo\n"
        "for m in pkgutil.walk_packages(smismo.__path__, 'smismo.'):\n"
        "    if not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        "import control, osqp  # imported where they are used\n"
        "from smismo.simulation.batch import simulate_batch\n"
        "from smismo.control.catalogue import build\n"
        "from smismo.scenario import preset\n"
        "import dataclasses\n"
        "scenario = dataclasses.replace(\n"
        "    preset('thesis-horizontal'), duration=2.5, metrics_step=2.0)\n"
        "system = smismo.SystemParameters()\n"
        "lqi = build('lqi', system, smismo.OperatingCondition())\n"
        "simulate_batch([system, system], lqi, scenario, [1, 2])  # starts the OpenMP team\n"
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
    controller: PredictiveController,
    scenario: Scenario,
    linear: bool = False,
    noise: np.ndarray | None = None,
    prepare: Callable[[PredictiveSession], None] = lambda session: None,
) -> tuple[list[RunLog], list[PredictiveSession], list[AxisRun], list[int], np.ndarray]:
    """The same run on the compiled predictive loop and on the step-by-step loop.

    Returns, for each loop (compiled first): its log, session, axis effects and samples
    completed; and the compiled loop's step times.
    """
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
    noise = scenario.noise(begin.noise_scale) if noise is None else noise
    logs, sessions, axes, done, times = [], [], [], [], np.full(n, np.nan)
    for compiled in (True, False):
        log = RunLog.empty(n, width, controller.order)
        session = controller.session(begin.limit)
        assert isinstance(session, PredictiveSession)
        prepare(session)
        axis = axis_run(scenario, begin, scenario.seed)  # each loop advances its own
        inputs = LoopInputs(
            initial, begin.constants, linear, model, begin.controller_state,
            scenario.references(), scenario.forces(), noise, scenario.sample_time, 1.0, bound,
            log, times if compiled else np.empty(n), axis,
        )  # fmt: skip
        if compiled:
            done.append(run_predictive(session, inputs))
        else:
            done.append(run_stepwise(session, inputs))
        logs.append(log)
        sessions.append(session)
        axes.append(axis)
    return logs, sessions, axes, done, times


def _assert_close(actual: np.ndarray, desired: np.ndarray, share: float = 1e-12) -> None:
    """Equal to ``share`` of each column's largest magnitude (NaN where the other is)."""
    actual, desired = np.atleast_2d(actual.T).T, np.atleast_2d(desired.T).T  # columns
    scale = np.nanmax(np.abs(desired), axis=0, initial=1e-300)
    np.testing.assert_allclose(actual / scale, desired / scale, rtol=0, atol=share)


def _assert_same_runs(compiled: RunLog, stepwise: RunLog) -> None:
    """The two loops' logs to round-off (NaN where either stopped)."""
    for field in ("states", "end_state"):
        _assert_close(getattr(compiled, field), getattr(stepwise, field))
    for field in ("commands", "raw", "inputs"):  # a Kalman filter's gains amplify round-off
        _assert_close(getattr(compiled, field), getattr(stepwise, field), 1e-10)
    for field in ("controller", "end_controller"):  # integrators that add it up
        _assert_close(getattr(compiled, field), getattr(stepwise, field), 1e-9)


@pytest.mark.parametrize("qp_solver", SOLVERS)
@pytest.mark.parametrize(
    ("name", "axis", "estimator"),
    [("thesis-vertical", False, False), ("thesis-vertical", True, False),
     ("thesis-horizontal", False, True)],  # where each binds the limits within 3 s
)  # fmt: skip
def test_the_compiled_loop_runs_the_step_by_step_loop_s_samples(
    name: str, axis: bool, estimator: bool, qp_solver: QpSolver
) -> None:
    """Same law (the compiled plan), same plant steps: equal to round-off, same solves."""
    scenario = dataclasses.replace(preset(name), duration=3.0, metrics_step=None,
                                   axis=REALISTIC if axis else AxisEffects())  # fmt: skip
    system = SystemParameters()
    controller = predictive_controller(design_model(_design_point(system, scenario)),
                                       estimator=estimator, anti_windup=True,
                                       qp_solver=qp_solver)  # fmt: skip
    logs, (fast, slow), axes, done, times = _both_loops(controller, scenario)
    assert done == [scenario.samples] * 2
    assert len(fast.iterations) == len(slow.iterations) > 100  # the limits bind
    assert fast.iterations == slow.iterations and fast.fallbacks == slow.fallbacks == 0
    _assert_same_runs(*logs)
    if axis:
        np.testing.assert_allclose(axes[0].measured, axes[1].measured, rtol=1e-12, atol=1e-12)
        if qp_solver == "osqp":  # the same solutions, bit for bit
            np.testing.assert_array_equal(axes[0].held, axes[1].held)
        else:  # the solver compiled into the loop rounds its last bits otherwise
            np.testing.assert_allclose(axes[0].held, axes[1].held, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(times)) and np.all(times > 0.0)
    # a step with a solve takes at least OSQP's own time for it (the compiled loop lists
    # none of the active-set solver's, which its samples' times include)
    assert np.sum(times) >= sum(fast.solve_times)
    assert (len(fast.solve_times) > 0) == (qp_solver == "osqp")


def test_the_loops_stop_alike_where_the_run_stops_being_finite() -> None:
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=1.0, metrics_step=None)
    system = SystemParameters()
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    begin = run_start(system, controller, scenario)
    noise = scenario.noise(begin.noise_scale)
    noise[400, 1] = np.nan  # a reading that is not a number: the commands follow
    logs, _, _, done, times = _both_loops(controller, scenario, noise=noise)
    assert done[0] == done[1] == 400
    _assert_same_runs(*logs)
    assert np.all(np.isfinite(times[:401])) and np.all(np.isnan(times[401:]))


@needs_osqp
def test_the_loops_fall_back_alike_where_osqp_fails() -> None:
    def failing(session: PredictiveSession) -> None:  # every solve ends unsolved
        programme = session._programme
        assert programme is not None
        real = programme.solve

        def solve(
            gradient: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
        ) -> Solution:
            return real(gradient, low, high)._replace(status=-999, iterations=1)

        programme.solve = solve  # type: ignore[method-assign]

    scenario = dataclasses.replace(preset("thesis-vertical"), duration=1.0, metrics_step=None)
    system = SystemParameters()
    controller = predictive_controller(
        design_model(_design_point(system, scenario)), qp_solver="osqp"
    )
    logs, (fast, slow), _, done, _ = _both_loops(controller, scenario, prepare=failing)
    assert done[0] == done[1] == scenario.samples
    assert fast.fallbacks == slow.fallbacks > 10
    _assert_same_runs(*logs)


def test_the_loops_fall_back_alike_where_the_active_set_solver_reaches_its_cap() -> None:
    """At its step cap the sample applies the clipped LQI, counted, in either loop."""
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=1.0, metrics_step=None)
    system = SystemParameters()
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    assert controller.step_cap == 4 * controller.hessian.shape[0]
    capped = dataclasses.replace(controller, step_cap=1)
    logs, (fast, slow), _, done, _ = _both_loops(capped, scenario)
    assert done[0] == done[1] == scenario.samples
    assert fast.fallbacks == slow.fallbacks > 10
    assert fast.iterations == slow.iterations
    _assert_same_runs(*logs)
    fell_back = logs[0].raw  # where the cap was reached, the raw command is the LQI's
    result = simulate(system, capped, scenario)
    assert result.fallbacks == fast.fallbacks and result.solves == len(fast.iterations)
    assert np.max(np.abs(fell_back)) > 1.0  # the LQI's command beyond the limits, clipped
    assert np.max(np.abs(logs[0].commands)) <= 1.0


def test_the_compiled_loop_refuses_arrays_of_another_run() -> None:
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=0.5, metrics_step=None)
    system = SystemParameters()
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    begin = run_start(system, controller, scenario)
    n = scenario.samples
    short = RunLog(np.zeros((n - 1, 4)), np.zeros((n, 2)), np.zeros((n, 2)),
                   np.zeros((n, controller.order)), np.zeros((n, 5)), np.zeros(4),
                   np.zeros(controller.order))  # fmt: skip
    with pytest.raises(ParameterError, match=r"log.states has shape \(499, 4\)"):
        run_predictive(
            controller.session(),
            LoopInputs(
                begin.start.state(), begin.constants, False, _NO_LINEAR_PLANT,
                begin.controller_state, scenario.references(), scenario.forces(),
                scenario.noise(begin.noise_scale), scenario.sample_time, 1.0, 4, short,
                np.empty(n), axis_run(scenario, begin, scenario.seed),
            ),
        )  # fmt: skip


def test_the_compiled_loop_runs_the_linear_model() -> None:
    system, scenario = SystemParameters(), preset("thesis-linear")
    scenario = dataclasses.replace(scenario, duration=2.0, metrics_step=None)
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    logs, _, _, done, _ = _both_loops(controller, scenario, linear=True)
    assert done == [scenario.samples] * 2
    _assert_same_runs(*logs)


def test_a_run_in_pieces_is_the_whole_run_to_the_last_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr("smismo.simulation.predictive.PROGRESS_PERIOD", 0.0)  # report each piece
    system = SystemParameters()
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=3.0, metrics_step=None)
    controller = predictive_controller(design_model(_design_point(system, scenario)))
    shown: list[int] = []
    whole = simulate(system, controller, scenario)
    pieces = simulate(system, controller, scenario, progress=lambda done, _: shown.append(done))
    np.testing.assert_array_equal(whole.state, pieces.state)
    np.testing.assert_array_equal(whole.raw_command, pieces.raw_command)
    assert len(shown) >= 2 and shown == sorted(shown) and shown[-1] < scenario.samples
