"""The served axis over OPC UA, with real asyncua clients on loopback."""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from collections.abc import AsyncIterator, Callable, Coroutine
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("asyncua")
from asyncua import ua
from asyncua.client.client import Client
from asyncua.common.node import Node
from asyncua.ua.uaerrors import UaStatusCodeError

from ports import free_port
from smismo.control.catalogue import build
from smismo.export import describe
from smismo.export.in_the_loop import compile_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, preset
from smismo.serve import ServedRun
from smismo.serve.opcua import NAMESPACE, VARIABLES, OpcUaAxis
from smismo.simulation import simulate
from smismo.simulation.setup import run_start

SYSTEM, CONDITION = SystemParameters(), OperatingCondition()
DOUBLE, UINT32 = ua.VariantType.Double, ua.VariantType.UInt32


def _scenario(seconds: float) -> Scenario:
    return dataclasses.replace(preset("thesis-horizontal"), duration=seconds, metrics_step=None)


@dataclasses.dataclass
class _Axis:
    client: Client
    nodes: dict[str, Node]
    index: int

    async def cycle(self, x_vp: float, x_vr: float, samples: int = 1) -> list[Any]:
        return list(
            await self.nodes["Axis"].call_method(
                self.nodes["Cycle"].nodeid, ua.Variant(samples, UINT32), ua.Variant(x_vp, DOUBLE),
                ua.Variant(x_vr, DOUBLE),
            )
        )  # fmt: skip


@asynccontextmanager
async def _connected(url: str) -> AsyncIterator[_Axis]:
    async with Client(url) as client:
        index = await client.get_namespace_index(NAMESPACE)
        axis = await client.nodes.objects.get_child(f"{index}:Axis")
        nodes = {"Axis": axis}
        for name in (*VARIABLES, "Step", "Cycle"):
            nodes[name] = await axis.get_child(f"{index}:{name}")
        yield _Axis(client, nodes, index)


def _serve(
    run: ServedRun, body: Callable[[str], Coroutine[Any, Any, None]], timeout: float = 120.0
) -> None:
    """Serve ``run`` on a fresh loopback port while ``body(url)`` runs its clients."""
    url = f"opc.tcp://127.0.0.1:{free_port()}/smismo"

    async def main() -> None:
        front = OpcUaAxis(run.exchange, url, clock=False)
        run.start()
        await front.start()
        try:
            await asyncio.wait_for(body(url), timeout)
        finally:
            run.stop()
            await front.stop()

    asyncio.run(main())


def test_a_client_running_the_exported_c_reproduces_the_in_process_run() -> None:
    """And every variable has its engineering units."""
    scenario = _scenario(1.0)
    compiled = compile_controller(describe(build("lqi", SYSTEM, CONDITION)))
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=True, watchdog=0.0)
    begin = run_start(SYSTEM, compiled, scenario)
    units: dict[str, str] = {}

    async def plc(url: str) -> None:
        async with _connected(url) as axis:
            for name in VARIABLES:
                unit = await (await axis.nodes[name].get_child("0:EngineeringUnits")).read_value()
                units[name] = unit.DisplayName.Text
            z, session = begin.controller_state.copy(), compiled.session(begin.limit)
            references = scenario.references()
            measured = [axis.nodes[n] for n in ("x_p", "v", "p_p", "p_r")]
            values = await axis.client.read_values(measured)
            for k in range(scenario.samples):
                sample = session.step(z, np.array(values[1:]), references[k], position=values[0])
                z = sample.state
                u = [float(c) for c in sample.command]
                if k % 2:  # a PLC cycle in one call
                    values = (await axis.cycle(u[0], u[1]))[1:5]
                    continue
                commands = [axis.nodes["x_vp"], axis.nodes["x_vr"]]
                await axis.client.write_values(commands, [ua.Variant(c, DOUBLE) for c in u])
                step = ua.Variant(1, UINT32)
                now = await axis.nodes["Axis"].call_method(axis.nodes["Step"].nodeid, step)
                assert now == pytest.approx((k + 1) * scenario.sample_time, abs=1e-12)
                values = await axis.client.read_values(measured)

    _serve(run, plc)
    served, reference = run.result(), simulate(SYSTEM, compiled, scenario)
    assert served.completed == reference.completed == scenario.samples
    difference = max(np.abs(served.state - reference.state).max(),
                     np.abs(served.command - reference.command).max())  # fmt: skip
    assert difference <= 1e-12  # (it is 0: the same doubles)
    assert units == {name: symbol for name, (_, _, symbol, _) in VARIABLES.items()}
    assert units["p_p"] == "Pa" and units["v"] == "m/s" and units["time"] == "s"


def _status(error: pytest.ExceptionInfo[UaStatusCodeError]) -> str:
    return ua.StatusCode(error.value.code).name


def test_bad_writes_and_a_second_writer_are_refused_and_never_applied() -> None:
    run = ServedRun(SYSTEM, _scenario(0.5), CONDITION, stepped=True, watchdog=0.0)
    statuses: dict[str, str] = {}

    async def clients(url: str) -> None:
        async with _connected(url) as owner, _connected(url) as intruder:
            x_vp = owner.nodes["x_vp"]
            await x_vp.write_value(ua.Variant(0.25, DOUBLE))
            for label, value in (("nan", ua.Variant(math.nan, DOUBLE)),
                                 ("above", ua.Variant(1.5, DOUBLE)),
                                 ("float", ua.Variant(0.5, ua.VariantType.Float)),
                                 ("int", ua.Variant(1, ua.VariantType.Int32))):  # fmt: skip
                with pytest.raises(UaStatusCodeError) as refused:
                    await x_vp.write_value(value)
                statuses[label] = _status(refused)
            with pytest.raises(UaStatusCodeError) as refused:
                await owner.nodes["x_p"].write_value(ua.Variant(0.1, DOUBLE))
            statuses["read-only"] = _status(refused)
            no_samples = ua.Variant(0, UINT32)
            with pytest.raises(UaStatusCodeError) as refused:
                await owner.nodes["Axis"].call_method(owner.nodes["Step"].nodeid, no_samples)
            statuses["no samples"] = _status(refused)
            with pytest.raises(UaStatusCodeError) as refused:
                await intruder.nodes["x_vp"].write_value(ua.Variant(0.5, DOUBLE))
            statuses["second writer"] = _status(refused)
            with pytest.raises(UaStatusCodeError) as refused:
                await intruder.cycle(0.5, 0.5)
            statuses["second stepper"] = _status(refused)
            both = [owner.nodes["x_vp"], owner.nodes["x_vr"]]
            written = await owner.client.write_values(
                both, [ua.Variant(0.3, DOUBLE), ua.Variant(2.0, DOUBLE)],
                raise_on_partial_error=False,
            )  # fmt: skip
            statuses["one of two"] = ", ".join(status.name for status in written)
            with pytest.raises(UaStatusCodeError) as refused:
                await owner.cycle(0.75, 0.75, 0)
            statuses["cycle of none"] = _status(refused)
            assert await x_vp.read_value() == 0.25
            assert run.exchange.command.tolist() == [0.25, 0.0]  # none of those applied
            await owner.cycle(0.25, 0.5, 3)
            assert await owner.nodes["x_vr"].read_value() == 0.5  # the applied commands
        async with _connected(url) as successor:  # the owner has gone: the axis is free
            await successor.cycle(0.0, 0.0)

    _serve(run, clients)
    assert statuses == {
        "nan": "BadOutOfRange", "above": "BadOutOfRange", "float": "BadTypeMismatch",
        "int": "BadTypeMismatch", "read-only": "BadNotWritable",
        "no samples": "BadInvalidArgument", "second writer": "BadUserAccessDenied",
        "second stepper": "BadUserAccessDenied",
        "one of two": "BadOutOfRange, BadOutOfRange",  # a request's commands: all or none
        "cycle of none": "BadInvalidArgument",
    }  # fmt: skip
    assert run.result().completed == 4
    assert run.exchange.refusals == {"range": 5, "type": 2, "read-only": 1, "owner": 2}


_PLC = """
import asyncio, sys, time
from asyncua import Client, ua
async def main():
    async with Client(sys.argv[1]) as client:
        index = await client.get_namespace_index("urn:smismo:axis")
        axis = await client.nodes.objects.get_child(f"{index}:Axis")
        x_vp = await axis.get_child(f"{index}:x_vp")
        print("connected", flush=True)
        while True:
            await x_vp.write_value(ua.Variant(0.1, ua.VariantType.Double))
            await asyncio.sleep(0.01)
asyncio.run(main())
"""


def test_a_killed_client_gets_the_safe_output_within_the_watchdog(tmp_path: Path) -> None:
    scenario = _scenario(3.0)
    run = ServedRun(SYSTEM, scenario, CONDITION, stepped=False, watchdog=0.1)
    script = tmp_path / "plc.py"
    script.write_text(_PLC)
    killed: list[float] = []

    async def plc(url: str) -> None:
        process = await asyncio.create_subprocess_exec(
            sys.executable, str(script), url, stdout=asyncio.subprocess.PIPE
        )
        assert process.stdout is not None
        assert (await asyncio.wait_for(process.stdout.readline(), 30.0)).strip() == b"connected"
        await asyncio.sleep(0.5)
        process.kill()
        killed.append(run.exchange.time)
        await process.wait()
        await asyncio.sleep(0.4)

    _serve(run, plc)
    result = run.result()
    # the last write came at most a client cycle (10 ms) before the kill
    closed = np.flatnonzero((result.time > killed[0] - 0.01) & (result.command[:, 0] == 0.0))
    assert closed.size
    assert run.exchange.fault
    late = result.time[closed[0]] - killed[0]
    assert 0.1 - 0.03 <= late <= 0.1 + 5 * scenario.sample_time  # the watchdog's time
    assert np.all(result.command[closed[0] :, 0] == 0.0)  # latched: closed to the end


def test_smismo_serve_stops_on_sigint_and_writes_the_served_run(tmp_path: Path) -> None:
    port = free_port()
    url = f"opc.tcp://127.0.0.1:{port}"
    out = tmp_path / "served"
    environment = {**os.environ, "PYTHONUNBUFFERED": "1"}
    server = subprocess.Popen(
        [sys.executable, "-m", "smismo", "serve", "--stepped", "--opcua", url, "--modbus",
         f"127.0.0.1:{free_port()}", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment,
    )  # fmt: skip
    try:
        assert server.stdout is not None
        line = server.stdout.readline()
        assert line.startswith("serving the axis stepped at"), line

        async def plc() -> None:
            async with _connected(url) as axis:
                for _ in range(25):
                    await axis.cycle(0.1, 0.2)

        asyncio.run(plc())
        server.send_signal(signal.SIGINT)
        output, errors = server.communicate(timeout=30)
    finally:
        if server.poll() is None:
            server.kill()
    assert server.returncode == 0, errors
    assert "served 25 samples (0.025 s), 0 requests refused" in output
    lines = (out / "timeseries_served.csv").read_text().splitlines()
    assert len(lines) == 26 and lines[0].startswith("time [s],position [m]")
    assert not list(tmp_path.glob("*.tmp*"))


def test_a_non_loopback_endpoint_without_security_is_refused(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from smismo.cli import main

    assert main(["serve", "--stepped", "--opcua", "opc.tcp://192.0.2.1:4840"]) == 2
    assert "loopback only" in capsys.readouterr().err
    started = time.perf_counter()
    assert main(["serve", "--stepped", "--opcua", "http://127.0.0.1:4840"]) == 2
    assert time.perf_counter() - started < 5.0


def test_serving_many_cycles_leaves_the_memory_flat() -> None:
    """A bounded soak (the hour-long one is a benchmark): Python's memory after a warm-up
    and after 600 more PLC cycles."""
    run = ServedRun(SYSTEM, _scenario(3.0), CONDITION, stepped=True, watchdog=0.0)
    used: list[int] = []

    async def plc(url: str) -> None:
        async with _connected(url) as axis:
            for k in range(800):
                if k == 200:
                    gc.collect()
                    tracemalloc.start()
                await axis.cycle(0.1, 0.2)
            gc.collect()
            used.append(tracemalloc.get_traced_memory()[0])
            tracemalloc.stop()

    _serve(run, plc)
    assert run.result().completed == 800
    assert used[0] < 128 * 1024, used  # bytes still held of what the 600 cycles allocated
