"""The simulated axis as a machine on the network, for testing a PLC program against it.

``smismo serve`` (:mod:`smismo.cli.serve`) runs the plant of :mod:`smismo.serve.plant`
and serves it over OPC UA (:mod:`smismo.serve.opcua`) and Modbus TCP
(:mod:`smismo.serve.modbus`); docs: *Virtual commissioning*. The protocol modules load
only when imported (asyncua and pymodbus are the ``serve`` extra).
"""

from smismo.serve.exchange import COMMAND_NAMES, MEASUREMENT_NAMES, Exchange, RefusedError
from smismo.serve.plant import RemoteController, ServedRun

__all__ = [
    "COMMAND_NAMES",
    "MEASUREMENT_NAMES",
    "Exchange",
    "RefusedError",
    "RemoteController",
    "ServedRun",
]
