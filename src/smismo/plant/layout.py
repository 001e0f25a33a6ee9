"""Layout of the plant's state and inputs: indices, names, named views of sampled states."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smismo.params import SystemParameters

__all__ = [
    "INPUT_NAMES",
    "POSITION",
    "PRESSURE_PISTON",
    "PRESSURE_ROD",
    "SPOOL_STATE_NAMES",
    "STATE_NAMES",
    "VALVE_LIMIT",
    "VELOCITY",
    "StateSignals",
    "state_size",
]

POSITION = 0
"""Index of the piston position x_p [m] in the state vector."""
VELOCITY = 1
"""Index of the piston velocity v [m/s] in the state vector."""
PRESSURE_PISTON = 2
"""Index of the piston-side gauge pressure p_p [Pa] in the state vector."""
PRESSURE_ROD = 3
"""Index of the rod-side gauge pressure p_r [Pa] in the state vector."""
STATE_NAMES = ("x_p", "v", "p_p", "p_r")
"""Names of the mechanical and hydraulic states."""
SPOOL_STATE_NAMES = ("s_p", "ds_p", "s_r", "ds_r")
"""Names of the spool states (present with spool dynamics)."""
INPUT_NAMES = ("x_vp", "x_vr")
"""Names of the valve command inputs."""
VALVE_LIMIT = 1.0
"""Largest valve opening and command magnitude [-]: a valve is fully open at +-1."""


class StateSignals:
    """Named views of a ``state`` array of shape (N, n): mixin for sampled results."""

    __slots__ = ()
    state: NDArray[np.float64]

    @property
    def position(self) -> NDArray[np.float64]:
        """Piston position x_p [m], shape (N,)."""
        return self.state[:, POSITION]

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Piston velocity v [m/s], shape (N,)."""
        return self.state[:, VELOCITY]

    @property
    def piston_pressure(self) -> NDArray[np.float64]:
        """Piston-side gauge pressure p_p [Pa], shape (N,)."""
        return self.state[:, PRESSURE_PISTON]

    @property
    def rod_pressure(self) -> NDArray[np.float64]:
        """Rod-side gauge pressure p_r [Pa], shape (N,)."""
        return self.state[:, PRESSURE_ROD]


def state_size(system: SystemParameters) -> int:
    """Length of the plant state vector: 4, or 8 with spool dynamics."""
    return 8 if system.model.spool_dynamics else 4
