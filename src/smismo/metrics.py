"""Performance metrics of closed-loop runs: pure functions on arrays (thesis 7.1, 7.9).

Step metrics look at one velocity step: from its time ``t_0`` (reference jumping from
``r_0`` to ``r_1``, step ``D = r_1 - r_0``) to the next change of the reference. The
response is normalised, ``y_n(t) = (v(t) - r_0) / D``, so 0 is where it started and 1 where
it should go; all times are measured from ``t_0``.

Energy metrics integrate the hydraulic power flows of the run (trapezoidal rule on the
samples), from the plant's own flow equations.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.0, 2.0, 2001)
>>> v = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0) / 0.1))
>>> m = step_metrics(t, v, np.where(t < 1.0, 0.0, 1.0), step_time=1.0)
>>> round(m.time_constant, 3), round(m.rise_time, 3), m.overshoot
(0.1, 0.22, 0.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo import plant
from smismo._jit import jit_entry
from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.plant import POWER_FLOWS, VALVE_LIMIT

__all__ = [
    "LINE_VOLUMES",
    "POWER_FLOWS",
    "EnergyBalance",
    "StepMetrics",
    "Switching",
    "energy_balance",
    "energy_by_mode",
    "line_volumes",
    "power_flows",
    "rmse",
    "saturation_time",
    "step_metrics",
    "switching",
    "valve_flows",
]

SETTLING_BAND = 0.02
"""Settling band: 2 % of the step."""
STEADY_FRACTION = 0.1
"""The steady-state error is the mean over the last 10 % of the step window."""


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """How the velocity answered one reference step.

    Attributes
    ----------
    step_time : float
        t_0 [s].
    step_size : float
        D = r_1 - r_0 [m/s].
    steady_state_error : float
        ``|mean of v over the last 10 % of the window - r_1| / |D|`` x 100 [%].
    overshoot : float
        ``max(0, max y_n - 1)`` x 100 [%]: beyond the new reference.
    undershoot : float
        ``max(0, -min y_n)`` x 100 [%]: first moving the wrong way.
    rise_time : float
        From y_n first reaching 0.1 to first reaching 0.9 [s]; NaN if never.
    settling_time : float
        From t_0 to the last time ``|y_n - 1| > 0.02`` [s]; NaN if it is still outside
        the band at the end of the window (tables show "not settled").
    time_constant : float
        From t_0 to y_n first reaching 1 - 1/e = 0.632 [s]; NaN if never.
    overshoot_stepinfo, undershoot_stepinfo : float
        Overshoot and undershoot [%] in the convention of MATLAB's ``stepinfo`` for
        response data: measured from an initial value of 0 (not from the value before the
        step) towards the last value of the window.
    """

    step_time: float
    step_size: float
    steady_state_error: float
    overshoot: float
    undershoot: float
    rise_time: float
    settling_time: float
    time_constant: float
    overshoot_stepinfo: float = math.nan
    undershoot_stepinfo: float = math.nan

    def as_dict(self) -> dict[str, float]:
        """The metrics by name."""
        return {
            "step_time": self.step_time,
            "step_size": self.step_size,
            "steady_state_error": self.steady_state_error,
            "overshoot": self.overshoot,
            "undershoot": self.undershoot,
            "rise_time": self.rise_time,
            "settling_time": self.settling_time,
            "time_constant": self.time_constant,
            "overshoot_stepinfo": self.overshoot_stepinfo,
            "undershoot_stepinfo": self.undershoot_stepinfo,
        }


def _first(mask: NDArray[np.bool_], times: NDArray[np.float64]) -> float:
    index = np.flatnonzero(mask)
    return float(times[index[0]]) if index.size else math.nan


def step_metrics(
    time: ArrayLike, response: ArrayLike, reference: ArrayLike, *, step_time: float
) -> StepMetrics:
    """Metrics of the response to the reference step at ``step_time``.

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], increasing.
    response : array_like, shape (N,)
        The controlled signal, e.g. the velocity [m/s].
    reference : array_like, shape (N,)
        Its reference.
    step_time : float
        When the reference steps [s]; the window runs to the next change of the reference.

    Returns
    -------
    StepMetrics

    Raises
    ------
    ParameterError
        If no step happens at ``step_time``.
    """
    t = np.asarray(time, dtype=float)
    y = np.asarray(response, dtype=float)
    r = np.asarray(reference, dtype=float)
    start = int(np.searchsorted(t, step_time - 1e-9))
    if start <= 0 or start >= t.size:
        raise ParameterError(f"step_time = {step_time:g} s is outside the run")
    before, after = r[start - 1], r[start]
    size = after - before
    if size == 0.0:
        raise ParameterError(f"the reference does not step at {step_time:g} s")
    changes = np.flatnonzero(r[start + 1 :] != after)
    end = start + 1 + int(changes[0]) if changes.size else t.size
    window_t = t[start:end] - t[start]
    normalised = (y[start:end] - before) / size
    tail = max(1, round(STEADY_FRACTION * normalised.size))
    outside = np.flatnonzero(np.abs(normalised - 1.0) > SETTLING_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == normalised.size - 1:
        settling = math.nan
    else:
        settling = float(window_t[outside[-1] + 1])
    rise_start = _first(normalised >= 0.1, window_t)
    rise_end = _first(normalised >= 0.9, window_t)
    over_stepinfo, under_stepinfo = _stepinfo_excursions(y[start:end])
    return StepMetrics(
        step_time=float(t[start]),
        step_size=float(size),
        steady_state_error=float(abs(np.mean(y[end - tail : end]) - after) / abs(size) * 100.0),
        overshoot=float(max(0.0, np.max(normalised) - 1.0) * 100.0),
        undershoot=float(max(0.0, -np.min(normalised)) * 100.0),
        rise_time=rise_end - rise_start,
        settling_time=settling,
        time_constant=_first(normalised >= 1.0 - math.exp(-1.0), window_t),
        overshoot_stepinfo=over_stepinfo,
        undershoot_stepinfo=under_stepinfo,
    )


def _stepinfo_excursions(window: NDArray[np.float64]) -> tuple[float, float]:
    """Over- and undershoot [%] as ``stepinfo(y, t)`` gives them for response data.

    From its default initial value 0 to the final value, the window's last sample: the
    excursion beyond the final value and the one below the initial value, each as a
    share of ``|final - initial|``; NaN for a final value of 0 (within 1e-6 of the
    window's largest magnitude).
    """
    final = float(window[-1])
    if abs(final) <= 1e-6 * float(np.max(np.abs(window))):
        return math.nan, math.nan  # a final value of 0 (to rounding): stepinfo has no share
    normalised = window / final
    return (
        float(max(0.0, np.max(normalised) - 1.0) * 100.0),
        float(max(0.0, -np.min(normalised)) * 100.0),
    )


def rmse(response: ArrayLike, reference: ArrayLike, where: ArrayLike | None = None) -> float:
    """Root-mean-square error ``sqrt(mean((y - r)^2))`` over a run (units of y).

    ``where`` (booleans, shape like ``response``) restricts it to some samples; NaN if it
    selects none.
    """
    error = np.asarray(response, dtype=float) - np.asarray(reference, dtype=float)
    if where is not None:
        error = error[np.asarray(where, dtype=bool)]
        if error.size == 0:
            return math.nan
    return float(np.sqrt(np.mean(error**2)))


def saturation_time(
    raw_command: ArrayLike, sample_time: float, limit: float = VALVE_LIMIT
) -> float:
    """Time [s] during which at least one valve command is at or beyond its limit.

    Parameters
    ----------
    raw_command : array_like, shape (N, 2)
        Commands before clipping [-].
    sample_time : float
        [s]; each sample counts for one sample time.
    limit : float
        The valve limit [-].
    """
    commands = np.atleast_2d(np.asarray(raw_command, dtype=float))
    return float(np.count_nonzero(np.any(np.abs(commands) >= limit, axis=1)) * sample_time)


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
    c: plant.PlantConstants,
) -> NDArray[np.float64]:
    """:func:`smismo.plant.power_flows_at` at each sample, shape (N, 7) [W]."""
    out = np.empty((state.shape[0], len(POWER_FLOWS)))
    for i in range(state.shape[0]):
        flows = plant.power_flows_at(state[i], openings[i, 0], openings[i, 1], force[i], c)
        for j in range(len(POWER_FLOWS)):
            out[i, j] = flows[j]
    return out


def power_flows(
    system: SystemParameters,
    state: ArrayLike,
    openings: ArrayLike,
    external_force: ArrayLike,
    constants: plant.PlantConstants | None = None,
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

    Returns
    -------
    dict of str to ndarray, shape (N,)
        By the names of :data:`POWER_FLOWS`.
    """
    samples = _power_samples(
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(openings, dtype=np.float64),
        np.ascontiguousarray(external_force, dtype=np.float64),
        plant.plant_constants(system) if constants is None else constants,
    )
    return {name: samples[:, i] for i, name in enumerate(POWER_FLOWS)}


def energy_balance(
    system: SystemParameters,
    time: ArrayLike,
    state: ArrayLike,
    openings: ArrayLike,
    external_force: ArrayLike,
    constants: plant.PlantConstants | None = None,
) -> EnergyBalance:
    """The energy picture of a run (see :class:`EnergyBalance`), integrated over ``time``.

    ``constants``: as for :func:`power_flows`.
    """
    t = np.asarray(time, dtype=float)
    states = np.asarray(state, dtype=float)
    flows = power_flows(system, states, openings, external_force, constants)
    totals = {name: float(np.trapezoid(power, t)) for name, power in flows.items()}
    kinetic = 0.5 * system.load.mass * (states[-1, 1] ** 2 - states[0, 1] ** 2) if t.size else 0.0
    return EnergyBalance(**totals, kinetic_energy=float(kinetic))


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
) -> dict[str, EnergyBalance]:
    """The :class:`EnergyBalance` of the samples in each metering mode [J].

    Each interval between samples goes to the mode of its first sample, with the
    trapezoidal rule's both halves and its kinetic energy gained, so the modes' balances
    add up to :func:`energy_balance` of the run (to rounding) and each closes on its own.

    Parameters
    ----------
    system, time, state, openings, external_force, constants
        As for :func:`energy_balance`.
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
    flows = power_flows(system, states, openings, external_force, constants)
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
    state: NDArray[np.float64], openings: NDArray[np.float64], c: plant.PlantConstants
) -> NDArray[np.float64]:
    """:func:`smismo.plant.valve_flows` at each sample [m^3/s], shape (N, 2)."""
    out = np.empty((state.shape[0], 2))
    for i in range(state.shape[0]):
        q_p, q_r = plant.valve_flows(openings[i, 0], openings[i, 1], state[i, 2], state[i, 3], c)
        out[i, 0], out[i, 1] = q_p, q_r
    return out


def valve_flows(
    system: SystemParameters,
    state: ArrayLike,
    openings: ArrayLike,
    constants: plant.PlantConstants | None = None,
) -> NDArray[np.float64]:
    """Each valve's flow [m^3/s] at each sample, shape (N, 2).

    Q_p into the piston chamber, Q_r out of the rod chamber
    (:func:`smismo.plant.valve_flows` at the effective ``openings``).
    """
    return _valve_flow_samples(
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(openings, dtype=np.float64),
        plant.plant_constants(system) if constants is None else constants,
    )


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
) -> dict[str, float]:
    """The volumes [m^3] of :data:`LINE_VOLUMES` over a run (trapezoidal rule).

    Each valve's flow on its own (:func:`valve_flows`), by the line its opening connects
    its chamber to (the pump delivers what the chambers draw from the supply line less
    what they pass into it, where that is positive).
    """
    q = valve_flows(system, state, openings, constants)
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
