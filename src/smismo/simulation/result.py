"""Results of a closed-loop run, with named signals."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.control.controller import label
from smismo.params import SystemParameters
from smismo.plant import VALVE_LIMIT, PlantConstants, openings_of
from smismo.scenario import Scenario
from smismo.simulation.setup import run_constants, run_status

__all__ = ["SIGNALS", "MachineEnergy", "SimulationResult", "metered_signals"]

SIGNALS: dict[str, str] = {
    "time": "s",
    "position": "m",
    "velocity": "m/s",
    "piston_pressure": "Pa",
    "rod_pressure": "Pa",
    "piston_opening": "-",
    "rod_opening": "-",
    "piston_command": "-",
    "rod_command": "-",
    "velocity_reference": "m/s",
    "rod_pressure_reference": "Pa",
    "external_force": "N",
    "measured_velocity": "m/s",
    "measured_piston_pressure": "Pa",
    "measured_rod_pressure": "Pa",
    "estimated_velocity": "m/s",
    "estimated_piston_pressure": "Pa",
    "estimated_rod_pressure": "Pa",
    "supply_pressure": "Pa",
}
"""Every named signal of a result and its unit (``supply_pressure``: on a supply of its
own, :mod:`smismo.simulation.machine`)."""


def metered_signals(
    record: dict[str, NDArray[np.float64]], references: NDArray[np.float64], completed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
    """A metered session's run as a result holds it: ``(estimate, reference, mode)``.

    ``record`` is :meth:`smismo.control.metered.MeteredSession.record`; ``references``
    (N, 2) the scenario's, whose rod pressure the planned one replaces. Past the
    ``completed`` samples (a run that stopped) the estimate and the planned reference are
    NaN and the mode -1.
    """
    samples = references.shape[0]
    estimate = np.full((samples, 3), np.nan)
    estimate[:completed] = record["estimate"][:completed]
    reference = references.copy()
    reference[:completed, 1] = record["reference"][:completed]
    reference[completed:, 1] = np.nan
    mode = np.full(samples, -1, dtype=np.int8)
    mode[:completed] = record["mode"][:completed]
    return estimate, reference, mode


@dataclass(frozen=True, slots=True)
class MachineEnergy:
    """Where the energy of a machine's run went [J], from the shaft to the axes.

    Attributes
    ----------
    shaft : float
        Into the pump's shaft, ``int Q_g p_s / eta_hm dt`` (a constant source's: what
        the axes drew).
    pump_loss : float
        The pump's volumetric and hydromechanical losses: ``shaft - hydraulic``.
    hydraulic : float
        Out of the pump into the line, ``int eta_v Q_g p_s dt``.
    relief_loss : float
        Through the relief valve, ``int Q_relief p_s dt``.
    stored : float
        Gained by the line's oil, hose and accumulator.
    axes : dict of str to float
        The net energy each axis drew from the line (its pump term less what it pushed
        back), ``int p_s Q_axis dt``.
    axis_residuals : dict of str to float
        What each axis' own balance (:mod:`smismo.plant.power`) leaves over.
    """

    shaft: float
    pump_loss: float
    hydraulic: float
    relief_loss: float
    stored: float
    axes: dict[str, float]
    axis_residuals: dict[str, float]

    @property
    def line_residual(self) -> float:
        """What the line's balance leaves over [J]: ``hydraulic - relief - stored - drawn``."""
        return self.hydraulic - self.relief_loss - self.stored - sum(self.axes.values())

    @property
    def residual(self) -> float:
        """What the balance from the shaft to the axes' work leaves over [J].

        The line's residual plus each axis' own (the chain's balances added): the
        integration's error of the whole chain. ``pump_loss`` is ``shaft - hydraulic`` by
        definition, so the pump's own balance is not part of it.
        """
        return self.line_residual + sum(self.axis_residuals.values())

    @property
    def residual_share(self) -> float:
        """The residuals' magnitudes as a share of the energy through the chain [-].

        ``(|line residual| + sum |axis residual|) / max(shaft, sum |drawn|)``: the parts
        cannot cancel, and a run whose shaft took no energy is still measured (a constant
        source's shaft energy is what the axes drew). NaN only where nothing flowed.
        """
        parts = abs(self.line_residual) + sum(abs(r) for r in self.axis_residuals.values())
        through = max(self.shaft, sum(abs(d) for d in self.axes.values()))
        return parts / through if through > 0.0 else math.nan


@dataclass(frozen=True, slots=True)
class SimulationResult(plant.StateSignals):
    """A closed-loop run sampled at the controller's rate.

    Attributes
    ----------
    system : SystemParameters
        The simulated system (mounting of the scenario applied).
    scenario : Scenario
    controller : str
        Name of the controller.
    anti_windup : bool
        Whether its anti-windup was on.
    estimates : bool
        Whether it ran on a state estimate (a Kalman filter), which ``estimate`` holds.
    plant : {"nonlinear", "linear"}
    seed : int or tuple of int
        Seed of the measurement noise.
    time : ndarray, shape (N,)
        Sample times [s].
    state : ndarray, shape (N, n)
        Plant state ``[x_p, v, p_p, p_r, ...]`` at each sample (SI units).
    command : ndarray, shape (N, 2)
        Valve commands applied (clipped to the limits) [-].
    raw_command : ndarray, shape (N, 2)
        The controller's commands before clipping [-].
    reference : ndarray, shape (N, 2)
        ``[v_ref, p_r,ref]`` (SI units).
    external_force : ndarray, shape (N,)
        [N].
    measurement : ndarray, shape (N, 3)
        Noisy ``[v, p_p, p_r]`` the controller read (SI units).
    estimate : ndarray, shape (N, 3)
        The controller's estimate of ``[v, p_p, p_r]`` (the measurement itself without an
        observer).
    completed : int
        Samples completed; fewer than N if the run diverged (then the rest is NaN).
    step_time : ndarray, shape (N,), or None
        Time of each controller step [s] where the controller is not a realisation
        (predictive control: its compiled sample by the time-stamp counter plus its
        solve, :mod:`smismo.simulation.predictive`; else the wall time of each session
        step); None for a realisation run by the compiled kernel.
    unreachable : str
        Why the scenario's start could not be held, so that the run started from the
        controller's linearisation point instead; ``""`` if it was held.
    valve_command : ndarray, shape (N, 2), or None
        With axis effects (:attr:`Scenario.axis`), the commands the valves hold at each
        sample (the delayed ones); None without them (the applied commands).
    mode : ndarray of int8, shape (N,), or None
        The metering mode of each sample, as codes of
        :data:`smismo.control.metering_modes.MODE_NAMES` (-1 after a diverged run's end), for a
        controller that switches modes (:mod:`smismo.control.metered`); None otherwise.
        Its ``reference`` then holds the planned rod pressure.
    solves : int
        For a predictive controller, the samples at which its programme was solved (where
        the free plan left the limits); 0 otherwise.
    fallbacks : int
        Of those, the samples at which the solver did not reach the optimum and the
        clipped unconstrained law was applied.
    supply_pressure : ndarray, shape (N,), or None
        On a supply of its own (:attr:`smismo.supply.Supply.dynamic`), the line's gauge
        pressure at each sample [Pa]; None on the constant source.
    supply_energy : MachineEnergy or None
        On a supply of its own, the energy of the machine the axis ran in.
    """

    system: SystemParameters
    scenario: Scenario
    controller: str
    anti_windup: bool
    estimates: bool
    plant: str
    seed: int | tuple[int, ...]
    time: NDArray[np.float64]
    state: NDArray[np.float64]
    command: NDArray[np.float64]
    raw_command: NDArray[np.float64]
    reference: NDArray[np.float64]
    external_force: NDArray[np.float64]
    measurement: NDArray[np.float64]
    estimate: NDArray[np.float64]
    completed: int
    step_time: NDArray[np.float64] | None = None
    unreachable: str = ""
    valve_command: NDArray[np.float64] | None = None
    mode: NDArray[np.int8] | None = None
    solves: int = 0
    fallbacks: int = 0
    supply_pressure: NDArray[np.float64] | None = None
    supply_energy: MachineEnergy | None = None

    def plant_constants(self) -> PlantConstants:
        """The constants of the simulated plant (the scenario's valve effects set)."""
        return run_constants(self.system, self.scenario)

    @property
    def label(self) -> str:
        """The controller's name with ``+aw`` when anti-windup was on."""
        return label(self.controller, self.anti_windup)

    @property
    def lowest_pressure(self) -> float:
        """The lowest chamber pressure of the run [Pa] (NaN if it ran no sample)."""
        pressures = self.state[: self.completed, 2:4]
        return float(pressures.min()) if pressures.size else float("nan")

    @property
    def highest_pressure(self) -> float:
        """The highest chamber pressure of the run [Pa] (NaN if it ran no sample)."""
        pressures = self.state[: self.completed, 2:4]
        return float(pressures.max()) if pressures.size else float("nan")

    @property
    def status(self) -> tuple[str, str]:
        """:func:`smismo.simulation.setup.run_status` of the run: its status and why."""
        return run_status(
            self.system, self.unreachable, self.diverged, self.lowest_pressure,
            self.highest_pressure,
        )  # fmt: skip

    @property
    def diverged(self) -> bool:
        """Whether the run stopped early because its state stopped being finite."""
        return self.completed < self.time.size

    @property
    def openings(self) -> NDArray[np.float64]:
        """Effective valve openings [-], shape (N, 2): the commands, or the spool positions.

        On the nonlinear plant as its valves take them, within their full opening (also
        with the scenario's limits off), through the spools' dead band where the scenario
        has one; the linear model takes the commands as they are.
        """
        if self.state.shape[1] > 4:
            openings = np.clip(self.state[:, [4, 6]], -VALVE_LIMIT, VALVE_LIMIT)
        elif self.plant == "nonlinear":
            held = self.command if self.valve_command is None else self.valve_command
            openings = np.clip(held, -VALVE_LIMIT, VALVE_LIMIT)
        else:
            return self.command
        if self.scenario.axis.valves.dead_band:
            through = np.empty_like(openings)
            openings_of(np.ascontiguousarray(openings), self.plant_constants(), through)
            return through
        return openings

    @property
    def velocity_reference(self) -> NDArray[np.float64]:
        """v_ref [m/s]."""
        return self.reference[:, 0]

    @property
    def rod_pressure_reference(self) -> NDArray[np.float64]:
        """p_r,ref [Pa]."""
        return self.reference[:, 1]

    def signals(self) -> dict[str, NDArray[np.float64]]:
        """Every signal of :data:`SIGNALS` by name (SI units)."""
        openings = self.openings
        return {
            "time": self.time,
            "position": self.position,
            "velocity": self.velocity,
            "piston_pressure": self.piston_pressure,
            "rod_pressure": self.rod_pressure,
            "piston_opening": openings[:, 0],
            "rod_opening": openings[:, 1],
            "piston_command": self.raw_command[:, 0],
            "rod_command": self.raw_command[:, 1],
            "velocity_reference": self.velocity_reference,
            "rod_pressure_reference": self.rod_pressure_reference,
            "external_force": self.external_force,
            "measured_velocity": self.measurement[:, 0],
            "measured_piston_pressure": self.measurement[:, 1],
            "measured_rod_pressure": self.measurement[:, 2],
            "estimated_velocity": self.estimate[:, 0],
            "estimated_piston_pressure": self.estimate[:, 1],
            "estimated_rod_pressure": self.estimate[:, 2],
            **({} if self.supply_pressure is None else {"supply_pressure": self.supply_pressure}),
        }
