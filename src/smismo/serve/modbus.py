"""The served axis over Modbus TCP (pymodbus), with the register map PLCs use.

Device (unit) id 1. Two encodings, chosen when the server starts:

- ``float32``: IEEE-754 single precision in two registers, the high word first (``big``)
  or the low word first (``little``, the word order of many PLCs);
- ``int16``: scaled integers (:data:`SCALES`), one register each.

Input registers (function 4, read-only) hold the measurements as the sensors give them,
the time, the fault and the metering mode (:func:`input_map`); holding registers
(functions 3, 6, 16) the commands, ``Step`` and the fault's reset (:func:`holding_map`).
The input registers are filled from the exchange when a client reads them, so a read
always has the latest sample. A write goes through the
:class:`~smismo.serve.exchange.Exchange`, checked whole before anything of it is applied
or stored: NaN, out of range (or half of a float32) gives the exception
``ILLEGAL_DATA_VALUE`` (3) or ``ILLEGAL_DATA_ADDRESS`` (2), a step in real time
``ILLEGAL_FUNCTION`` (1), a client that does not own the axis ``SERVER_DEVICE_BUSY`` (6),
a run that has ended or a step the plant did not take in time ``SERVER_DEVICE_FAILURE``
(4). A write of the step register answers once the plant has advanced: a PLC cycle is one
write of commands and step, and one read.
"""

from __future__ import annotations

import contextvars
import struct
from dataclasses import dataclass
from typing import Any

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ModbusPDU
from pymodbus.server import ModbusTcpServer
from pymodbus.server.requesthandler import ServerRequestHandler
from pymodbus.simulator import DataType, SimData, SimDevice

from smismo.serve.exchange import COMMAND_NAMES, Exchange, RefusedError
from smismo.serve.plant import MODE_NAMES

__all__ = [
    "COMMAND_SCALE",
    "DEVICE_ID",
    "ENCODINGS",
    "SCALES",
    "ModbusAxis",
    "RegisterMap",
    "holding_map",
    "input_map",
]

DEVICE_ID = 1
ENCODINGS = ("float32", "int16")
SCALES = {"x_p": 1e-4, "v": 1e-4, "p_p": 1e4, "p_r": 1e4}
"""The ``int16`` encoding's resolution of each measurement, SI units per count: 0.1 mm,
0.1 mm/s, 0.1 bar (so at most 3.2767 m, 3.2767 m/s and 3276.7 bar; beyond, the register
saturates)."""
COMMAND_SCALE = 1e-4
"""The ``int16`` encoding's command resolution [-]: 10 000 counts is a full opening."""
_MODES = (*MODE_NAMES, "ended", "starting")
"""The mode register's codes: 0 held (a valve closed), 1 to 5 the metering modes, 6 the
run has ended, 7 it has not started."""
_EXCEPTION = {
    "range": ExcCodes.ILLEGAL_VALUE,
    "type": ExcCodes.ILLEGAL_VALUE,
    "read-only": ExcCodes.ILLEGAL_ADDRESS,
    "mode": ExcCodes.ILLEGAL_FUNCTION,
    "address": ExcCodes.ILLEGAL_ADDRESS,
    "owner": ExcCodes.DEVICE_BUSY,
    "ended": ExcCodes.DEVICE_FAILURE,
}
_STEP_TIMEOUT = 60.0
_CONNECTION: contextvars.ContextVar[_Connection | None] = contextvars.ContextVar(
    "smismo_modbus_connection", default=None
)
"""The connection whose request is being answered (each request runs as its own task)."""


@dataclass(frozen=True, slots=True)
class RegisterMap:
    """Where each quantity sits: its first register and how many it takes."""

    entries: dict[str, tuple[int, int]]

    @property
    def size(self) -> int:
        """Registers the map spans."""
        return max(first + count for first, count in self.entries.values())


def input_map(encoding: str) -> RegisterMap:
    """The input registers: ``x_p, v, p_p, p_r, time, fault, mode, sample``.

    float32: two registers per measurement and the time [s]; int16: one per measurement
    (:data:`SCALES`), the time [ms] as an unsigned 32-bit integer. Then one register each
    for the fault (0 or 1) and the mode (0 to 5), and the sample as an unsigned 32-bit
    integer (two registers, in the word order).
    """
    width = 2 if encoding == "float32" else 1
    entries: dict[str, tuple[int, int]] = {}
    first = 0
    for name in ("x_p", "v", "p_p", "p_r"):
        entries[name] = (first, width)
        first += width
    entries["time"] = (first, 2)
    entries["fault"] = (first + 2, 1)
    entries["mode"] = (first + 3, 1)
    entries["sample"] = (first + 4, 2)
    return RegisterMap(entries)


def holding_map(encoding: str) -> RegisterMap:
    """The holding registers: ``x_vp, x_vr``, ``step`` at 4 and ``reset`` at 5.

    The commands take two registers each in float32, one each in int16 (at
    :data:`COMMAND_SCALE`). Writing N >= 1 to ``step`` advances N samples (stepped mode),
    writing 1 to ``reset`` resets the fault.
    """
    width = 2 if encoding == "float32" else 1
    return RegisterMap({"x_vp": (0, width), "x_vr": (width, width), "step": (4, 1),
                        "reset": (5, 1)})  # fmt: skip


def _words(value: int, word_order: str) -> list[int]:
    high, low = (value >> 16) & 0xFFFF, value & 0xFFFF
    return [high, low] if word_order == "big" else [low, high]


def _float_words(value: float, word_order: str) -> list[int]:
    (bits,) = struct.unpack(">I", struct.pack(">f", value))
    return _words(bits, word_order)


def _float_of(words: list[int], word_order: str) -> float:
    high, low = (words[0], words[1]) if word_order == "big" else (words[1], words[0])
    return float(struct.unpack(">f", struct.pack(">HH", high, low))[0])


def _int16(value: float, scale: float) -> int:
    """``value / scale`` rounded (half to even) and saturated, as a register."""
    count = max(-32768, min(32767, round(value / scale)))
    return count & 0xFFFF


def _signed(word: int) -> int:
    return word - 0x10000 if word & 0x8000 else word


class _Connection(ServerRequestHandler):
    """One client's TCP connection: its requests carry it; its end frees the axis."""

    axis: ModbusAxis

    @property
    def client(self) -> str:
        return f"modbus:{self.unique_id}"

    async def handle_request(self, pdu: ModbusPDU, addr: tuple[Any, ...] | None = None) -> None:
        _CONNECTION.set(self)  # each request runs as a task of its own
        await super().handle_request(pdu, addr)

    def callback_disconnected(self, exc: Exception | None) -> None:
        self.axis.exchange.release(self.client)
        super().callback_disconnected(exc)


class _Server(ModbusTcpServer):
    axis: ModbusAxis

    def callback_new_connection(self) -> ServerRequestHandler:
        connection = _Connection(  # type: ignore[no-untyped-call]
            self, self.trace_packet, self.trace_pdu, self.trace_connect
        )
        connection.axis = self.axis
        return connection


class ModbusAxis:
    """A Modbus TCP server of an :class:`~smismo.serve.exchange.Exchange` (module notes).

    Parameters
    ----------
    exchange : Exchange
    host, port : str, int
        Where to listen.
    encoding : {"float32", "int16"}
    word_order : {"big", "little"}
        Of the 32-bit values (float32 and the time and sample counters).
    """

    def __init__(
        self,
        exchange: Exchange,
        host: str,
        port: int,
        *,
        encoding: str = "float32",
        word_order: str = "big",
    ) -> None:
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding {encoding!r}: allowed {', '.join(ENCODINGS)}")
        if word_order not in ("big", "little"):
            raise ValueError(f"word order {word_order!r}: allowed big, little")
        self.exchange, self.encoding, self.word_order = exchange, encoding, word_order
        self.inputs, self.holding = input_map(encoding), holding_map(encoding)
        registers = DataType.REGISTERS
        device = SimDevice(
            DEVICE_ID,
            simdata=(
                [SimData(0, count=1, values=False, datatype=DataType.BITS)],
                [SimData(0, count=1, values=False, datatype=DataType.BITS)],
                [SimData(0, count=self.holding.size, values=0, datatype=registers)],
                [SimData(0, count=self.inputs.size, values=0, datatype=registers)],
            ),
            action=self._action,
        )
        self.server = _Server(device, address=(host, port))
        self.server.axis = self

    async def start(self) -> None:
        """Listen (returns once the port is bound)."""
        await self.server.serve_forever(background=True)

    async def stop(self) -> None:
        """Close every connection and the port."""
        await self.server.shutdown()  # type: ignore[no-untyped-call]

    def encode_inputs(self) -> list[int]:
        """The input registers of the exchange's present sample."""
        measured, now, fault, mode, _ = self.exchange.snapshot()
        words = [0] * self.inputs.size
        entries, order = self.inputs.entries, self.word_order
        for name, value in zip(("x_p", "v", "p_p", "p_r"), measured, strict=True):
            first, _ = entries[name]
            if self.encoding == "float32":
                words[first : first + 2] = _float_words(float(value), order)
            else:
                words[first] = _int16(float(value), SCALES[name])
        first = entries["time"][0]
        if self.encoding == "float32":
            words[first : first + 2] = _float_words(now, order)
        else:
            words[first : first + 2] = _words(round(now * 1e3) & 0xFFFFFFFF, order)
        words[entries["fault"][0]] = int(fault)
        words[entries["mode"][0]] = (
            _MODES.index(mode) if mode in _MODES else _MODES.index("starting")
        )
        sample = entries["sample"][0]
        words[sample : sample + 2] = _words(self.exchange.sample & 0xFFFFFFFF, order)
        return words

    async def _action(
        self,
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        current_registers: list[int],
        set_values: list[int] | list[bool] | None,
    ) -> ExcCodes | None:
        """Fill the inputs on a read; check and apply a write (module notes)."""
        del start_address
        if function_code in (1, 2, 5, 15):
            return ExcCodes.ILLEGAL_ADDRESS  # no coils
        if set_values is None:
            if function_code == 4:
                current_registers[:] = self.encode_inputs()
            return None
        connection = _CONNECTION.get()
        if connection is None:
            return None  # the server's own
        values = [int(v) for v in set_values]
        try:
            return await self._write(connection.client, address, values)
        except RefusedError as refusal:
            self.exchange.note(connection.client, refusal)
            return _EXCEPTION[refusal.kind]

    async def _write(self, client: str, address: int, values: list[int]) -> ExcCodes | None:
        """Apply a write of ``values`` from ``address`` whole: commands, reset and step.

        Everything is checked before anything is applied; a step or a reset of 0 is none
        (a PLC writes its whole block every cycle).
        """
        written = dict(zip(range(address, address + len(values)), values, strict=True))
        commands: dict[str, object] = {}
        for name in COMMAND_NAMES:
            first, width = self.holding.entries[name]
            present = [first + i in written for i in range(width)]
            if any(present) and not all(present):
                raise RefusedError("address", f"{name}: write both of its registers at once")
            if all(present):
                words = [written[first + i] for i in range(width)]
                commands[name] = (_float_of(words, self.word_order) if width == 2
                                  else _signed(words[0]) * COMMAND_SCALE)  # fmt: skip
        reset = written.get(self.holding.entries["reset"][0], 0)
        if reset not in (0, 1):
            raise RefusedError("range", f"reset = {reset}: allowed 0 (none) or 1")
        samples = written.get(self.holding.entries["step"][0], 0)
        if not samples:
            self.exchange.apply(client, commands=commands, reset=bool(reset))
            return None
        if not self.exchange.stepped:
            raise RefusedError("mode", "the step register is for --stepped mode")
        if reset:
            self.exchange.apply(client, reset=True)  # checked like the rest: the owner's
        try:
            await self.exchange.step_async(client, samples, _STEP_TIMEOUT, commands)
        except TimeoutError:
            return ExcCodes.DEVICE_FAILURE
        return None
