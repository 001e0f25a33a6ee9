"""The served axis over OPC UA (asyncua): its address space, checked writes and ``Step``.

Namespace ``urn:smismo:axis``; under Objects the object ``Axis`` (docs: *Virtual
commissioning* has the address space):

- ``x_p, v, p_p, p_r`` (Double, read-only): the measurements as the sensors give them;
- ``x_vp, x_vr`` (Double, writable): the valve commands in [-1, 1]; they read back the
  commands applied (both 0 once the watchdog has closed the valves);
- ``time`` (Double): the plant's time; ``fault`` (Boolean): the watchdog's latched safe
  output, which the owner resets by writing False; ``mode`` (String): the metering mode
  the applied commands' valve lines make;
- the methods ``Step(samples: UInt32) -> time`` (stepped mode) and
  ``Cycle(samples: UInt32, x_vp: Double, x_vr: Double) -> [time, x_p, v, p_p, p_r, fault]``,
  a PLC cycle in one call.

Every variable carries its EngineeringUnits (UNECE codes). A client's writes and calls go
through the :class:`~smismo.serve.exchange.Exchange`: a refused one gets the protocol's
status (``BadOutOfRange``, ``BadTypeMismatch``, ``BadNotWritable`` for a measurement,
``BadUserAccessDenied`` for a client that does not own the axis, ``BadInvalidState`` once
the run has ended, ``BadInvalidArgument`` for a step of no samples, ``BadNotSupported``
for a step in real time, ``BadTimeout`` for a step the plant did not take in time) and is
never applied; a request's commands (a write of both, a ``Cycle``) are applied all or
none.
asyncua checks no method argument types, so they are checked here.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from asyncua import ua
from asyncua.crypto.permission_rules import User, UserRole
from asyncua.server.internal_server import InternalServer
from asyncua.server.internal_session import InternalSession
from asyncua.server.server import Server
from asyncua.ua.attribute_ids import AttributeIds
from asyncua.ua.status_codes import StatusCodes

from smismo.serve.exchange import COMMAND_NAMES, MEASUREMENT_NAMES, Exchange, RefusedError

__all__ = ["NAMESPACE", "SESSION_TIMEOUT_MS", "VARIABLES", "OpcUaAxis"]

LOG = logging.getLogger("smismo.serve")
NAMESPACE = "urn:smismo:axis"
_UNECE = "http://www.opcfoundation.org/UA/units/un/cefact"
_DOUBLE, _BOOLEAN, _STRING = ua.VariantType.Double, ua.VariantType.Boolean, ua.VariantType.String
VARIABLES: dict[str, tuple[ua.VariantType, str, str, str]] = {
    "x_p": (_DOUBLE, "MTR", "m", "piston position"),
    "v": (_DOUBLE, "MTS", "m/s", "piston velocity"),
    "p_p": (_DOUBLE, "PAL", "Pa", "piston-side pressure, gauge"),
    "p_r": (_DOUBLE, "PAL", "Pa", "rod-side pressure, gauge"),
    "x_vp": (_DOUBLE, "C62", "1", "piston valve command, in [-1, 1]"),
    "x_vr": (_DOUBLE, "C62", "1", "rod valve command, in [-1, 1]"),
    "time": (_DOUBLE, "SEC", "s", "the plant's time"),
    "fault": (_BOOLEAN, "C62", "1", "the watchdog's safe output, latched"),
    "mode": (_STRING, "C62", "1", "the metering mode of the valves' lines"),
}
"""Each variable of ``Axis``: its type, UNECE unit code, symbol and meaning."""
_STATUS = {
    "range": StatusCodes.BadOutOfRange,
    "type": StatusCodes.BadTypeMismatch,
    "read-only": StatusCodes.BadNotWritable,
    "mode": StatusCodes.BadNotSupported,
    "address": StatusCodes.BadIndexRangeInvalid,
    "owner": StatusCodes.BadUserAccessDenied,
    "ended": StatusCodes.BadInvalidState,
}
"""The status of each kind of :class:`~smismo.serve.exchange.RefusedError`."""
SESSION_TIMEOUT_MS = 30_000
"""The longest session a client gets [ms]: an owner whose connection dropped while its
session holds subscriptions keeps the axis until then (the watchdog closes the valves)."""
_ANONYMOUS = User(role=UserRole.Anonymous)
_STEP_TIMEOUT = 60.0
"""The longest a ``Step`` waits for the plant [s]."""


def _unit_id(code: str) -> int:
    """OPC UA's UnitId of a UNECE common code: its characters packed big-endian."""
    value = 0
    for character in code:
        value = (value << 8) | ord(character)
    return value


def _node_id(name: str, index: int) -> ua.NodeId:
    """The string node id ``name`` in namespace ``index``."""
    return ua.NodeId.from_string(f"ns={index};s={name}")


def _status(code: int) -> ua.StatusCode:
    return ua.StatusCode(ua.UInt32(code))


@dataclass
class _Nodes:
    """The ``Axis`` node ids a session checks."""

    variables: dict[ua.NodeId, str]
    step: ua.NodeId
    cycle: ua.NodeId


class _Session(InternalSession):
    """A client's session: its writes and calls on ``Axis`` go through the exchange."""

    iserver: _AxisServer

    @property
    def client(self) -> str:
        return f"opcua:{self.session_id.to_string()}"

    async def write(self, params: ua.WriteParameters) -> list[ua.StatusCode]:
        """Every ``Axis`` variable through the exchange; a request's commands all or none."""
        axis = self.iserver.axis
        if not self.external or axis is None or axis.nodes is None:
            return list(await super().write(params))
        results: list[ua.StatusCode | None] = [None] * len(params.NodesToWrite)
        forward: list[int] = []
        commands: dict[str, tuple[int, ua.Variant | None]] = {}
        for i, item in enumerate(params.NodesToWrite):
            name = axis.nodes.variables.get(item.NodeId)
            if name is None or item.AttributeId != AttributeIds.Value:
                forward.append(i)
            elif name in COMMAND_NAMES:
                commands[name] = (i, item.Value.Value)  # its Variant
            else:
                results[i] = axis.check_write(self.client, name, item.Value.Value)
                if results[i] is None:
                    forward.append(i)
        if commands:
            refusal = axis.check_commands(self.client, {n: v for n, (_, v) in commands.items()})
            for i, _ in commands.values():
                if refusal is None:
                    forward.append(i)
                else:
                    results[i] = refusal
        if forward:
            items = [params.NodesToWrite[i] for i in sorted(forward)]
            written = await super().write(ua.WriteParameters(NodesToWrite=items))
            for i, status in zip(sorted(forward), written, strict=True):
                results[i] = status
        return [status or _status(StatusCodes.Good) for status in results]

    async def read(self, params: ua.ReadParameters) -> list[ua.DataValue]:
        axis = self.iserver.axis
        if axis is not None and axis.stale:
            await axis.refresh()  # the variables of the plant's last sample
        return list(await super().read(params))

    async def call(self, params: list[ua.CallMethodRequest]) -> list[ua.CallMethodResult]:
        axis = self.iserver.axis
        if axis is None or axis.nodes is None:
            return list(await super().call(params))
        results = []
        for request in params:
            if request.MethodId in (axis.nodes.step, axis.nodes.cycle):
                results.append(await axis.call(self.client, request))
            else:
                results.extend(await super().call([request]))
        return results

    async def close_session(self, delete_subs: bool = True) -> None:
        if self.iserver.axis is not None:
            self.iserver.axis.exchange.release(self.client)
        await super().close_session(delete_subs)


class _AxisServer(InternalServer):
    """asyncua's internal server with :class:`_Session` for every client."""

    axis: OpcUaAxis | None = None

    def create_session(
        self, name: str, user: User = _ANONYMOUS, external: bool = False
    ) -> InternalSession:
        return _Session(self, self.aspace, self.subscription_service, name, user=user,
                        external=external)  # fmt: skip


class OpcUaAxis:
    """The ``Axis`` object of an OPC UA server on an :class:`~smismo.serve.exchange.Exchange`.

    Parameters
    ----------
    exchange : Exchange
    url : str
        The endpoint, ``opc.tcp://HOST:PORT[/path]``.
    configure : callable, optional
        Awaited with the ``asyncua.Server`` before it starts (its security).
    user_manager : optional
        asyncua's user manager (security), or None for anonymous access.
    clock : bool
        Keep the server's ``ServerStatus.CurrentTime`` ticking (each second); without it
        the server stops at once, as tests want.
    """

    def __init__(
        self,
        exchange: Exchange,
        url: str,
        *,
        configure: Callable[[Server], Awaitable[None]] | None = None,
        user_manager: Any = None,
        clock: bool = True,
    ) -> None:
        self.exchange = exchange
        self._clock = clock
        self.url = url
        self._configure = configure
        self._internal = _AxisServer(user_manager=user_manager)
        self.server = Server(iserver=self._internal)
        self.nodes: _Nodes | None = None
        self._ids: dict[str, ua.NodeId] = {}
        self._refreshing: asyncio.Task[None] | None = None
        self.stale = False
        """Whether the variables lag the exchange (refreshed when a client reads them)."""
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self) -> None:
        """Build the address space and start serving."""
        server = self.server
        await server.init()
        server.set_endpoint(self.url)
        server.set_server_name("smismo axis")
        server.allow_remote_admin(False)  # no password-less "admin" that writes anything
        # a session outlives its connection until it times out; so would its ownership
        self._internal.max_session_timeout_ms = SESSION_TIMEOUT_MS
        if self._configure is not None:
            await self._configure(server)
        else:
            server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
        index = await server.register_namespace(NAMESPACE)
        axis = await server.nodes.objects.add_object(_node_id("Axis", index),
                                                     ua.QualifiedName("Axis", index))  # fmt: skip
        for name, (kind, code, symbol, meaning) in VARIABLES.items():
            initial: Any = {_DOUBLE: 0.0, _BOOLEAN: False, _STRING: ""}[kind]
            node = await axis.add_variable(_node_id(f"Axis.{name}", index),
                                           ua.QualifiedName(name, index), initial,
                                           varianttype=kind)  # fmt: skip
            described = ua.DataValue(ua.Variant(ua.LocalizedText(meaning, "en")))
            await node.write_attribute(AttributeIds.Description, described)
            if name in (*COMMAND_NAMES, "fault"):
                await node.set_writable()
            unit = ua.EUInformation(
                NamespaceUri=_UNECE, UnitId=_unit_id(code),
                DisplayName=ua.LocalizedText(symbol, "en"),
                Description=ua.LocalizedText(code, "en"),
            )  # fmt: skip
            await node.add_property(_node_id(f"Axis.{name}.EngineeringUnits", index),
                                    ua.QualifiedName("EngineeringUnits", 0), unit)  # fmt: skip
            self._ids[name] = node.nodeid
        step = await axis.add_method(_node_id("Axis.Step", index), ua.QualifiedName("Step", index),
                                     _not_here, [ua.VariantType.UInt32], [_DOUBLE])  # fmt: skip
        cycle = await axis.add_method(
            _node_id("Axis.Cycle", index), ua.QualifiedName("Cycle", index), _not_here,
            [ua.VariantType.UInt32, _DOUBLE, _DOUBLE], [_DOUBLE] * 5 + [_BOOLEAN],
        )  # fmt: skip
        variables = {node: name for name, node in self._ids.items()}
        self.nodes = _Nodes(variables, step.nodeid, cycle.nodeid)
        self._internal.axis = self
        await self.refresh()
        if not self._clock:
            server.disable_clock()
        await server.start()
        self._loop = asyncio.get_running_loop()
        self.exchange.listeners.append(self._published)  # whoever steps it, in either mode

    async def stop(self) -> None:
        """Stop serving."""
        if self._published in self.exchange.listeners:
            self.exchange.listeners.remove(self._published)
        await self.server.stop()

    def _published(self) -> None:
        """The plant published a sample (its thread).

        Subscribers get the variables refreshed in the loop; without any, the next read
        refreshes them.
        """
        if self._internal.subscription_service.subscriptions and self._loop is not None:
            self._loop.call_soon_threadsafe(self._schedule)
        else:
            self.stale = True

    def _schedule(self) -> None:
        if self._refreshing is None or self._refreshing.done():
            self._refreshing = asyncio.ensure_future(self.refresh())

    async def refresh(self) -> None:
        """Copy the exchange's state into the variables (the commands: those applied)."""
        self.stale = False
        measured, now, fault, mode, command = self.exchange.snapshot()
        values: list[tuple[str, Any, ua.VariantType]] = [
            *((name, float(value), _DOUBLE) for name, value in zip(MEASUREMENT_NAMES, measured,
                                                                    strict=True)),
            *((name, float(value), _DOUBLE) for name, value in zip(COMMAND_NAMES, command,
                                                                    strict=True)),
            ("time", now, _DOUBLE), ("fault", fault, _BOOLEAN), ("mode", mode, _STRING),
        ]  # fmt: skip
        for name, value, kind in values:
            data = ua.DataValue(ua.Variant(value, kind))
            await self.server.write_attribute_value(self._ids[name], data)

    def check_commands(
        self, client: str, variants: dict[str, ua.Variant | None]
    ) -> ua.StatusCode | None:
        """Apply a client's commands (Variants, by name), all or none; the refusal's status."""
        try:
            values: dict[str, object] = {}
            for name, variant in variants.items():
                if variant is None or variant.VariantType != _DOUBLE:  # not Int32, not Float
                    value = None if variant is None else variant.Value
                    raise RefusedError("type", f"{name} = {value!r}: allowed a Double in [-1, 1]")
                values[name] = variant.Value
            self.exchange.write_command(client, values)
        except RefusedError as refusal:
            self.exchange.note(client, refusal)
            return _status(_STATUS[refusal.kind])
        return None

    def check_write(
        self, client: str, name: str, variant: ua.Variant | None
    ) -> ua.StatusCode | None:
        """Apply a client's write of ``variant`` to ``name`` (not a command); its refusal."""
        kind = None if variant is None else variant.VariantType
        value = None if variant is None else variant.Value
        try:
            if name == "fault":
                if kind != _BOOLEAN:
                    raise RefusedError("type", f"fault = {value!r}: allowed a Boolean")
                if value is not False:
                    raise RefusedError("range", "fault: only False (a reset) may be written")
                self.exchange.reset_fault(client)
            else:
                raise RefusedError("read-only", f"{name} is read-only")
        except RefusedError as refusal:
            self.exchange.note(client, refusal)
            return _status(_STATUS[refusal.kind])
        return None

    async def call(self, client: str, request: ua.CallMethodRequest) -> ua.CallMethodResult:
        """``Step`` or ``Cycle`` for ``client``, checked (module notes)."""
        assert self.nodes is not None
        arguments = request.InputArguments
        cycle = request.MethodId == self.nodes.cycle
        kinds = [ua.VariantType.UInt32, _DOUBLE, _DOUBLE] if cycle else [ua.VariantType.UInt32]
        if len(arguments) != len(kinds) or any(
            a.VariantType != k for a, k in zip(arguments, kinds, strict=False)
        ):
            return ua.CallMethodResult(StatusCode=_status(StatusCodes.BadTypeMismatch))
        commands: dict[str, object] | None = None
        if cycle:
            commands = dict(zip(COMMAND_NAMES, (a.Value for a in arguments[1:]), strict=True))
        samples = int(arguments[0].Value)
        try:  # the commands and the step together, or neither
            now = await self.exchange.step_async(client, samples, _STEP_TIMEOUT, commands)
        except RefusedError as refusal:
            self.exchange.note(client, refusal)
            code = _STATUS[refusal.kind]
            if refusal.kind == "range" and samples < 1:
                code = StatusCodes.BadInvalidArgument
            return ua.CallMethodResult(StatusCode=_status(code))
        except TimeoutError:
            return ua.CallMethodResult(StatusCode=_status(StatusCodes.BadTimeout))
        if self._internal.subscription_service.subscriptions:
            await self.refresh()  # a subscriber sees every step
        else:
            self.stale = True  # a reader sees the step (Session.read refreshes)
        if not cycle:
            return ua.CallMethodResult(OutputArguments=[ua.Variant(now, _DOUBLE)])
        measured, now, fault, _, _ = self.exchange.snapshot()
        outputs = [ua.Variant(now, _DOUBLE), *(ua.Variant(float(m), _DOUBLE) for m in measured),
                   ua.Variant(fault, _BOOLEAN)]  # fmt: skip
        return ua.CallMethodResult(OutputArguments=outputs)


async def _not_here(parent: ua.NodeId, *arguments: ua.Variant) -> ua.StatusCode:
    """The methods are answered by the session (:meth:`OpcUaAxis.call`), not here."""
    return _status(StatusCodes.BadInternalError)
