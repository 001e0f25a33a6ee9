"""What a real axis adds: each effect against its analytic case, in every path."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smismo import plant
from smismo.control import Controller, Realisation, catalogue
from smismo.control.margins import delay_margin
from smismo.errors import ConfigError, ParameterError
from smismo.export.in_the_loop import compile_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import (
    AxisEffects,
    LoadProfile,
    ReferenceSegment,
    Scenario,
    Sensors,
    Timing,
    ValveEffects,
    dumps_scenario,
    load_scenario,
    preset,
    save_scenario,
)
from smismo.simulation import axis as real_axis
from smismo.simulation import simulate, simulate_batch, simulate_reference
from smismo.simulation.kernel import RunLog
from smismo.simulation.run import _NO_LINEAR_PLANT, axis_run
from smismo.simulation.setup import run_start, substep_bound
from smismo.simulation.stepwise import LoopInputs, run_stepwise
from smismo.study.comparison import build_controller

SYSTEM = SystemParameters()
CONDITION = OperatingCondition()
ROD_PRESSURE = preset("thesis-horizontal").rod_pressure_reference
"""The thesis' rod-pressure reference [Pa]."""
LINEAR = [name for name in catalogue.names() if not catalogue.entry(name).predictive]


def _step(duration: float = 1.0, noise: float = 0.0) -> Scenario:
    """A velocity step of 10 % at 0.2 s at the linearisation point's load."""
    return Scenario(
        name="step",
        duration=duration,
        velocity_reference=(
            ReferenceSegment(start=0.0, value=CONDITION.velocity),
            ReferenceSegment(start=0.2, value=1.1 * CONDITION.velocity),
        ),
        load=LoadProfile.constant(CONDITION.external_force),
        rod_pressure_reference=ROD_PRESSURE,
        noise_level=noise,
    )


def _every_sensor(**values: float) -> Sensors:
    return Sensors.of(**{name: dict(values) for name in ("x_p", "v", "p_p", "p_r")})


def _with(scenario: Scenario, **parts: object) -> Scenario:
    return dataclasses.replace(scenario, axis=AxisEffects(**parts))  # type: ignore[arg-type]


def _lqi() -> Controller:
    return catalogue.build("lqi", SYSTEM, CONDITION)


# --- the options -------------------------------------------------------------------------


def test_every_effect_is_off_by_default() -> None:
    assert not Scenario().axis.active
    assert not preset("thesis-horizontal").axis.active
    assert "[axis" not in dumps_scenario(preset("thesis-horizontal"))


def test_a_scenario_file_keeps_its_axis_effects(tmp_path: object) -> None:
    effects = AxisEffects(
        sensors=Sensors.of(p_p={"delay": 0.002, "bits": 12, "low": 0.0, "high": 250e5}),
        valves=ValveEffects(dead_band=0.03, flow_asymmetry=-0.1, command_delay=0.001),
        timing=Timing(jitter=1e-5, computation_delay=2e-4),
    )
    scenario = dataclasses.replace(preset("thesis-horizontal"), axis=effects)
    path = save_scenario(scenario, tmp_path / "axis.toml")  # type: ignore[operator]
    assert load_scenario(path) == scenario
    assert effects.sensors.p_p.quantisation == pytest.approx(250e5 / 4096)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Sensors.of(p_p={"bits": 12}), "needs the range"),
        (lambda: Sensors.of(p_p={"bits": 12.5, "low": 0.0, "high": 1.0}), "not an integer"),
        (lambda: Sensors.of(v={"step": 1e-3, "bits": 8, "low": -1.0, "high": 1.0}), "or the bits"),
        (lambda: Sensors.of(p_r={"low": 1.0}), "both low and high"),
        (lambda: Sensors.of(p_r={"low": 1.0, "high": 0.5}), "must exceed low"),
        (lambda: Sensors.of(p_q={"delay": 1e-3}), "no such signal"),
        (lambda: Sensors.of(p_p={"delay": 2.0}), "sensors.p_p.delay"),
        (lambda: ValveEffects(dead_band=0.5), "valves.dead_band"),
        (lambda: ValveEffects(flow_asymmetry=0.6), "valves.flow_asymmetry"),
        (lambda: Timing(jitter=-1e-6), "timing.jitter"),
        (
            lambda: dataclasses.replace(
                preset("thesis-horizontal"), axis=AxisEffects(timing=Timing(jitter=2e-4))
            ),
            "3 standard deviations",
        ),
    ],
)
def test_a_bad_setting_is_a_clear_error(make: object, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        make()  # type: ignore[operator]


def test_a_scenario_file_with_an_unknown_axis_key_is_refused(tmp_path: object) -> None:
    path = tmp_path / "bad.toml"  # type: ignore[operator]
    path.write_text("[axis.valves]\ndeadband = 0.1\n")
    with pytest.raises((ConfigError, ParameterError), match="deadband"):
        load_scenario(path)
    path.write_text("[axis.sensors.q]\ndelay = 0.1\n")
    with pytest.raises(ConfigError, match="unknown key 'q'"):
        load_scenario(path)


# --- each effect against its analytic case -----------------------------------------------


def test_a_whole_sample_delay_shifts_the_reading_by_exactly_that_delay() -> None:
    scenario = _with(_step(), sensors=_every_sensor(delay=0.003))
    result = simulate(SYSTEM, _lqi(), scenario)
    true = result.state[:, 1:4]
    assert np.array_equal(result.measurement[3:], true[:-3])
    assert np.array_equal(result.measurement[:3], np.repeat(true[:1], 3, axis=0))


def test_a_fractional_delay_interpolates_between_the_instants() -> None:
    scenario = _with(_step(), sensors=Sensors.of(v={"delay": 0.0025}))
    result = simulate(SYSTEM, _lqi(), scenario)
    v = result.velocity
    expected = 0.5 * (v[1:-2] + v[:-3])  # 2.5 samples late: between k - 3 and k - 2
    np.testing.assert_allclose(result.measurement[3:, 0], expected, rtol=0, atol=1e-15)


def test_a_command_delay_holds_each_command_that_much_longer() -> None:
    scenario = _with(_step(), valves=ValveEffects(command_delay=0.002))
    result = simulate(SYSTEM, _lqi(), scenario)
    assert result.valve_command is not None
    assert np.array_equal(result.valve_command[2:], result.command[:-2])
    assert np.array_equal(result.valve_command[:2], np.repeat(result.command[:1], 2, axis=0))


def test_a_computation_delay_of_a_sample_is_a_command_delay_of_a_sample() -> None:
    computed = simulate(SYSTEM, _lqi(), _with(_step(), timing=Timing(computation_delay=1e-3)))
    delayed = simulate(SYSTEM, _lqi(), _with(_step(), valves=ValveEffects(command_delay=1e-3)))
    assert np.array_equal(computed.state, delayed.state)


def test_a_quantised_reading_is_within_half_a_step_of_the_signal() -> None:
    step = 0.5e5  # Pa
    scenario = _with(_step(noise=0.1), sensors=Sensors.of(p_p={"step": step}, p_r={"step": step}))
    result = simulate(SYSTEM, _lqi(), scenario)
    ideal = simulate(SYSTEM, _lqi(), _step(noise=0.1))
    noise = ideal.measurement - ideal.state[:, 1:4]  # the same seed: the same noise
    error = result.measurement[:, 1:] - (result.state[:, 2:4] + noise[:, 1:])
    assert np.max(np.abs(error)) <= 0.5 * step * (1 + 1e-12)
    assert np.max(np.abs(error)) > 0.4 * step  # it does quantise
    assert np.allclose(np.round(result.measurement[:, 1:] / step), result.measurement[:, 1:] / step)


def test_a_converter_of_bits_has_its_codes_from_the_range_s_low_end() -> None:
    """3 bits over 0.3-8.3 bar: the 8 codes 0.3 + k bar, k = 0 ... 7, and nothing beyond."""
    bar = 1e5
    effects = AxisEffects(sensors=Sensors.of(p_p={"bits": 3, "low": 0.3 * bar, "high": 8.3 * bar}))
    table = real_axis.sensor_table(effects, 1e-3)[np.newaxis]
    state = real_axis.axis_state(4, 1, np.zeros((4, 1)), np.zeros((2, 1)))
    out, readings = np.empty((4, 1)), set()
    for k, pressure in enumerate(np.linspace(-2 * bar, 12 * bar, 1401)):
        real_axis.sense(
            table, 0, state.lagged, state.previous, state.times, state.history,
            state.recorded, 0, float(k), 0.0, 0.0, pressure, 0.0, 0.0, 0.0, 0.0, out,
        )  # fmt: skip
        readings.add(round(out[2, 0] / bar, 9))
        if 0.3 * bar <= pressure <= 7.3 * bar:
            assert abs(out[2, 0] - pressure) <= 0.5 * bar * (1 + 1e-12)
    assert sorted(readings) == [round(0.3 + k, 9) for k in range(8)]


def test_a_reading_saturates_at_the_sensor_range() -> None:
    scenario = _with(_step(), sensors=Sensors.of(p_p={"low": 0.0, "high": 40e5}))
    result = simulate(SYSTEM, _lqi(), scenario)
    assert result.state[0, 2] > 40e5
    assert np.max(result.measurement[:, 1]) == 40e5


@pytest.mark.parametrize("frequency", [2.0, 20.0, 60.0])  # rad/s
def test_a_transducer_lag_attenuates_a_sine_as_a_first_order_system(frequency: float) -> None:
    sample_time, lag = 1e-3, 0.02  # s
    effects = AxisEffects(sensors=Sensors.of(v={"lag": lag}))
    table = real_axis.sensor_table(effects, sample_time)[np.newaxis]
    state = real_axis.axis_state(4, 1, np.zeros((4, 1)), np.zeros((2, 1)))
    samples = int(20 * 2 * math.pi / frequency / sample_time) + 5000
    time = np.arange(samples) * sample_time
    signal = np.sin(frequency * time)
    out, read = np.empty((4, 1)), np.empty(samples)
    for k in range(samples):
        real_axis.sense(
            table, 0, state.lagged, state.previous, state.times, state.history,
            state.recorded, 0, float(k), 0.0, signal[k], 0.0, 0.0, 0.0, 0.0, 0.0, out,
        )  # fmt: skip
        read[k] = out[1, 0]
    settled = slice(samples // 2, samples)
    fitted = np.linalg.lstsq(
        np.column_stack([np.sin(frequency * time[settled]), np.cos(frequency * time[settled])]),
        read[settled], rcond=None,
    )[0]  # fmt: skip
    expected = 1.0 / math.sqrt(1.0 + (frequency * lag) ** 2)
    # exact for a signal linear between instants; a sine departs from that by (w T)^2 / 12
    assert math.hypot(*fitted) == pytest.approx(expected, rel=(frequency * sample_time) ** 2 / 8)
    assert math.atan2(-fitted[1], fitted[0]) == pytest.approx(math.atan(frequency * lag), rel=1e-3)


def test_a_zero_offset_adds_itself() -> None:
    scenario = _with(_step(), sensors=Sensors.of(p_r={"offset": -2e5}))
    result = simulate(SYSTEM, _lqi(), scenario)
    assert np.array_equal(result.measurement[:, 2], result.state[:, 3] + -2e5)
    # the integral action holds the reading at the reference: the true pressure 2 bar above
    assert result.rod_pressure[-1] == pytest.approx(ROD_PRESSURE + 2e5, abs=0.05e5)


def _constants(dead_band: float = 0.0, asymmetry: float = 0.0) -> plant.PlantConstants:
    return plant.with_valve_effects(plant.plant_constants(SYSTEM), dead_band, asymmetry)


def test_the_dead_band_passes_no_flow_inside_it_and_the_nominal_flow_at_full_opening() -> None:
    band = 0.05
    c, ideal = _constants(band), _constants()
    state = np.array([0.25, 0.0, 60e5, 30e5])
    for command in np.linspace(-band, band, 41):
        openings = plant.valve_openings(state, np.array([command, command]), c)
        assert plant.valve_flows(*openings, 60e5, 30e5, c) == (0.0, 0.0)
    for command in (-1.0, 1.0):
        full = plant.valve_openings(state, np.array([command, command]), c)
        assert plant.valve_flows(*full, 60e5, 30e5, c) == plant.valve_flows(
            command, command, 60e5, 30e5, ideal
        )
    half = plant.valve_openings(state, np.array([0.5, -0.5]), c)
    assert half == pytest.approx(((0.5 - band) / (1 - band), -(0.5 - band) / (1 - band)))


def test_the_flow_asymmetry_scales_each_direction() -> None:
    c, ideal = _constants(asymmetry=0.2), _constants()
    towards_supply = plant.valve_flows(0.5, -0.5, 60e5, 30e5, c)
    towards_tank = plant.valve_flows(-0.5, 0.5, 60e5, 30e5, c)
    nominal_supply = plant.valve_flows(0.5, -0.5, 60e5, 30e5, ideal)
    nominal_tank = plant.valve_flows(-0.5, 0.5, 60e5, 30e5, ideal)
    assert np.allclose(np.divide(towards_supply, nominal_supply), 1.2, rtol=1e-14)
    assert np.allclose(np.divide(towards_tank, nominal_tank), 0.8, rtol=1e-14)


@pytest.mark.parametrize("spool", [False, True])
def test_the_jacobian_knows_the_valve_effects(spool: bool) -> None:
    system = dataclasses.replace(
        SYSTEM, model=dataclasses.replace(SYSTEM.model, spool_dynamics=spool)
    )
    c = plant.with_valve_effects(plant.plant_constants(system), 0.04, 0.15)
    state = np.array([0.25, 0.02, 60e5, 30e5] + ([0.3, 0.0, -0.45, 0.0] if spool else []))
    command = np.array([0.3, -0.45])
    a, b, _ = plant.state_jacobian(state, command, 100e3, c)
    for j in range(2):
        step = np.zeros(2)
        step[j] = 1e-7
        numeric = (
            plant.state_derivative(state, command + step, 100e3, c)
            - plant.state_derivative(state, command - step, 100e3, c)
        ) / 2e-7
        np.testing.assert_allclose(b[:, j], numeric, rtol=1e-6, atol=1e-3)
    if spool:
        for j in (4, 6):
            step = np.zeros(state.size)
            step[j] = 1e-7
            numeric = (
                plant.state_derivative(state + step, command, 100e3, c)
                - plant.state_derivative(state - step, command, 100e3, c)
            ) / 2e-7
            np.testing.assert_allclose(a[:, j], numeric, rtol=1e-6, atol=1e-3)


def test_a_run_with_valve_effects_starts_at_rest() -> None:
    """The start's commands hold the same steady state through the dead band and asymmetry."""
    scenario = _with(_step(), valves=ValveEffects(dead_band=0.04, flow_asymmetry=0.1))
    begin = run_start(SYSTEM, _lqi(), scenario)
    derivative = plant.state_derivative(
        begin.start.state(), begin.start.command(), begin.start.external_force, begin.constants
    )
    assert np.max(np.abs(derivative[1:] / np.array([1.0, 1e9, 1e9]))) < 1e-6
    result = simulate(SYSTEM, _lqi(), dataclasses.replace(scenario, duration=0.15))
    assert np.max(np.abs(result.velocity - CONDITION.velocity)) < 1e-6


def test_jitter_is_seeded_and_bounded() -> None:
    scenario = _with(_step(), timing=Timing(jitter=5e-5))
    offsets = scenario.sample_offsets()
    assert np.array_equal(offsets, scenario.sample_offsets())
    assert not np.array_equal(offsets, scenario.sample_offsets(seed=1))
    assert np.max(np.abs(offsets)) <= 3 * 0.05 + 1e-15  # samples
    assert np.std(offsets) == pytest.approx(0.05, rel=0.1)
    first = simulate(SYSTEM, _lqi(), scenario)
    again = simulate(SYSTEM, _lqi(), scenario)
    ideal = simulate(SYSTEM, _lqi(), _step())
    assert np.array_equal(first.state, again.state)
    assert not np.array_equal(first.state, ideal.state)
    assert np.max(np.abs(first.velocity - ideal.velocity)) < 2e-4  # m/s


# --- every path --------------------------------------------------------------------------

REALISTIC = AxisEffects(
    sensors=Sensors.of(
        x_p={"delay": 0.001, "step": 1e-5},
        v={"delay": 0.0015, "lag": 0.001, "step": 1e-4},
        p_p={"delay": 0.0015, "lag": 0.0005, "bits": 12, "low": 0.0, "high": 250e5},
        p_r={"delay": 0.0015, "lag": 0.0005, "bits": 12, "low": 0.0, "high": 250e5},
    ),
    valves=ValveEffects(dead_band=0.03, flow_asymmetry=0.05, command_delay=0.0012),
    timing=Timing(jitter=2e-5, computation_delay=2e-4),
)


def test_an_explicit_ideal_axis_is_the_default_to_the_last_bit() -> None:
    scenario = preset("thesis-horizontal")
    explicit = dataclasses.replace(scenario, axis=AxisEffects(valves=ValveEffects()))
    assert np.array_equal(simulate(SYSTEM, _lqi(), scenario).state,
                          simulate(SYSTEM, _lqi(), explicit).state)  # fmt: skip


@pytest.mark.parametrize("name", ["lqg-i", "lqi-gs"])
def test_the_step_by_step_path_runs_the_kernel_s_axis(name: str) -> None:
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=3.0, axis=REALISTIC,
                                   metrics_step=None)  # fmt: skip
    controller = build_controller(name, SYSTEM, CONDITION, scenario, anti_windup=True)
    kernel = simulate(SYSTEM, controller, scenario)
    begin = run_start(SYSTEM, controller, scenario)
    n = scenario.samples
    run_log = RunLog.empty(n, begin.start.state().size, controller.order)
    done = run_stepwise(
        controller.session(begin.limit),
        LoopInputs(
            begin.start.state(), begin.constants, False, _NO_LINEAR_PLANT,
            begin.controller_state, scenario.references(), scenario.forces(),
            scenario.noise(begin.noise_scale), scenario.sample_time, 1.0,
            substep_bound(begin.system, scenario.sample_time), run_log, np.empty(n),
            axis_run(scenario, begin, scenario.seed),
        ),
    )  # fmt: skip
    assert done == n
    np.testing.assert_allclose(run_log.states, kernel.state, rtol=0, atol=1e-9 * 1e7)
    assert np.max(np.abs(run_log.states[:, 1] - kernel.velocity)) < 1e-12


def test_an_exported_controller_in_the_loop_runs_the_same_axis() -> None:
    scenario = dataclasses.replace(preset("thesis-vertical"), duration=4.0, axis=REALISTIC,
                                   metrics_step=None)  # fmt: skip
    controller = build_controller("lqg-i", SYSTEM, CONDITION, scenario, anti_windup=True)
    own = simulate(SYSTEM, controller, scenario)
    in_the_loop = simulate(SYSTEM, compile_controller(controller), scenario)
    assert own.status[0] == in_the_loop.status[0] == "ok"
    assert np.max(np.abs(own.velocity - in_the_loop.velocity)) <= 1e-12
    assert np.array_equal(own.valve_command is None, in_the_loop.valve_command is None)


def test_the_batch_kernel_runs_each_scenario_s_axis_as_a_single_run_does() -> None:
    reference = (ReferenceSegment(value=0.03), ReferenceSegment(start=1.5, value=0.01))
    scenario = dataclasses.replace(
        preset("thesis-horizontal"), duration=3.0, metrics_step=1.5, velocity_reference=reference
    )
    axes = [
        AxisEffects(),
        REALISTIC,
        AxisEffects(sensors=_every_sensor(delay=0.0033)),
        AxisEffects(valves=ValveEffects(dead_band=0.05), timing=Timing(jitter=5e-5)),
    ]
    controller = _lqi()
    assert isinstance(controller, Realisation)
    seeds = [3, 4, 5, 6]
    batch = simulate_batch([SYSTEM] * 4, controller, scenario, seeds=seeds, axes=axes)
    start, end = batch.window_samples
    for i, effects in enumerate(axes):
        single = simulate(SYSTEM, controller, dataclasses.replace(scenario, axis=effects),
                          seed=seeds[i])  # fmt: skip
        assert np.array_equal(batch.window[i], single.velocity[start:end]), effects
    ideal = simulate_batch([SYSTEM], controller, scenario, seeds=seeds[:1])
    assert np.array_equal(ideal.sums[0], batch.sums[0])  # an ideal run in an axis batch


def test_the_linear_plant_and_the_reference_solver_refuse_axis_effects() -> None:
    scenario = _with(_step(), valves=ValveEffects(dead_band=0.01))
    with pytest.raises(ParameterError, match="nonlinear plant"):
        simulate(SYSTEM, _lqi(), scenario, plant="linear")
    with pytest.raises(ParameterError, match="reference solver"):
        simulate_reference(SYSTEM, _lqi(), scenario)


# --- the delay margin, checked by simulation ---------------------------------------------


def _oscillation(controller: object, delay: float) -> float:
    """How much the valve commands still move [-] 3.5-4 s into a run with a step at 0.2 s.

    Their largest standard deviation over the last 0.5 s: a stable loop has settled; an
    unstable one oscillates, growing until it meets the plant's nonlinearities (the valve
    limits).
    """
    scenario = _with(_step(duration=4.0), sensors=_every_sensor(delay=delay))
    result = simulate(SYSTEM, controller, scenario)  # type: ignore[arg-type]
    commands = np.nan_to_num(result.command[-500:], nan=1.0)
    return float(np.max(np.std(commands, axis=0)))


@pytest.mark.parametrize("name", LINEAR)
def test_each_controller_is_stable_within_its_delay_margin_and_unstable_beyond(name: str) -> None:
    controller = catalogue.build(name, SYSTEM, CONDITION)
    margin = delay_margin(controller)
    assert 5e-4 < margin < 0.05
    assert _oscillation(controller, 0.8 * margin) < 1e-4  # settled, or all but
    assert _oscillation(controller, 1.2 * margin) > 1e-2  # oscillating


def test_a_study_draws_axis_effects_and_runs_them_in_both_engines() -> None:
    """The batch kernel (lqi) and the step-by-step loop (mpc) run each draw's effects."""
    from smismo.study.robustness import StudyDefinition, evaluate_runs
    from smismo.study.uncertainty import Distribution, UncertainParameters

    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=2.0, metrics_step=None)
    definition = StudyDefinition(
        kind="montecarlo", controllers=("lqi", "mpc"), samples=2, seed=5, scenario=scenario,
        uncertainty=UncertainParameters(
            sensor_delay=Distribution.uniform(0.0, 0.005),
            dead_band=Distribution.uniform(0.0, 0.05),
        ),
    )  # fmt: skip
    columns = definition.columns()
    rows = evaluate_runs(definition, range(definition.size))
    for row in rows:
        record = dict(zip(columns, row, strict=True))
        spec = definition.run(int(record["run"]))
        effects = AxisEffects(
            sensors=_every_sensor(delay=spec.values["sensor_delay"]),
            valves=ValveEffects(dead_band=spec.values["dead_band"]),
        )
        controller = build_controller(spec.controller, SYSTEM, CONDITION, scenario)
        single = simulate(SYSTEM, controller, dataclasses.replace(scenario, axis=effects),
                          seed=list(spec.noise_seed))  # fmt: skip
        rmse = math.sqrt(np.mean((single.velocity - single.velocity_reference) ** 2))
        assert float(record["velocity_rmse [m/s]"]) == pytest.approx(rmse, rel=1e-12)


def test_a_study_whose_axis_draws_do_not_fit_its_scenario_is_refused() -> None:
    from smismo.study.robustness import StudyDefinition
    from smismo.study.uncertainty import Distribution, UncertainParameters

    realistic = dataclasses.replace(preset("thesis-horizontal"), axis=REALISTIC)
    for space, message in (
        (UncertainParameters(jitter=Distribution.uniform(0.0, 1e-3)), "jitter = 0.001"),
        (UncertainParameters(pressure_step=Distribution.uniform(0.0, 1e3)), "or the bits"),
    ):
        with pytest.raises(ParameterError, match=message):
            StudyDefinition(kind="montecarlo", controllers=("lqi",), samples=2, seed=1,
                            uncertainty=space, scenario=realistic)  # fmt: skip


def test_the_command_line_flags_set_the_effects(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from smismo.cli import main

    flags = ["--sensor-delay", "2ms", "--sensor", "p_p.lag=1ms", "--dead-band", "3%",
             "--command-delay", "0.5ms", "--jitter", "20e-6"]  # fmt: skip
    argv = ["simulate", "--controller", "lqi", "--duration", "2", "--json", "--quiet", *flags]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)[0]
    effects = AxisEffects(
        sensors=Sensors.of(
            x_p={"delay": 2e-3}, v={"delay": 2e-3}, p_p={"delay": 2e-3, "lag": 1e-3},
            p_r={"delay": 2e-3},
        ),
        valves=ValveEffects(dead_band=0.03, command_delay=5e-4),
        timing=Timing(jitter=2e-5),
    )  # fmt: skip
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=2.0, metrics_step=None,
                                   axis=effects)  # fmt: skip
    result = simulate(SYSTEM, _lqi(), scenario)
    rmse = math.sqrt(np.mean((result.velocity - result.velocity_reference) ** 2))
    assert printed["velocity_rmse"] == pytest.approx(rmse, rel=1e-12)
