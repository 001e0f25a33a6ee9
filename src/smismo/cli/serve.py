"""``smismo serve``: the simulated axis as a machine on the network, for a PLC program.

The plant of the operating-point flags' configuration runs through the scenario
(:class:`smismo.serve.ServedRun`), stepped by a client or in real time, and is served over
OPC UA (:mod:`smismo.serve.opcua`) and Modbus TCP (:mod:`smismo.serve.modbus`), both by
default. Ctrl-C (SIGINT) stops it cleanly; with ``--out`` the
served run's time series is written then, as ``smismo simulate --out`` writes it, with
a summary of the serving (``served.json``). Docs: *Virtual commissioning*.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import getpass
import ipaddress
import json
import signal
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

import numpy as np

from smismo._atomic import check_folder, prepare_folder, write_text_atomic
from smismo.cli._commands import add_command_parser
from smismo.cli._parser import CommandLineError, quantity
from smismo.cli.axis_options import add_axis_arguments
from smismo.cli.operating import (
    add_operating_point_arguments,
    add_supply_argument,
    condition,
    with_supply,
)
from smismo.cli.simulate import chosen_scenario, write_series
from smismo.serve.plant import ServedRun

if TYPE_CHECKING:
    from smismo.serve.security import Security

__all__ = ["add_commands", "endpoint", "modbus_address"]

DEFAULT_OPCUA = "opc.tcp://127.0.0.1:4840"
DEFAULT_MODBUS = "127.0.0.1:5020"
DEFAULT_WATCHDOG = 0.1
"""The watchdog in real time [s]; stepped runs have none unless asked."""


def add_commands(commands: Any) -> None:
    """Register ``serve``."""
    parser = add_command_parser(commands, "serve")
    add_operating_point_arguments(parser)
    plant = parser.add_argument_group("plant")
    plant.add_argument(
        "--scenario", metavar="FILE|NAME",
        help="a scenario file or preset: its load profile, duration, noise and axis effects "
        "(default thesis-horizontal, thesis-vertical with --vertical)",
    )  # fmt: skip
    plant.add_argument("--seed", type=int, metavar="N", help="noise seed (default the scenario's)")
    plant.add_argument(
        "--duration", type=quantity("time"), metavar="T", help="shorten or extend the run [s]"
    )
    add_supply_argument(plant)
    add_axis_arguments(parser)
    serving = parser.add_argument_group("serving")
    timing = serving.add_mutually_exclusive_group()
    timing.add_argument(
        "--stepped", action="store_true",
        help="the client steps the plant (Step, Cycle): deterministic runs",
    )  # fmt: skip
    timing.add_argument(
        "--realtime", action="store_true",
        help="the plant follows the wall clock at its sample time",
    )  # fmt: skip
    serving.add_argument(
        "--opcua", metavar="URL", default=DEFAULT_OPCUA,
        help=f"the OPC UA endpoint, opc.tcp://HOST:PORT[/path] (default {DEFAULT_OPCUA})",
    )  # fmt: skip
    serving.add_argument("--no-opcua", action="store_true", help="no OPC UA server")
    serving.add_argument(
        "--modbus", metavar="HOST:PORT", default=DEFAULT_MODBUS,
        help=f"the Modbus TCP server's address (default {DEFAULT_MODBUS})",
    )  # fmt: skip
    serving.add_argument("--no-modbus", action="store_true", help="no Modbus TCP server")
    serving.add_argument(
        "--modbus-encoding", choices=("float32", "int16"), default="float32",
        help="the registers: IEEE-754 float32 in two registers, or scaled int16 (docs: "
        "Virtual commissioning; default float32)",
    )  # fmt: skip
    serving.add_argument(
        "--word-order", choices=("big", "little"), default="big",
        help="of the 32-bit values in two registers: high word first (big, default) or low",
    )  # fmt: skip
    serving.add_argument(
        "--allow-remote", action="store_true",
        help="let Modbus listen on an address other than loopback: Modbus has no security, "
        "so anyone who reaches the port can command the valves",
    )  # fmt: skip
    serving.add_argument(
        "--watchdog", type=quantity("time"), metavar="T",
        help=f"no command for T gives the safe output and latches the fault [s] (default "
        f"{DEFAULT_WATCHDOG:g} s in real time, none stepped; 0: none)",
    )  # fmt: skip
    serving.add_argument(
        "--out", metavar="DIR", help="folder for the served run's time series and summary"
    )
    secure = parser.add_argument_group(
        "OPC UA security", "Basic256Sha256, Sign and SignAndEncrypt, users with passwords"
    )
    secure.add_argument(
        "--certificates", metavar="DIR",
        help="the server's certificate, key and trusted/ client certificates (as "
        "--make-certificate writes them); with --users, security is on",
    )  # fmt: skip
    secure.add_argument(
        "--users", metavar="FILE", help="the users file (TOML [users], --hash-password entries)"
    )
    secure.add_argument(
        "--make-certificate", metavar="DIR",
        help="write a server's and a client's self-signed certificates into the new folder "
        "DIR, and stop",
    )  # fmt: skip
    secure.add_argument(
        "--hash-password", metavar="NAME",
        help="read a password from stdin and print the users file's line for user NAME",
    )  # fmt: skip
    parser.set_defaults(run=_serve, plant="nonlinear", tracking_time=None)


def endpoint(url: str) -> tuple[str, int]:
    """The host and port of an ``opc.tcp://HOST:PORT[/path]`` endpoint.

    Raises
    ------
    CommandLineError
        If it is not such a URL or its port is outside 1 to 65535.
    """
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = -1
    if parts.scheme != "opc.tcp" or not parts.hostname or port is None or not 0 < port < 65536:
        raise CommandLineError(
            f"--opcua {url!r}: allowed opc.tcp://HOST:PORT[/path] with a port in 1 to 65535"
        )
    return parts.hostname, port


def modbus_address(text: str) -> tuple[str, int]:
    """The host and port of ``HOST:PORT``.

    Raises
    ------
    CommandLineError
        If it is not such an address or its port is outside 1 to 65535.
    """
    host, colon, port = text.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CommandLineError(f"--modbus {text!r}: allowed HOST:PORT with a port in 1 to 65535")
    return host, int(port)


def _loopback(host: str) -> bool:
    """Whether ``host`` names only loopback addresses."""
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except OSError:
        return False
    return bool(addresses) and all(ipaddress.ip_address(a).is_loopback for a in addresses)


def _serve(args: argparse.Namespace) -> int:
    if args.make_certificate is not None:
        from smismo.serve.security import make_certificates

        for path in make_certificates(args.make_certificate):
            print(f"wrote {path}")
        return 0
    if args.hash_password is not None:
        return _hash_password(args.hash_password)
    if not (args.stepped or args.realtime):
        raise CommandLineError("give --stepped or --realtime: how the plant's time advances")
    if args.out is not None:
        check_folder(args.out)  # a bad --out before anything is served
    security = _security(args)
    if args.no_opcua and args.no_modbus:
        raise CommandLineError("--no-opcua and --no-modbus: nothing would serve the axis")
    if not args.no_opcua:
        host, _ = endpoint(args.opcua)
        if security is None and not _loopback(host):
            raise CommandLineError(
                f"--opcua {args.opcua}: anonymous OPC UA is served on loopback only "
                "(127.0.0.1, ::1): give a loopback host"
            )
    modbus = None if args.no_modbus else modbus_address(args.modbus)
    if modbus is not None and not args.allow_remote and not _loopback(modbus[0]):
        raise CommandLineError(
            f"--modbus {args.modbus}: Modbus has no security and binds to loopback only "
            "unless --allow-remote is given"
        )
    watchdog = args.watchdog
    if watchdog is None:
        watchdog = DEFAULT_WATCHDOG if args.realtime else 0.0
    if not 0.0 <= watchdog <= 60.0:
        raise CommandLineError(f"--watchdog {watchdog:g} s is out of range: allowed [0, 60] s")
    if args.seed is not None and args.seed < 0:
        raise CommandLineError(f"--seed {args.seed}: allowed [0, inf) integers")
    system, chosen = condition(args)
    system = with_supply(system, args.supply)
    scenario = chosen_scenario(args)
    run = ServedRun(system, scenario, chosen, stepped=args.stepped, watchdog=watchdog,
                    seed=args.seed)  # fmt: skip
    fronts = _Fronts(
        opcua=None if args.no_opcua else args.opcua, modbus=modbus,
        encoding=args.modbus_encoding, word_order=args.word_order, security=security,
    )  # fmt: skip
    asyncio.run(_served(run, fronts))
    result = run.result()
    summary = _summary(run, result.completed)
    print(
        f"served {result.completed} samples ({result.completed * scenario.sample_time:g} s), "
        f"{sum(run.exchange.refusals.values())} requests refused"
    )
    if args.out is not None:
        folder = prepare_folder(args.out)
        write_series(folder, "timeseries_served", result)
        write_text_atomic(folder / "served.json", json.dumps(summary, indent=1) + "\n")
        print(f"wrote {folder}/")
    return 0


@dataclass(frozen=True, slots=True)
class _Fronts:
    """What serves the axis: the OPC UA endpoint and the Modbus address, if any."""

    opcua: str | None
    modbus: tuple[str, int] | None
    encoding: str
    word_order: str
    security: Security | None


async def _served(run: ServedRun, fronts: _Fronts) -> None:
    """Serve ``run`` until its scenario ends or SIGINT."""
    loop = asyncio.get_running_loop()
    stopping = asyncio.Event()
    with contextlib.suppress(NotImplementedError, RuntimeError):  # not in a thread's loop
        loop.add_signal_handler(signal.SIGINT, stopping.set)
    started: list[Any] = []
    where = []
    run.start()
    try:
        if fronts.opcua is not None:
            from smismo.serve.opcua import OpcUaAxis  # asyncua: the serve extra

            secure = fronts.security
            started.append(OpcUaAxis(
                run.exchange, fronts.opcua,
                configure=None if secure is None else secure.configure,
                user_manager=None if secure is None else secure.user_manager(),
            ))  # fmt: skip
            await started[-1].start()
            where.append(fronts.opcua)
        if fronts.modbus is not None:
            from smismo.serve.modbus import ModbusAxis  # pymodbus: the serve extra

            host, port = fronts.modbus
            started.append(ModbusAxis(run.exchange, host, port, encoding=fronts.encoding,
                                      word_order=fronts.word_order))  # fmt: skip
            await started[-1].start()
            where.append(f"modbus://{host}:{port} ({fronts.encoding}, {fronts.word_order})")
        mode = "stepped" if run.exchange.stepped else "in real time"
        print(f"serving the axis {mode} at {' and '.join(where)} (Ctrl-C stops)", flush=True)
        while run.running and not stopping.is_set():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stopping.wait(), 0.1)
    finally:
        run.stop()
        for front in started:
            await front.stop()
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.remove_signal_handler(signal.SIGINT)
    print("stopped", file=sys.stderr, flush=True)


def _security(args: argparse.Namespace) -> Security | None:
    """The OPC UA security of ``--certificates`` and ``--users``, or None."""
    if (args.certificates is None) != (args.users is None):
        raise CommandLineError("--certificates and --users go together: security needs both")
    if args.certificates is None:
        return None
    from smismo.serve.security import Security, load_users

    security = Security(Path(args.certificates), load_users(args.users))
    security.check()
    return security


def _hash_password(name: str) -> int:
    from smismo.serve.security import hash_password

    if not name.isidentifier():
        raise CommandLineError(f"--hash-password {name!r}: a user name of letters, digits and _")
    password = getpass.getpass("password: ") if sys.stdin.isatty() else sys.stdin.readline()
    password = password.rstrip("\n")
    if not password:
        raise CommandLineError("--hash-password: an empty password")
    print(f'{name} = "{hash_password(password)}"')
    return 0


def _summary(run: ServedRun, samples: int) -> dict[str, Any]:
    """What the serving did: samples, refusals and, in real time, the samples' lateness."""
    exchange = run.exchange
    summary: dict[str, Any] = {
        "mode": "stepped" if exchange.stepped else "realtime",
        "samples": samples,
        "sample_time_s": exchange.sample_time,
        "watchdog_s": exchange.watchdog,
        "fault": exchange.fault,
        "refused": dict(exchange.refusals),
    }
    late = exchange.lateness[np.isfinite(exchange.lateness)]
    if late.size:
        summary["lateness_s"] = {
            "p50": float(np.percentile(late, 50)),
            "p99": float(np.percentile(late, 99)),
            "max": float(late.max()),
        }
        summary["overruns"] = int(np.count_nonzero(late > exchange.sample_time))
    return summary
