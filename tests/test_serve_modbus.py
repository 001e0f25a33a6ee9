"""The served axis over Modbus TCP, with real pymodbus clients on loopback."""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections.abc import Callable, Coroutine
from typing import Any, Literal, final

import numpy as np
import pytest

pytest.importorskip("pymodbus")
from pymodbus.client import AsyncModbusTcpClient

from ports import free_port
from smismo.control.catalogue import build
from smismo.control.controller import COMMAND_LIMIT, Controller, ControllerSession, Sample
from smismo.export import describe
from smismo.export.in_the_loop import CompiledController, compile_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.serve import ServedRun
from smismo.serve.modbus import COMMAND_SCALE, SCALES, ModbusAxis, input_map
from smismo.simulation import SimulationResult, simulate
from smismo.simulation.setup import run_start

SYSTEM, CONDITION = SystemParameters(), OperatingCondition()
SCENARIO = dataclasses.replace(preset("thesis-horizontal"), duration=1.0, metrics_step=None)
FLOAT32 = AsyncModbusTcpClient.DATATYPE.FLOAT32
_MEASURED = ("x_p", "v", "p_p", "p_r")


def _float32(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float32).astype(np.float64)


def _counts(values: np.ndarray, scales: np.ndarray) -> np.ndarray:
    counts: np.ndarray = np.clip(np.rint(np.asarray(values) / scales), -32768, 32767)
    return counts


@final
@dataclasses.dataclass(frozen=True, slots=True)
class _Quantised(Controller):
    """The exported C with its inputs and outputs as a register map passes them."""

    inner: CompiledController | None = None
    encoding: str = "float32"

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        assert self.inner is not None
        return _QuantisedSession(self, self.inner.session(limit))

    def bumpless_state(self, *args: Any, **kwargs: Any) -> np.ndarray:
        assert self.inner is not None
        return self.inner.bumpless_state(*args, **kwargs)

    def passed(self, measured: np.ndarray) -> np.ndarray:
        """``[x_p, v, p_p, p_r]`` as the client reads them."""
        if self.encoding == "float32":
            return _float32(measured)
        scales = np.array([SCALES[name] for name in _MEASURED])
        passed: np.ndarray = _counts(measured, scales) * scales
        return passed

    def written(self, command: np.ndarray) -> np.ndarray:
        """The command as the server applies it."""
        if self.encoding == "float32":
            return _float32(command)
        written: np.ndarray = _counts(command, np.array(COMMAND_SCALE)) * COMMAND_SCALE
        return written


class _QuantisedSession(ControllerSession):
    def __init__(self, controller: _Quantised, inner: ControllerSession) -> None:
        super().__init__(controller, inner.limit)
        self.quantised, self.inner = controller, inner

    def step(self, z: np.ndarray, measurement: np.ndarray, reference: np.ndarray, *,
             position: float = 0.0) -> Sample:  # fmt: skip
        passed = self.quantised.passed(np.array([position, *measurement]))
        sample = self.inner.step(z, passed[1:], reference, position=float(passed[0]))
        command = self.quantised.written(sample.command)
        return Sample(command, sample.raw, sample.state, sample.input)

    def command(self, z: np.ndarray, w: np.ndarray, c: np.ndarray, d: np.ndarray) -> Any:
        raise NotImplementedError


def _quantised(compiled: CompiledController, encoding: str) -> _Quantised:
    fields = {f.name: getattr(compiled, f.name) for f in dataclasses.fields(Controller)}
    return _Quantised(**fields, inner=compiled, encoding=encoding)


def _serve(
    run: ServedRun, body: Callable[[int], Coroutine[Any, Any, None]], **options: Any
) -> None:
    port = free_port()

    async def main() -> None:
        front = ModbusAxis(run.exchange, "127.0.0.1", port, **options)
        run.start()
        await front.start()
        try:
            await asyncio.wait_for(body(port), 120.0)
        finally:
            run.stop()
            await front.stop()

    asyncio.run(main())


async def _client(port: int) -> AsyncModbusTcpClient:
    client = AsyncModbusTcpClient("127.0.0.1", port=port, timeout=10, retries=0)
    assert await client.connect()
    return client


WordOrder = Literal["big", "little"]


def _plc_run(encoding: str, word_order: WordOrder) -> tuple[SimulationResult, CompiledController]:
    """A client running the exported C through the register map, a write and a read a cycle."""
    compiled = compile_controller(describe(build("lqi", SYSTEM, CONDITION)))
    run = ServedRun(SYSTEM, SCENARIO, CONDITION, stepped=True, watchdog=0.0)
    begin = run_start(SYSTEM, compiled, SCENARIO)
    registers = input_map(encoding)

    async def plc(port: int) -> None:
        client = await _client(port)
        z, session = begin.controller_state.copy(), compiled.session(begin.limit)
        references = SCENARIO.references()
        for k in range(SCENARIO.samples):
            read = await client.read_input_registers(0, count=registers.size, device_id=1)
            assert not read.isError()
            if encoding == "float32":
                measured = client.convert_from_registers(read.registers[:8], FLOAT32,
                                                         word_order=word_order)  # fmt: skip
            else:
                counts = [w - 0x10000 if w & 0x8000 else w for w in read.registers[:4]]
                measured = [c * SCALES[n] for c, n in zip(counts, _MEASURED, strict=True)]
            assert isinstance(measured, list)
            sample = session.step(z, np.array(measured[1:]), references[k],
                                  position=float(measured[0]))  # fmt: skip
            z = sample.state
            u = [float(c) for c in sample.command]
            if encoding == "float32":
                words = client.convert_to_registers(u, FLOAT32, word_order=word_order)
            else:
                words = [round(c / COMMAND_SCALE) & 0xFFFF for c in u]
                words += [0, 0]
            written = await client.write_registers(0, [*words, 1], device_id=1)  # and step
            assert not written.isError(), written
        client.close()

    _serve(run, plc, encoding=encoding, word_order=word_order)
    return run.result(), compiled


@pytest.mark.parametrize(("encoding", "word_order"),
                         [("float32", "big"), ("float32", "little"), ("int16", "big")])  # fmt: skip
def test_a_plc_through_the_registers_matches_the_run_with_their_quantisation(
    encoding: str, word_order: Literal["big", "little"]
) -> None:
    served, compiled = _plc_run(encoding, word_order)
    quantised = simulate(SYSTEM, _quantised(compiled, encoding), SCENARIO)
    assert served.completed == quantised.completed == SCENARIO.samples
    assert np.abs(served.state - quantised.state).max() <= 1e-12
    assert np.abs(served.command - quantised.command).max() <= 1e-12
    exact = simulate(SYSTEM, compiled, SCENARIO)  # the registers' rounding is all it adds
    velocity = np.abs(served.velocity - exact.velocity).max()
    assert velocity < (1e-6 if encoding == "float32" else 1e-3)


def test_bad_writes_and_a_second_writer_get_exceptions_and_change_nothing() -> None:
    run = ServedRun(SYSTEM, SCENARIO, CONDITION, stepped=True, watchdog=0.0)
    codes: dict[str, int] = {}

    async def clients(port: int) -> None:
        owner, intruder = await _client(port), await _client(port)

        def words(*values: float) -> list[int]:
            return list(owner.convert_to_registers(list(values), FLOAT32))

        assert not (await owner.write_registers(0, words(0.25, -0.5), device_id=1)).isError()
        for label, request in (
            ("nan", owner.write_registers(0, words(math.nan, 0.0), device_id=1)),
            ("above", owner.write_registers(0, words(0.1, 1.5), device_id=1)),
            ("half", owner.write_register(1, 7, device_id=1)),
            ("reset 2", owner.write_register(5, 2, device_id=1)),
            ("block, reset 2", owner.write_registers(0, [*words(0.5, 0.5), 1, 2], device_id=1)),
            ("coils", owner.read_coils(0, count=1, device_id=1)),
            ("second writer", intruder.write_registers(0, words(0.0, 0.0), device_id=1)),
            ("second stepper", intruder.write_register(4, 1, device_id=1)),
        ):
            response = await request
            assert response.isError(), label
            codes[label] = response.exception_code
        held = await owner.read_holding_registers(0, count=4, device_id=1)
        assert owner.convert_from_registers(held.registers, FLOAT32) == [0.25, -0.5]
        assert run.exchange.command.tolist() == [0.25, -0.5]
        assert run.exchange.sample == 0  # the refused block stepped nothing either
        # the whole block, as a PLC writes it every cycle: no step and no reset are 0
        block = await owner.write_registers(0, [*words(0.125, -0.25), 0, 0], device_id=1)
        assert not block.isError()
        assert run.exchange.command.tolist() == [0.125, -0.25]
        assert not (await intruder.read_input_registers(0, count=8, device_id=1)).isError()
        owner.close()
        await asyncio.sleep(0.2)  # the owner's connection ends: the axis is free
        assert not (await intruder.write_register(4, 2, device_id=1)).isError()
        intruder.close()

    _serve(run, clients)
    assert codes == {"nan": 3, "above": 3, "half": 2, "reset 2": 3, "block, reset 2": 3,
                     "coils": 2, "second writer": 6, "second stepper": 6}  # fmt: skip
    assert run.result().completed == 2
