"""The served plant: the simulator's loop with its commands from a client, stepped or timed."""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import numpy as np
import pytest

from smismo.control.catalogue import build
from smismo.export import describe
from smismo.export.in_the_loop import CompiledController, compile_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import AxisEffects, Scenario, Sensors, ValveEffects, preset
from smismo.serve import RefusedError, ServedRun
from smismo.serve.exchange import command_refusal
from smismo.simulation import SimulationResult, simulate
from smismo.simulation.setup import run_start

SYSTEM, CONDITION = SystemParameters(), OperatingCondition()


def _scenario(seconds: float = 3.0) -> Scenario:
    return dataclasses.replace(preset("thesis-horizontal"), duration=seconds, metrics_step=None)


def _compiled(scenario: Scenario) -> CompiledController:
    mounted = SYSTEM.with_mounting(vertical=scenario.vertical)
    return compile_controller(describe(build("lqi", mounted, CONDITION)))


def _client_run(run: ServedRun, controller: CompiledController, scenario: Scenario) -> None:
    """A client that runs the C controller sample by sample, as a PLC program would."""
    begin = run_start(SYSTEM, controller, scenario)
    z, session = begin.controller_state.copy(), controller.session(begin.limit)
    references = scenario.references()
    for k in range(scenario.samples):
        measured, now, *_ = run.exchange.snapshot()
        assert now == pytest.approx(k * scenario.sample_time, abs=1e-12)
        sample = session.step(z, measured[1:], references[k], position=float(measured[0]))
        z = sample.state
        run.exchange.write_command("plc", {"x_vp": sample.command[0], "x_vr": sample.command[1]})
        assert run.exchange.step("plc", 1, 10.0) == pytest.approx((k + 1) * scenario.sample_time)


@pytest.fixture(scope="module")
def served_and_reference() -> tuple[SimulationResult, SimulationResult]:
    scenario = _scenario()
    controller = _compiled(scenario)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=True, watchdog=0.0)
    run.start()
    _client_run(run, controller, scenario)
    assert run.wait(10.0)
    return run.result(), simulate(SYSTEM, controller, scenario)


def test_a_stepped_client_reproduces_the_software_in_the_loop_run(
    served_and_reference: tuple[SimulationResult, SimulationResult],
) -> None:
    served, reference = served_and_reference
    assert served.completed == reference.completed == reference.time.size
    assert np.array_equal(served.state, reference.state)
    assert np.array_equal(served.command, reference.command)
    assert np.array_equal(served.measurement, reference.measurement)


def test_the_commands_are_checked_before_they_are_applied() -> None:
    assert command_refusal("x_vp", 0.5) is None
    for value, kind in ((math.nan, "range"), (1.5, "range"), (-math.inf, "range"),
                        ("0.5", "type"), (True, "type"), (None, "type")):  # fmt: skip
        refusal = command_refusal("x_vp", value)
        assert refusal is not None, value
        assert refusal.kind == kind, value
    run = ServedRun(SYSTEM, _scenario(0.5), CONDITION, stepped=True, watchdog=0.0)
    run.start()
    exchange = run.exchange
    exchange.write_command("plc", {"x_vp": 0.1, "x_vr": 0.2})
    bad: list[dict[str, object]] = [{"x_vp": math.nan}, {"x_vp": 0.3, "x_vr": 2.0}, {"x_q": 0.0}]
    for values in bad:
        with pytest.raises(RefusedError):
            exchange.write_command("plc", values)
    assert exchange.command.tolist() == [0.1, 0.2]  # nothing of a refused write applied
    with pytest.raises(RefusedError, match="owned by another client") as second:
        exchange.write_command("intruder", {"x_vp": 0.0})
    assert second.value.kind == "owner"
    with pytest.raises(RefusedError, match="owned by another client"):
        exchange.step("intruder", 1, 1.0)
    exchange.release("plc")
    exchange.write_command("intruder", {"x_vp": 0.0})  # free again once the owner left
    assert exchange.refusals == {"range": 2, "type": 1, "owner": 2}
    run.stop()
    with pytest.raises(RefusedError, match="ended"):
        exchange.write_command("intruder", {"x_vp": 0.0})


def test_the_watchdog_closes_the_valves_and_latches_the_fault_until_reset() -> None:
    scenario = _scenario(1.0)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=True, watchdog=0.01)  # 10 samples
    run.start()
    exchange = run.exchange

    def state() -> tuple[bool, list[float]]:
        _, _, fault, _, command = exchange.snapshot()
        return fault, command.tolist()

    exchange.write_command("plc", {"x_vp": 0.2, "x_vr": 0.3})
    exchange.step("plc", 10, 10.0)
    assert state() == (False, [0.2, 0.3])
    exchange.step("plc", 2, 10.0)
    assert state() == (True, [0.0, 0.0])
    exchange.write_command("plc", {"x_vp": 0.2, "x_vr": 0.3})
    exchange.step("plc", 1, 10.0)
    assert state() == (True, [0.0, 0.0])  # latched
    exchange.reset_fault("plc")
    exchange.write_command("plc", {"x_vp": 0.2, "x_vr": 0.3})
    exchange.step("plc", 1, 10.0)
    assert state() == (False, [0.2, 0.3])
    run.stop()
    result = run.result()
    assert result.completed == result.time.size == 14  # cut where it was stopped
    assert np.all(result.command[:11] == [0.2, 0.3])  # 10 ms after the write at sample 0
    assert np.array_equal(result.command[11:13], np.zeros((2, 2)))
    assert result.command[13].tolist() == [0.2, 0.3]


def test_in_real_time_the_plant_follows_the_wall_clock() -> None:
    scenario = _scenario(0.3)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=False, watchdog=0.1)
    run.start()
    began = time.perf_counter()
    run.exchange.write_command("plc", {"x_vp": 0.0, "x_vr": 0.0})
    assert run.wait(10.0)
    took = time.perf_counter() - began
    assert (scenario.samples - 1) * scenario.sample_time <= took < 3.0
    lateness = run.exchange.lateness
    assert lateness.size == scenario.samples
    assert np.all(np.isfinite(lateness))  # every sample published
    with pytest.raises(RefusedError, match="stepped"):
        run.exchange.step("plc", 1, 1.0)
    assert run.result().completed == scenario.samples


def test_a_stopped_run_ends_cleanly_where_it_is() -> None:
    run = ServedRun(SYSTEM, _scenario(1.0), CONDITION, stepped=True, watchdog=0.0)
    run.start()
    stepping = threading.Thread(target=run.exchange.step, args=("plc", 5, 10.0))
    stepping.start()
    stepping.join(10.0)
    run.stop()
    assert not run.running
    assert run.result().completed == 5


def test_in_real_time_no_sample_is_readable_before_its_time() -> None:
    scenario = _scenario(0.3)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=False, watchdog=0.0)
    run.start()
    exchange = run.exchange
    exchange.write_command("plc", {"x_vp": 0.0, "x_vr": 0.0})
    ahead = []
    while run.running:  # a client that reads as fast as it can
        _, published, *_ = exchange.snapshot()
        if math.isfinite(exchange.started):  # the run has begun
            ahead.append(published - (time.perf_counter() - exchange.started))
    assert len(ahead) > 100
    assert max(ahead) <= 1e-6  # a sample's time never ahead of the wall clock's


def test_two_steps_in_flight_each_get_their_own_samples() -> None:
    run = ServedRun(SYSTEM, _scenario(1.0), CONDITION, stepped=True, watchdog=0.0)
    run.start()
    exchange = run.exchange
    exchange.write_command("plc", {"x_vp": 0.0, "x_vr": 0.0})
    times: list[float] = []
    steps = [threading.Thread(target=lambda: times.append(exchange.step("plc", 5, 10.0)))
             for _ in range(2)]  # fmt: skip
    for thread in steps:
        thread.start()
    for thread in steps:
        thread.join(10.0)
    assert exchange.sample == 10
    assert max(times) == pytest.approx(0.010)
    run.stop()


def test_a_reset_without_a_fault_does_not_feed_the_watchdog() -> None:
    run = ServedRun(SYSTEM, _scenario(1.0), CONDITION, stepped=True, watchdog=0.01)
    run.start()
    exchange = run.exchange
    exchange.write_command("plc", {"x_vp": 0.2, "x_vr": 0.3})
    for _ in range(12):
        exchange.reset_fault("plc")  # every cycle, as a PLC might write it
        exchange.step("plc", 1, 10.0)
    assert exchange.fault  # tripped 10 ms after the last command, resets or not
    run.stop()


def test_a_served_run_on_a_load_sensing_pump_runs_on_the_line() -> None:
    sensing = dataclasses.replace(SYSTEM.supply, kind="load-sensing")
    system = dataclasses.replace(SYSTEM, supply=sensing)
    run = ServedRun(system, _scenario(0.2), CONDITION, stepped=True, watchdog=0.0)
    run.start()
    run.exchange.write_command("plc", {"x_vp": 0.3, "x_vr": 0.4})
    run.exchange.step("plc", 50, 30.0)
    run.stop()
    result = run.result()
    assert result.completed == 50
    assert result.supply_energy is not None
    assert result.supply_pressure is not None
    assert result.supply_pressure[-1] < 0.9 * SYSTEM.supply.supply_pressure  # it followed


def test_a_served_run_with_the_axis_effects_is_simulate_s() -> None:
    scenario = dataclasses.replace(
        _scenario(1.0),
        axis=AxisEffects(sensors=Sensors.of(v={"delay": 0.003, "lag": 0.002}),
                         valves=ValveEffects(dead_band=0.03, command_delay=0.002)),
    )  # fmt: skip
    controller = _compiled(scenario)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=True, watchdog=0.0)
    run.start()
    _client_run(run, controller, scenario)
    assert run.wait(10.0)
    served, reference = run.result(), simulate(SYSTEM, controller, scenario)
    assert np.array_equal(served.state, reference.state)
    assert np.array_equal(served.measurement, reference.measurement)
