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
from smismo.scenario import Scenario, preset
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
    assert np.all(lateness >= 0.0)  # every sample published, none early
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
