"""The energy balance of a run: the hydraulic power flows integrated over its samples.

The flows come from the plant's own flow equations (:mod:`smismo.plant.power`); the
integral is the trapezoidal rule on the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo import plant
from smismo._jit import jit_entry
from smismo.params import SystemParameters
from smismo.plant import POWER_FLOWS

__all__ = ["POWER_FLOWS", "EnergyBalance", "energy_balance", "power_flows"]


@dataclass(frozen=True, slots=True)
class EnergyBalance:
    """Where the hydraulic energy of a run went [J] (:mod:`smismo.plant.power`).

    Attributes
    ----------
    pump : float
        ``int p_s max(Q_s, 0) dt``, Q_s the flow drawn from the supply line (into a
        piston valve opened to supply, or a rod valve opened to supply).
    tank_return : float
        ``int p_t max(Q_t, 0) dt``, energy left in the flow returned to the tank line.
    piston_valve_loss, rod_valve_loss : float
        Throttling losses ``int |Q (p_upstream - p_downstream)| dt`` in each valve.
    mechanical_work : float
        ``int F_ext v dt``, work done on the external load (negative when the load drives).
    friction_loss : float
        ``int (B_v v + F_c sign(v)) v dt``.
    gravity_work : float
        ``int m g sin(inclination) v dt`` (potential energy gained).
    supply_return, tank_supply : float
        Energy pushed back into the supply line (a chamber above the supply pressure) and
        drawn from the tank line (a chamber below the tank pressure).
    piston_compression, rod_compression : float
        ``int p (Q - A v) dt`` of each chamber: the work compressing its oil.
    end_stop_work : float
        ``int -F_stop v dt``, energy into the end stops.
    kinetic_energy : float
        ``m (v_end^2 - v_0^2) / 2``, the kinetic energy gained.
    """

    pump: float
    tank_return: float
    piston_valve_loss: float
    rod_valve_loss: float
    mechanical_work: float
    friction_loss: float
    gravity_work: float
    supply_return: float
    tank_supply: float
    piston_compression: float
    rod_compression: float
    end_stop_work: float
    kinetic_energy: float

    @property
    def efficiency(self) -> float:
        """Mechanical work and potential energy gained per pump energy [-]."""
        return (self.mechanical_work + self.gravity_work) / self.pump if self.pump > 0 else math.nan

    @property
    def compression(self) -> float:
        """Work compressing the oil of both chambers [J]."""
        return self.piston_compression + self.rod_compression

    @property
    def residual(self) -> float:
        """What the balance leaves over [J]: the integration's error (module notes).

        ``pump - supply_return - tank_return + tank_supply`` less the valve losses, the
        compression, the work on load, friction, height and end stops and the kinetic
        energy gained.
        """
        delivered = self.pump - self.supply_return - self.tank_return + self.tank_supply
        spent = (
            self.piston_valve_loss + self.rod_valve_loss + self.compression
            + self.mechanical_work + self.friction_loss + self.gravity_work
            + self.end_stop_work + self.kinetic_energy
        )  # fmt: skip
        return delivered - spent

    @property
    def residual_share(self) -> float:
        """:attr:`residual` as a share of the pump energy [-] (NaN without pump energy)."""
        return self.residual / self.pump if self.pump > 0 else math.nan

    def as_dict(self) -> dict[str, float]:
        """The energies by name [J], the residual and its share of the pump energy."""
        values = {name: getattr(self, name) for name in (*POWER_FLOWS, "kinetic_energy")}
        return {**values, "residual": self.residual, "residual_share": self.residual_share}


@jit_entry
def _power_samples(
    state: NDArray[np.float64],
    openings: NDArray[np.float64],
    force: NDArray[np.float64],
    supply_pressure: NDArray[np.float64],
    c: plant.PlantConstants,
) -> NDArray[np.float64]:
    """:func:`smismo.plant.supplied_power_flows` at each sample, shape (N, 12) [W].

    At the supply line's pressure ``supply_pressure[i]`` [Pa] (the constant source's at
    every sample where the run has no line of its own).
    """
    out = np.empty((state.shape[0], len(POWER_FLOWS)))
    for i in range(state.shape[0]):
        flows = plant.supplied_power_flows(
            state[i, 0], state[i, 1], state[i, 2], state[i, 3], openings[i, 0],
            openings[i, 1], force[i], supply_pressure[i], c,
        )  # fmt: skip
        for j in range(len(POWER_FLOWS)):
            out[i, j] = flows[j]
    return out


def power_flows(
    system: SystemParameters,
    state: ArrayLike,
    openings: ArrayLike,
    external_force: ArrayLike,
    constants: plant.PlantConstants | None = None,
    supply_pressure: ArrayLike | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Instantaneous power flows [W] at each sample (:func:`smismo.plant.power_flows_at`).

    Parameters
    ----------
    system : SystemParameters
    state : array_like, shape (N, n)
        Plant states (SI units).
    openings : array_like, shape (N, 2)
        Effective valve openings [-].
    external_force : array_like, shape (N,)
        [N].
    constants : PlantConstants, optional
        The simulated plant's constants where they are not the system's (a scenario's
        valve effects: :meth:`SimulationResult.plant_constants`).
    supply_pressure : array_like, shape (N,), optional
        The supply line's pressure at each sample [Pa], on a supply of its own
        (:attr:`SimulationResult.supply_pressure`); the constant source's by default.

    Returns
    -------
    dict of str to ndarray, shape (N,)
        By the names of :data:`POWER_FLOWS`.
    """
    arrays = (
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(openings, dtype=np.float64),
        np.ascontiguousarray(external_force, dtype=np.float64),
    )
    chosen = plant.plant_constants(system) if constants is None else constants
    pressure = (
        np.full(arrays[0].shape[0], chosen.supply_pressure)
        if supply_pressure is None
        else np.ascontiguousarray(supply_pressure, dtype=np.float64)
    )
    samples = _power_samples(*arrays, pressure, chosen)
    return {name: samples[:, i] for i, name in enumerate(POWER_FLOWS)}


def energy_balance(
    system: SystemParameters,
    time: ArrayLike,
    state: ArrayLike,
    openings: ArrayLike,
    external_force: ArrayLike,
    constants: plant.PlantConstants | None = None,
    supply_pressure: ArrayLike | None = None,
) -> EnergyBalance:
    """The energy picture of a run (see :class:`EnergyBalance`), integrated over ``time``.

    ``constants`` and ``supply_pressure``: as for :func:`power_flows`.
    """
    t = np.asarray(time, dtype=float)
    states = np.asarray(state, dtype=float)
    flows = power_flows(system, states, openings, external_force, constants, supply_pressure)
    totals = {name: float(np.trapezoid(power, t)) for name, power in flows.items()}
    kinetic = 0.5 * system.load.mass * (states[-1, 1] ** 2 - states[0, 1] ** 2) if t.size else 0.0
    return EnergyBalance(**totals, kinetic_energy=float(kinetic))
