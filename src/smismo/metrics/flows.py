"""Valve flows, line volumes, energy by metering mode and mode switching of a run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo import plant
from smismo._jit import jit_entry
from smismo.errors import ParameterError
from smismo.metrics.energy import EnergyBalance, power_flows
from smismo.params import SystemParameters

__all__ = [
    "LINE_VOLUMES",
    "Switching",
    "energy_by_mode",
    "line_volumes",
    "switching",
    "valve_flows",
]


def _interval_weights(time: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each sample's share [s] of the trapezoidal rule if each interval goes to its start.

    The interval ``[t_k, t_k+1]`` weighs ``P_k`` and ``P_k+1`` by half its length each;
    both halves are counted for the interval's first sample's mode, so the modes' energies
    add up to the run's (:func:`energy_by_mode`).
    """
    return np.diff(time) * 0.5


def energy_by_mode(
    system: SystemParameters,
    time: ArrayLike,
    state: ArrayLike,
    openings: ArrayLike,
    external_force: ArrayLike,
    mode: ArrayLike,
    names: tuple[str, ...],
    constants: plant.PlantConstants | None = None,
    supply_pressure: ArrayLike | None = None,
) -> dict[str, EnergyBalance]:
    """The :class:`EnergyBalance` of the samples in each metering mode [J].

    Each interval between samples goes to the mode of its first sample, with the
    trapezoidal rule's both halves and its kinetic energy gained, so the modes' balances
    add up to :func:`~smismo.metrics.energy.energy_balance` of the run (to rounding) and
    each closes on its own.

    Parameters
    ----------
    system, time, state, openings, external_force, constants, supply_pressure
        As for :func:`~smismo.metrics.energy.energy_balance`.
    mode : array_like of int, shape (N,)
        The mode code of each sample (an index into ``names``; negative: none).
    names : tuple of str
        The modes' names by code.

    Returns
    -------
    dict of str to EnergyBalance
        By the name of every mode the run used.
    """
    t = np.asarray(time, dtype=float)
    states = np.asarray(state, dtype=float)
    codes = np.asarray(mode)
    if codes.shape != t.shape:
        raise ParameterError(f"mode: shape {codes.shape} is not the time's {t.shape}")
    flows = power_flows(system, states, openings, external_force, constants, supply_pressure)
    half = _interval_weights(t)
    speed_squared = states[:, 1] ** 2
    out: dict[str, EnergyBalance] = {}
    for code in np.unique(codes[:-1]):
        if code < 0:
            continue
        inside = codes[:-1] == code
        totals = {
            name: float(np.sum(half[inside] * (power[:-1][inside] + power[1:][inside])))
            for name, power in flows.items()
        }
        kinetic = (
            0.5
            * system.load.mass
            * float(np.sum(speed_squared[1:][inside] - speed_squared[:-1][inside]))
        )
        out[names[int(code)]] = EnergyBalance(**totals, kinetic_energy=kinetic)
    return out


@jit_entry
def _valve_flow_samples(
    state: NDArray[np.float64],
    openings: NDArray[np.float64],
    supply_pressure: NDArray[np.float64],
    c: plant.PlantConstants,
) -> NDArray[np.float64]:
    """:func:`smismo.plant.supplied_valve_flows` at each sample [m^3/s], shape (N, 2).

    At the supply line's pressure ``supply_pressure[i]`` [Pa] (the constant source's at
    every sample where the run has no line of its own).
    """
    out = np.empty((state.shape[0], 2))
    for i in range(state.shape[0]):
        q_p, q_r = plant.supplied_valve_flows(
            openings[i, 0], openings[i, 1], state[i, 2], state[i, 3], supply_pressure[i], c
        )
        out[i, 0], out[i, 1] = q_p, q_r
    return out


def valve_flows(
    system: SystemParameters,
    state: ArrayLike,
    openings: ArrayLike,
    constants: plant.PlantConstants | None = None,
    supply_pressure: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Each valve's flow [m^3/s] at each sample, shape (N, 2).

    Q_p into the piston chamber, Q_r out of the rod chamber
    (:func:`smismo.plant.valve_flows` at the effective ``openings``); ``supply_pressure``
    [Pa], shape (N,): the line's pressure on a supply of its own.
    """
    arrays = (
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(openings, dtype=np.float64),
    )
    chosen = plant.plant_constants(system) if constants is None else constants
    line = (
        np.full(arrays[0].shape[0], chosen.supply_pressure)
        if supply_pressure is None
        else np.ascontiguousarray(supply_pressure, dtype=np.float64)
    )
    return _valve_flow_samples(*arrays, line, chosen)


LINE_VOLUMES = ("supply_drawn", "supply_regenerated", "tank_drawn")
"""Names of :func:`line_volumes`: the oil the chambers draw from the supply line, pass into
it (joining the pump's flow: high-side regeneration) and draw from the tank line (low-side
regeneration) [m^3]."""


def line_volumes(
    system: SystemParameters,
    time: ArrayLike,
    state: ArrayLike,
    openings: ArrayLike,
    constants: plant.PlantConstants | None = None,
    supply_pressure: ArrayLike | None = None,
) -> dict[str, float]:
    """The volumes [m^3] of :data:`LINE_VOLUMES` over a run (trapezoidal rule).

    Each valve's flow on its own (:func:`valve_flows`), by the line its opening connects
    its chamber to (the pump delivers what the chambers draw from the supply line less
    what they pass into it, where that is positive).
    """
    q = valve_flows(system, state, openings, constants, supply_pressure)
    into = np.column_stack([q[:, 0], -q[:, 1]])  # into each chamber
    x = np.asarray(openings, dtype=float)
    supply = np.column_stack([x[:, 0] >= 0.0, x[:, 1] < 0.0])  # its valve on the supply line
    by_line = (
        np.where(supply & (into >= 0.0), into, 0.0).sum(axis=1),
        np.where(supply & (into < 0.0), -into, 0.0).sum(axis=1),
        np.where(~supply & (into > 0.0), into, 0.0).sum(axis=1),
    )
    t = np.asarray(time, dtype=float)
    return {
        name: float(np.trapezoid(flow, t)) for name, flow in zip(LINE_VOLUMES, by_line, strict=True)
    }


@dataclass(frozen=True, slots=True)
class Switching:
    """How a run switched metering modes.

    Attributes
    ----------
    count : int
        Switches in the run.
    rate : float
        Switches per second of the run [1/s].
    most_in_a_second : int
        The most switches within any one second.
    largest_command_jump : float
        The largest change of a valve command from the sample before a switch to the
        switch's [-] (a valve changing its line crosses zero).
    largest_flow_jump : float
        The largest change of a valve's flow over the same sample at a switch between
        modes of one direction away from reference steps [m^3/s] (such a switch matches
        the flow on the valve's new line); NaN where there was none or no flows were given.
    largest_deviation : float
        The largest velocity error within ``window`` after a switch that the reference
        did not step near [m/s] (the velocity dip of a switch the supervisor made on its
        own); NaN where there was none.
    window : float
        [s].
    baseline_deviation : float
        The same of another run over the same windows (the controller without modes) [m/s];
        NaN where none was given.
    """

    count: int
    rate: float
    most_in_a_second: int
    largest_command_jump: float
    largest_deviation: float
    window: float
    baseline_deviation: float = math.nan
    largest_flow_jump: float = math.nan


def switching(
    time: ArrayLike,
    mode: ArrayLike,
    command: ArrayLike,
    velocity: ArrayLike,
    velocity_reference: ArrayLike,
    window: float = 0.2,
    step: float = 1e-3,
    baseline_velocity: ArrayLike | None = None,
    flows: ArrayLike | None = None,
    directions: ArrayLike | None = None,
) -> Switching:
    """:class:`Switching` of a run with modes ``mode`` (codes, shape (N,)) [SI units].

    A switch within ``window`` [s] of a step of the reference (a change of more than
    ``step`` [m/s] from one sample to the next) is a switch of the step (a change of
    direction), whose velocity error is the step response's: the largest deviation
    leaves those out. ``baseline_velocity`` (N,) [m/s]: another run's, measured over the
    same windows. ``flows`` (N, 2) [m^3/s]: the valves' flows (:func:`valve_flows`), and
    ``directions`` (N,): the direction of motion (+1, -1) of each sample's mode, for the
    flow jump of the switches between modes of one direction.
    """
    t = np.asarray(time, dtype=float)
    codes = np.asarray(mode)
    u = np.asarray(command, dtype=float)
    error = np.abs(np.asarray(velocity, dtype=float) - np.asarray(velocity_reference, dtype=float))
    reference = np.asarray(velocity_reference, dtype=float)
    at = np.nonzero((codes[1:] != codes[:-1]) & (codes[1:] >= 0) & (codes[:-1] >= 0))[0] + 1
    duration = float(t[-1] - t[0] + (t[1] - t[0])) if t.size > 1 else math.nan
    jump = float(np.max(np.abs(u[at] - u[at - 1]))) if at.size else 0.0
    most = int(max((np.sum((t[at] >= s) & (t[at] < s + 1.0)) for s in t[at]), default=0))
    jumps = t[1:][np.abs(np.diff(reference)) > step]  # times the reference stepped
    other = (
        None if baseline_velocity is None
        else np.abs(np.asarray(baseline_velocity, dtype=float) - reference)
    )  # fmt: skip
    q = None if flows is None else np.asarray(flows, dtype=float)
    way = None if directions is None else np.asarray(directions)
    deviations, baseline, flow_jumps = [], [], []
    for k in at:
        if np.any(np.abs(jumps - t[k]) <= window):
            continue
        same = way is None or way[k] == way[k - 1]
        if q is not None and same:
            flow_jumps.append(float(np.max(np.abs(q[k] - q[k - 1]))))
        inside = (t >= t[k]) & (t < t[k] + window)
        deviations.append(float(np.max(error[inside])))
        if other is not None:
            baseline.append(float(np.max(other[inside])))
    return Switching(
        count=int(at.size),
        rate=at.size / duration if duration > 0 else math.nan,
        most_in_a_second=most,
        largest_command_jump=jump,
        largest_deviation=max(deviations) if deviations else math.nan,
        window=float(window),
        baseline_deviation=max(baseline) if baseline else math.nan,
        largest_flow_jump=max(flow_jumps) if flow_jumps else math.nan,
    )
