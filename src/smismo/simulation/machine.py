"""A machine: several SMISMO axes, each with its own controller and duty, on one supply.

:func:`simulate_machine` runs the axes' closed loops together, the line's pressure set by
the supply (:class:`smismo.supply.Supply`, docs: *Supplies*): linear laws on the
compiled kernel of :mod:`smismo.simulation.machine_kernel`, any other kind (a metered
controller's modes) sample by sample (:mod:`smismo.simulation.machine_stepwise`) on the
same physics. Each axis starts, as a single run
does, from the steady state of its scenario's first references and load at the supply
pressure; the line starts there too, its pump's displacement delivering what the axes
draw, so the first samples are the line settling to its own pressure (a load-sensing
pump's margin over the load, say).

The energy of the run, from the pump's shaft to each axis' work, is the integral of the
power flows by the integrator's own steps (:class:`MachineEnergy`); what the balance leaves
over is the integration's error.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smismo._jit import compile_shared
from smismo.control.controller import Controller
from smismo.control.metered import MeteredSession
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError
from smismo.params import SystemParameters
from smismo.plant import POWER_FLOWS
from smismo.plant.machine import MACHINE_FLOWS, axis_draw, line_fastest_rate
from smismo.plant.supply import CONSTANT, SupplyConstants, stored_energy, supply_constants
from smismo.scenario import Scenario
from smismo.simulation.kernel import MAX_ORDER
from smismo.simulation.loop import lane_law
from smismo.simulation.machine_kernel import AxisLoop, MachineLog, machine_scratch, run_machine
from smismo.simulation.machine_stepwise import run_machine_stepwise
from smismo.simulation.result import MachineEnergy, SimulationResult, metered_signals
from smismo.simulation.setup import STEP_LIMIT, RunStart, run_start, substep_bound
from smismo.supply import Supply

__all__ = ["MachineAxis", "MachineResult", "simulate_machine"]


@dataclass(frozen=True, slots=True)
class MachineAxis:
    """One axis of a machine: its system, its controller and its duty.

    Attributes
    ----------
    name : str
        What the axis is called (``boom``, ``arm``).
    system : SystemParameters
        Its cylinder, valves, fluid and load; the machine's supply replaces its own.
    controller : Controller
        At the scenario's sample time: a linear one (:func:`smismo.build_controller`) runs
        in the compiled loop; a machine with any other kind (a metered controller,
        :func:`smismo.build_metered`) runs sample by sample.
    scenario : Scenario
        Its references, load and mounting; every axis' has the same sample time and length.
    seed : int or tuple of int, optional
        Its noise seed (as for :func:`smismo.simulate`); the scenario's by default.
    """

    name: str
    system: SystemParameters
    controller: Controller
    scenario: Scenario
    seed: int | tuple[int, ...] | None = None


@dataclass(frozen=True, slots=True)
class MachineResult:
    """A machine's run (SI units).

    Attributes
    ----------
    supply : Supply
    axes : dict of str to SimulationResult
        Each axis' run, as :func:`smismo.simulate` gives it (its ``estimate`` NaN: the
        kernel does not record the controllers' states).
    line : ndarray, shape (K, 4)
        The line's ``[p_s, eps, p_ls, charging]`` at each sample (the constant source's
        pressure for ``kind = "constant"``).
    energy : MachineEnergy
        Over the completed samples.
    flows : ndarray, shape (K + 1, 3)
        :data:`~smismo.plant.machine.MACHINE_FLOWS` integrated from the start to each
        sample instant [J] (NaN past a run's end; on the constant source, what the axes
        drew).
    """

    supply: Supply
    axes: dict[str, SimulationResult]
    line: NDArray[np.float64]
    energy: MachineEnergy
    flows: NDArray[np.float64]

    @property
    def supply_pressure(self) -> NDArray[np.float64]:
        """The line's gauge pressure at each sample [Pa]."""
        return self.line[:, 0]

    @property
    def line_status(self) -> str:
        """``ok``, or ``cavitation`` where the line's pressure fell below cavitation.

        The fluid's cavitation pressure; the line has no law below it, so such a run is
        outside the model.
        """
        system = next(iter(self.axes.values())).system
        floor = system.model.cavitation_pressure - system.fluid.atmospheric_pressure
        lowest = np.nanmin(self.supply_pressure) if np.isfinite(self.supply_pressure).any() else 0.0
        return "cavitation" if lowest < floor else "ok"

    @property
    def time(self) -> NDArray[np.float64]:
        """Each sample's time [s]."""
        return next(iter(self.axes.values())).time

    def mean_power(self, flow: str = "shaft") -> NDArray[np.float64]:
        """A flow of :data:`~smismo.plant.machine.MACHINE_FLOWS` over each sample [W].

        Its energy over the sample divided by the sample time (NaN past a run's end).
        """
        column = MACHINE_FLOWS.index(flow)
        step = next(iter(self.axes.values())).scenario.sample_time
        power: NDArray[np.float64] = np.diff(self.flows[:, column]) / step
        return power


def _checked(axes: Sequence[MachineAxis]) -> None:
    if not axes:
        raise ParameterError("a machine needs at least one axis")
    names = [axis.name for axis in axes]
    if len(set(names)) != len(names):
        raise ParameterError(f"axis names must differ: {', '.join(names)}")
    first = axes[0].scenario
    for axis in axes:
        scenario = axis.scenario
        if isinstance(axis.controller, Realisation) and axis.controller.order > MAX_ORDER:
            raise ParameterError(
                f"axis {axis.name}: controller order {axis.controller.order} is out of "
                f"range: allowed 0 to {MAX_ORDER}"
            )
        if scenario.axis.active:
            raise ParameterError(
                f"axis {axis.name}: a machine's axes run without axis effects (delays, "
                f"dead band); scenario {scenario.name} has them"
            )
        if (scenario.sample_time, scenario.samples) != (first.sample_time, first.samples):
            raise ParameterError(
                f"axis {axis.name}: every axis needs the same sample time and length "
                f"({first.sample_time:g} s, {first.samples} samples; {scenario.name} has "
                f"{scenario.sample_time:g} s, {scenario.samples})"
            )
        if axis.system.model.spool_dynamics != axes[0].system.model.spool_dynamics:
            raise ParameterError("every axis needs the same model.spool_dynamics")


def _checked_plan(
    planned: NDArray[np.float64] | None, supply: Supply, samples: int
) -> NDArray[np.float64]:
    """The set points, checked: one per sample, within the tank and relief pressures."""
    if planned is None:
        return np.full(samples, math.nan)
    if supply.kind != "pressure-compensated":
        raise ParameterError(
            f"planned: a set point plan is for supply.kind = pressure-compensated, "
            f"not {supply.kind}"
        )
    plan = np.ascontiguousarray(planned, dtype=np.float64)
    if plan.shape != (samples,):
        raise ParameterError(f"planned has shape {plan.shape}: allowed ({samples},)")
    given = plan[~np.isnan(plan)]
    low, high = supply.tank_pressure, supply.relief_pressure
    if given.size and not (np.all(given > low) and np.all(given < high)):
        raise ParameterError(
            f"planned: set points from {given.min():g} to {given.max():g} Pa are out of "
            f"range: allowed ({low:g}, {high:g}) Pa (the tank and relief pressures), or NaN"
        )
    return plan


def _loop(controller: Realisation, start: NDArray[np.float64], position: float) -> AxisLoop:
    order = controller.order
    z = np.ascontiguousarray(start, dtype=np.float64).reshape(order, 1).copy()
    return AxisLoop(
        law=lane_law(order, 1), z=z, z_next=np.empty((order, 1)), w=np.empty((5, 1)),
        u=np.empty((2, 1)), raw=np.empty((2, 1)), position=np.array([position]),
    )  # fmt: skip


def simulate_machine(
    axes: Sequence[MachineAxis],
    supply: Supply,
    *,
    planned: NDArray[np.float64] | None = None,
    step_limit: float = STEP_LIMIT,
) -> MachineResult:
    """Run the axes' closed loops together on one supply (module notes).

    Parameters
    ----------
    axes : sequence of MachineAxis
        Without axis effects, all at one sample time and length.
    supply : Supply
        The machine's supply; each axis' system takes it instead of its own.
    planned : ndarray, shape (K,), optional
        The pressure-compensated pump's set point at each sample [Pa] (a planner's);
        NaN or None: the supply pressure.
    step_limit : float
        As for :func:`smismo.simulate`.

    Returns
    -------
    MachineResult
    """
    _checked(axes)
    if not 0.0 < step_limit <= 2.5:
        raise ParameterError(f"step_limit = {step_limit:g} is out of range: allowed (0, 2.5]")
    scenario = axes[0].scenario
    samples = scenario.samples
    planned = _checked_plan(planned, supply, samples)
    systems = [dataclasses.replace(axis.system, supply=supply) for axis in axes]
    begins = [
        run_start(system, axis.controller, axis.scenario)
        for system, axis in zip(systems, axes, strict=True)
    ]
    realisations = [axis.controller for axis in axes if isinstance(axis.controller, Realisation)]
    constants = tuple(begin.constants for begin in begins)
    s = supply_constants(supply, systems[0].fluid.atmospheric_pressure)
    states = np.ascontiguousarray(np.stack([begin.start.state() for begin in begins]))
    line = _line_start(states, begins, supply)
    chosen = [axis.scenario.seed if axis.seed is None else axis.seed for axis in axes]
    noise = np.stack([
        axis.scenario.noise(begin.noise_scale, seed)
        for axis, begin, seed in zip(axes, begins, chosen, strict=True)
    ])  # fmt: skip
    count, width = states.shape
    log = MachineLog(
        states=np.full((count, samples, width), np.nan),
        commands=np.full((count, samples, 2), np.nan),
        raw=np.full((count, samples, 2), np.nan),
        line=np.full((samples, 4), np.nan),
        axis_energy=np.full((count, samples + 1, 12), np.nan),
        machine_energy=np.full((samples + 1, 3), np.nan),
    )
    line_bound = math.ceil(scenario.sample_time * line_fastest_rate(s, constants) / step_limit)
    max_substeps = max(
        line_bound,
        *(
            substep_bound(begin.system, scenario.sample_time, step_limit, begin.constants)
            for begin in begins
        ),
    )
    references = np.ascontiguousarray(np.stack([axis.scenario.references() for axis in axes]))
    forces = np.ascontiguousarray(np.stack([axis.scenario.forces() for axis in axes]))
    noise = np.ascontiguousarray(noise)
    scratch = machine_scratch(count, width)
    timing = (scenario.sample_time, float(step_limit), max_substeps)
    records: list[dict[str, NDArray[np.float64]] | None] = [None] * count
    if len(realisations) == count:  # every law linear: the compiled loop
        arguments = (
            states, line, constants, s, tuple(c.arrays() for c in realisations),
            tuple(_loop(c, b.controller_state, b.start.position)
                  for c, b in zip(realisations, begins, strict=True)),
            np.array([begin.limit for begin in begins]), references, forces, noise, planned,
            *timing, scratch, log,
        )  # fmt: skip
        compile_shared(run_machine, *arguments)
        completed = run_machine(*arguments)
    else:
        sessions = [
            axis.controller.session(begin.limit) for axis, begin in zip(axes, begins, strict=True)
        ]
        starts = [begin.controller_state for begin in begins]
        completed = run_machine_stepwise(
            sessions, starts, states, line, constants, s, references, forces, noise, planned,
            timing, scratch, log,
        )  # fmt: skip
        records = [
            session.record() if isinstance(session, MeteredSession) else None
            for session in sessions
        ]
    # the balance to the run's end, or to the last sample's start where it diverged
    end = (states, line, samples) if completed == samples else (
        log.states[:, max(completed - 1, 0)], log.line[max(completed - 1, 0)],
        max(completed - 1, 0),
    )  # fmt: skip
    masses = [begin.system.load.mass for begin in begins]
    energy = _energy([axis.name for axis in axes], masses, log, end, s)
    shared = _Shared(log, completed, energy, supply.dynamic)
    results = {
        axis.name: _axis_result(axis, begin, shared, a, noise[a], seed, records[a])
        for a, (axis, begin, seed) in enumerate(zip(axes, begins, chosen, strict=True))
    }
    return MachineResult(
        supply=supply, axes=results, line=log.line, energy=energy, flows=log.machine_energy
    )


def _line_start(
    states: NDArray[np.float64], begins: list[RunStart], supply: Supply
) -> NDArray[np.float64]:
    """The line at the start: at the supply pressure, the pump delivering the axes' draw."""
    p_s = supply.supply_pressure
    demand, load = 0.0, supply.tank_pressure
    for state, begin in zip(states, begins, strict=True):
        start = begin.start
        drawn, pressure = axis_draw(
            start.piston_opening, start.rod_opening, state[2], state[3], p_s, begin.constants
        )
        demand += drawn
        load = max(load, pressure)
    displacement = min(max(demand / (supply.volumetric_efficiency * supply.pump_flow), 0.0), 1.0)
    return np.array([p_s, displacement, load, 0.0])


@dataclass(frozen=True, slots=True)
class _Shared:
    """What every axis' result of a machine's run shares."""

    log: MachineLog
    completed: int
    energy: MachineEnergy
    dynamic: bool


def _axis_result(
    axis: MachineAxis,
    begin: RunStart,
    shared: _Shared,
    index: int,
    noise: NDArray[np.float64],
    seed: int | tuple[int, ...],
    record: dict[str, NDArray[np.float64]] | None,
) -> SimulationResult:
    """Axis ``index``'s run; ``record``: a metered session's modes, references, estimates."""
    scenario, controller, log = axis.scenario, axis.controller, shared.log
    states = log.states[index]
    reference, mode = scenario.references(), None
    estimate = np.full((scenario.samples, 3), np.nan)
    if record is not None:
        estimate, reference, mode = metered_signals(record, reference, shared.completed)
    return SimulationResult(
        system=begin.system,
        scenario=scenario,
        controller=controller.name,
        anti_windup=controller.anti_windup,
        estimates=controller.estimates,
        plant="nonlinear",
        seed=seed,
        time=scenario.time(),
        state=states,
        command=log.commands[index],
        raw_command=log.raw[index],
        reference=reference,
        external_force=scenario.forces(),
        measurement=states[:, 1:4] + noise,
        estimate=estimate,
        completed=int(shared.completed),
        unreachable=begin.unreachable,
        mode=mode,
        supply_pressure=log.line[:, 0] if shared.dynamic else None,
        supply_energy=shared.energy if shared.dynamic else None,
    )


def _energy(
    names: Sequence[str],
    masses: Sequence[float],
    log: MachineLog,
    end: tuple[NDArray[np.float64], NDArray[np.float64], int],
    s: SupplyConstants,
) -> MachineEnergy:
    """The balance up to the instant ``end``.

    ``end``: the axes' and the line's states at that instant and its index in the log.
    """
    end_axes, end_line, at = end
    shaft, hydraulic, relief = (float(v) for v in log.machine_energy[at])
    drawn, residuals = {}, {}
    for a, (name, mass) in enumerate(zip(names, masses, strict=True)):
        flows = dict(zip(POWER_FLOWS, log.axis_energy[a, at], strict=True))
        drawn[name] = float(flows["pump"] - flows["supply_return"])
        delivered = drawn[name] - flows["tank_return"] + flows["tank_supply"]
        used = sum(flows[key] for key in POWER_FLOWS if key not in _LINES)
        kinetic = 0.5 * mass * (end_axes[a, 1] ** 2 - log.states[a, 0, 1] ** 2)
        residuals[name] = float(delivered - used - kinetic)
    if s.kind == CONSTANT:  # an ideal source: no line of its own
        stored = 0.0
    else:
        stored = stored_energy(float(end_line[0]), s) - stored_energy(float(log.line[0, 0]), s)
    return MachineEnergy(
        shaft=shaft, pump_loss=shaft - hydraulic, hydraulic=hydraulic, relief_loss=relief,
        stored=stored, axes=drawn, axis_residuals=residuals,
    )  # fmt: skip


_LINES = ("pump", "supply_return", "tank_return", "tank_supply")
"""The power flows between an axis and its lines (the rest is what the axis does with it)."""
