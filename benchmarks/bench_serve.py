"""The served axis: stepped rates, and real-time latency and jitter.

Run by hand: ``python benchmarks/bench_serve.py [--part stepped|realtime|soak]
[--cycles N] [--soak S]`` (the soak is recorded as ``bench_soak``). Every server is
``smismo serve`` in a process of its own, on loopback; the clients run here.

- **stepped:** steps of 1 ms per second, over 3 s each: in-process (the peer: the
  exchange without a network), OPC UA ``Step`` alone, OPC UA ``Cycle`` (commands, step
  and measurements in one call), OPC UA write + ``Step`` + read, and Modbus (one write of
  commands and step, one read); each also as a ratio to the peer.
- **realtime:** the plant at its 1 ms step; a client cycling at 10 ms and at 2 ms
  (``--cycles`` each, 10 000 by default) reads the measurements and writes the commands.
  Reported: the served plant's sample lateness (how late each 1 ms sample is published,
  from the server's ``served.json``: p50, p99, max, and overruns, samples later than a
  whole sample), and the client's cycle: its round trip and how late each cycle starts.
  The peer: a Python loop in a process of its own that only sleeps to 1 ms deadlines
  (20 s), how late this machine wakes a sleeping thread.
- **soak:** real time for ``--soak`` seconds (3 600 by default) with a client at 10 ms;
  the server's resident memory every 10 s, and its growth from the end of the first
  minute (the warm-up) to the end.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from asyncua import ua
from asyncua.client.client import Client
from pymodbus.client import AsyncModbusTcpClient

from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.serve import ServedRun

DOUBLE, UINT32 = ua.VariantType.Double, ua.VariantType.UInt32
OPCUA, MODBUS = 48990, 50990


def _server(mode: str, duration: float, out: Path | None) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "smismo", "serve", f"--{mode}", "--duration",
               f"{duration:g}", "--opcua", f"opc.tcp://127.0.0.1:{OPCUA}", "--modbus",
               f"127.0.0.1:{MODBUS}"]  # fmt: skip
    if out is not None:
        command += ["--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    assert process.stdout is not None
    line = process.stdout.readline()
    if not line.startswith("serving"):
        process.kill()
        raise SystemExit(f"smismo serve did not start: {line!r}")
    return process


def _stop(process: subprocess.Popen[str]) -> None:
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=60)


async def _opcua_axis(client: Client) -> dict[str, Any]:
    index = await client.get_namespace_index("urn:smismo:axis")
    axis = await client.nodes.objects.get_child(f"{index}:Axis")
    names = ("x_p", "v", "p_p", "p_r", "x_vp", "x_vr", "Step", "Cycle")
    return {"Axis": axis, **{n: await axis.get_child(f"{index}:{n}") for n in names}}


async def _rate(call: Any, seconds: float) -> float:
    """Steps per second of ``await call()`` (one step each) over ``seconds``."""
    count, began = 0, time.perf_counter()
    while time.perf_counter() - began < seconds:
        await call()
        count += 1
    return count / (time.perf_counter() - began)


async def _network_rates(seconds: float) -> dict[str, float]:
    """The steps per second of each way through the network (module notes)."""
    rates: dict[str, float] = {}
    client = Client(f"opc.tcp://127.0.0.1:{OPCUA}", timeout=10)
    await client.connect()
    nodes = await _opcua_axis(client)
    axis, one, zero = nodes["Axis"], ua.Variant(1, UINT32), ua.Variant(0.0, DOUBLE)
    measured = [nodes[n] for n in ("x_p", "v", "p_p", "p_r")]
    commands = [nodes["x_vp"], nodes["x_vr"]]

    async def step() -> None:
        await axis.call_method(nodes["Step"].nodeid, one)

    async def cycle() -> None:
        await axis.call_method(nodes["Cycle"].nodeid, one, zero, zero)

    ten = ua.Variant(10, UINT32)

    async def plc_cycle() -> None:
        await axis.call_method(nodes["Cycle"].nodeid, ten, zero, zero)

    async def three() -> None:
        await client.write_values(commands, [zero, zero])
        await axis.call_method(nodes["Step"].nodeid, one)
        await client.read_values(measured)

    rates["OPC UA, Step alone"] = await _rate(step, seconds)
    rates["OPC UA, Cycle (one call a cycle)"] = await _rate(cycle, seconds)
    rates["OPC UA, write + Step + read"] = await _rate(three, seconds)
    rates["OPC UA, Cycle of 10 samples (10 ms PLC)"] = 10.0 * await _rate(plc_cycle, seconds)
    await client.disconnect()
    modbus = AsyncModbusTcpClient("127.0.0.1", port=MODBUS, timeout=10, retries=0)
    await modbus.connect()

    async def registers() -> None:
        await modbus.write_registers(0, [0, 0, 0, 0, 1], device_id=1)
        await modbus.read_input_registers(0, count=14, device_id=1)

    rates["Modbus, write (commands, step) + read"] = await _rate(registers, seconds)
    modbus.close()
    return rates


def stepped(seconds: float) -> None:
    """The stepped rates (module notes)."""
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=600.0)
    run = ServedRun(SystemParameters(), scenario, OperatingCondition(), stepped=True,
                    watchdog=0.0)  # fmt: skip
    run.start()
    began, count = time.perf_counter(), 0
    while time.perf_counter() - began < seconds:
        run.exchange.write_command("peer", {"x_vp": 0.0, "x_vr": 0.0})
        run.exchange.step("peer", 1, 10.0)
        count += 1
    peer = count / (time.perf_counter() - began)
    run.stop()
    server = _server("stepped", 3600.0, None)
    try:
        rates = asyncio.run(_network_rates(seconds))
    finally:
        _stop(server)
    print(f"Stepped: steps of 1 ms per second, {seconds:g} s each, load "
          f"{os.getloadavg()[0]:.2f} (2 cores)")  # fmt: skip
    print(f"{'way':40s} {'steps/s':>9s} {'/ peer':>7s}")
    print(f"{'in-process exchange (the peer)':40s} {peer:9.0f} {1.0:7.2f}")
    for name, rate in rates.items():
        print(f"{name:40s} {rate:9.0f} {rate / peer:7.3f}")


def _percentiles(values: np.ndarray) -> str:
    p50, p99 = np.percentile(values, [50, 99])
    return f"{1e3 * p50:8.3f} {1e3 * p99:8.3f} {1e3 * values.max():8.3f}"


_FLOOR = """
import sys, time
import numpy as np
n, period = int(sys.argv[1]), 1e-3
late = np.empty(n)
began = time.perf_counter()
for k in range(n):
    due = began + k * period
    while (left := due - time.perf_counter()) > 0:
        time.sleep(min(left, 0.05))
    late[k] = time.perf_counter() - due
print(*np.percentile(late, [50, 99]), late.max(), int(np.count_nonzero(late > period)))
"""


def _floor(samples: int) -> tuple[float, float, float, int]:
    """A Python loop that only sleeps to 1 ms deadlines, in a process of its own: how late
    this machine wakes a thread, with no plant and no network (the peer)."""
    done = subprocess.run([sys.executable, "-c", _FLOOR, str(samples)], capture_output=True,
                          text=True, check=True)  # fmt: skip
    p50, p99, top, overruns = done.stdout.split()
    return float(p50), float(p99), float(top), int(overruns)


def realtime(cycles: int, periods: tuple[float, ...] = (0.010, 0.002)) -> None:
    """The real-time latency and jitter table (module notes)."""
    floor = _floor(20_000)
    rows = []
    for period in periods:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "served"
            server = _server("realtime", cycles * period + 30.0, out)
            try:
                trips, starts = asyncio.run(_client_cycles(cycles, period))
            finally:
                _stop(server)
            summary = json.loads((out / "served.json").read_text())
            late = summary["lateness_s"]
            rows.append((period, trips, starts, late, summary["overruns"], summary["samples"]))
    print(f"Real time: the plant at 1 ms, a client over OPC UA at its cycle, {cycles} cycles "
          f"each, load {os.getloadavg()[0]:.2f} (2 cores); times in ms")  # fmt: skip
    print(f"{'client cycle':>12s}  {'':4s}{'p50':>8s} {'p99':>8s} {'max':>8s}")
    for period, trips, starts, late, overruns, samples in rows:
        print(f"{1e3 * period:10.0f} ms  round trip        {_percentiles(trips)}")
        print(f"{'':12s}  cycle start late  {_percentiles(starts)}")
        print(f"{'':12s}  plant sample late {1e3 * late['p50']:8.3f} {1e3 * late['p99']:8.3f} "
              f"{1e3 * late['max']:8.3f}   overruns {overruns} of {samples} samples")  # fmt: skip
    p50, p99, top, overruns = floor
    print(
        f"{'(the peer)':12s}  sleep loop late   {1e3 * p50:8.3f} {1e3 * p99:8.3f} "
        f"{1e3 * top:8.3f}   overruns {overruns} of 20000 samples (no plant, no network)"
    )


async def _client_cycles(cycles: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    """A PLC's cycle over OPC UA: read the measurements, write the commands, wait."""
    client = Client(f"opc.tcp://127.0.0.1:{OPCUA}", timeout=10)
    await client.connect()
    nodes = await _opcua_axis(client)
    measured = [nodes[n] for n in ("x_p", "v", "p_p", "p_r")]
    commands = [nodes["x_vp"], nodes["x_vr"]]
    trips, starts = np.empty(cycles), np.empty(cycles)
    zero = ua.Variant(0.0, DOUBLE)
    began = time.perf_counter()
    for k in range(cycles):
        due = began + k * period
        while (left := due - time.perf_counter()) > 0:
            await asyncio.sleep(left)
        start = time.perf_counter()
        starts[k] = start - due
        await client.read_values(measured)
        await client.write_values(commands, [zero, zero])
        trips[k] = time.perf_counter() - start
    await client.disconnect()
    return trips, starts


def _rss(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0  # MiB
    return float("nan")


def soak(seconds: float) -> None:
    """Memory over a long real-time run (module notes)."""
    server = _server("realtime", seconds + 30.0, None)
    samples: list[tuple[float, float]] = []
    done = threading.Event()

    def watch() -> None:
        began = time.perf_counter()
        while not done.is_set():
            samples.append((time.perf_counter() - began, _rss(server.pid)))
            done.wait(10.0)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        asyncio.run(_client_cycles(int(seconds / 0.010), 0.010))
    finally:
        done.set()
        watcher.join()
        samples.append((samples[-1][0] + 10.0, _rss(server.pid)))
        _stop(server)
    warm = next(rss for t, rss in samples if t >= 60.0)
    end = samples[-1][1]
    print(f"Soak: real time for {seconds:g} s, a client over OPC UA at 10 ms, load "
          f"{os.getloadavg()[0]:.2f} (2 cores)")  # fmt: skip
    print(
        f"server resident memory: {samples[0][1]:.1f} MiB at start, {warm:.1f} MiB after "
        f"the first minute, {end:.1f} MiB at the end: {100 * (end - warm) / warm:+.2f} %"
    )
    print("minute  RSS [MiB]")
    for t, rss in samples[:: max(1, len(samples) // 12)]:
        print(f"{t / 60:6.1f}  {rss:9.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--part", choices=("stepped", "realtime", "soak", "both"), default="both",
        help="both: stepped and realtime (default)",
    )  # fmt: skip
    parser.add_argument("--cycles", type=int, default=10_000, help="real-time client cycles")
    parser.add_argument("--soak", type=float, default=3600.0, help="soak time [s]")
    args = parser.parse_args()
    if args.part in ("stepped", "both"):
        stepped(3.0)
    if args.part in ("realtime", "both"):
        realtime(args.cycles)
    if args.part == "soak":
        soak(args.soak)


if __name__ == "__main__":
    main()
