"""The compiled closed loop of a machine: several axes and their controllers on one supply.

Per controller sample every axis measures ``y = [v, p_p, p_r] + noise`` and runs its own
closed-loop sample (:mod:`smismo.simulation.loop`, the single run's); the accumulator's
pressure switch acts on the line's pressure at the sample; then the axes and the line
are advanced together over the sample with the commands and forces held, by classical
Runge-Kutta steps (as many as the fastest of the axes and the line asks for). The power
flows of :func:`smismo.plant.machine.machine_derivatives` are integrated with the
states, by the same steps, so the energy balance is the integrator's own.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import jit, jit_entry
from smismo.control.controller import ControllerArrays
from smismo.plant import PlantConstants
from smismo.plant.machine import machine_derivatives, machine_rate
from smismo.plant.supply import ACCUMULATOR, SupplyConstants
from smismo.simulation.kernel import all_finite
from smismo.simulation.loop import (
    LaneLaw,
    controller_input,
    controller_sample,
    schedule_law,
    substeps,
)

__all__ = [
    "AxisLoop",
    "MachineLog",
    "MachineScratch",
    "advance_machine",
    "log_end",
    "log_sample",
    "machine_scratch",
    "run_machine",
    "switch_pump",
]


class AxisLoop(NamedTuple):
    """One axis' controller quantities in the kernel (one lane, :mod:`smismo.simulation.loop`).

    ``law`` the matrices in use; ``z`` (n_z, 1) the state, from its start; ``z_next``
    (n_z, 1), ``w`` (5, 1), ``u`` and ``raw`` (2, 1) scratch space; ``position`` (1,).
    """

    law: LaneLaw
    z: NDArray[np.float64]
    z_next: NDArray[np.float64]
    w: NDArray[np.float64]
    u: NDArray[np.float64]
    raw: NDArray[np.float64]
    position: NDArray[np.float64]


class MachineLog(NamedTuple):
    """What a machine's run records at every sample ``k`` (SI units).

    Attributes
    ----------
    states : ndarray, shape (N, K, n)
        Each axis' plant state.
    commands, raw : ndarray, shape (N, K, 2)
        Each axis' applied (clipped) and unclipped commands.
    line : ndarray, shape (K, 4)
        The line's ``[p_s, eps, p_ls, charging]``.
    axis_energy : ndarray, shape (N, K + 1, 12)
        Each axis' :data:`~smismo.plant.POWER_FLOWS` integrated from the start to each
        sample instant [J].
    machine_energy : ndarray, shape (K + 1, 3)
        :data:`~smismo.plant.machine.MACHINE_FLOWS` integrated likewise [J].
    """

    states: NDArray[np.float64]
    commands: NDArray[np.float64]
    raw: NDArray[np.float64]
    line: NDArray[np.float64]
    axis_energy: NDArray[np.float64]
    machine_energy: NDArray[np.float64]


class MachineScratch(NamedTuple):
    """The machine's Runge-Kutta work space and its energy so far (:func:`machine_scratch`).

    ``k_axes`` (4, N, n), ``k_line`` (4, 3), ``k_power`` (4, N, 12) and ``k_machine``
    (4, 3): each stage's derivatives and power flows, first index the stage (no views
    in the loop); ``trial_axes`` (N, n) and ``trial_line`` (3,): the stages' states;
    ``energy`` (N, 12) and ``machine`` (3,): the power flows integrated so far [J].
    """

    k_axes: NDArray[np.float64]
    k_line: NDArray[np.float64]
    k_power: NDArray[np.float64]
    k_machine: NDArray[np.float64]
    trial_axes: NDArray[np.float64]
    trial_line: NDArray[np.float64]
    energy: NDArray[np.float64]
    machine: NDArray[np.float64]


def machine_scratch(count: int, width: int) -> MachineScratch:
    """:class:`MachineScratch` for ``count`` axes of ``width`` states, the energy zero."""
    return MachineScratch(
        np.empty((4, count, width)), np.empty((4, 3)), np.empty((4, count, 12)),
        np.empty((4, 3)), np.empty((count, width)), np.empty(3), np.zeros((count, 12)),
        np.zeros(3),
    )  # fmt: skip


@jit
def advance_machine(
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    commands: NDArray[np.float64],
    forces: NDArray[np.float64],
    k: int,
    constants: tuple[PlantConstants, ...],
    s: SupplyConstants,
    planned: float,
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    scratch: MachineScratch,
) -> None:
    """Advance the axes and the line over sample ``k`` with the commands and forces held.

    ``axes`` (N, n) and ``line`` (4,) in place; ``forces`` (N, K); ``planned`` the
    pressure-compensated pump's set point [Pa] (NaN: the supply pressure). As many
    Runge-Kutta steps as the fastest of the axes and the line asks for
    (:func:`~smismo.plant.machine.machine_rate`), the power flows integrated with them
    into ``scratch.energy`` and ``scratch.machine``; the accumulator's pump as
    :func:`switch_pump` set it at the sample's start.
    """
    count, n = axes.shape
    k_axes, k_line, k_power, k_machine = (
        scratch.k_axes, scratch.k_line, scratch.k_power, scratch.k_machine,
    )  # fmt: skip
    trial_axes, trial_line = scratch.trial_axes, scratch.trial_line
    energy, machine = scratch.energy, scratch.machine
    rate = machine_rate(axes, line, commands, constants, s)
    steps = substeps(rate, sample_time, step_limit, max_substeps)
    h = sample_time / steps
    for _ in range(steps):
        for stage in range(4):
            if stage == 0:
                for a in range(count):
                    for i in range(n):
                        trial_axes[a, i] = axes[a, i]
                for i in range(3):
                    trial_line[i] = line[i]
            else:
                share = h if stage == 3 else 0.5 * h
                for a in range(count):
                    for i in range(n):
                        trial_axes[a, i] = axes[a, i] + share * k_axes[stage - 1, a, i]
                for i in range(3):
                    trial_line[i] = line[i] + share * k_line[stage - 1, i]
            machine_derivatives(
                trial_axes, trial_line, line[3], commands, forces, k, constants, s, planned,
                stage, k_axes, k_line, k_power, k_machine,
            )  # fmt: skip
        for a in range(count):
            for i in range(n):
                axes[a, i] += h / 6.0 * (
                    k_axes[0, a, i] + 2.0 * k_axes[1, a, i] + 2.0 * k_axes[2, a, i]
                    + k_axes[3, a, i]
                )  # fmt: skip
            for i in range(12):
                energy[a, i] += h / 6.0 * (
                    k_power[0, a, i] + 2.0 * k_power[1, a, i] + 2.0 * k_power[2, a, i]
                    + k_power[3, a, i]
                )  # fmt: skip
        for i in range(3):
            line[i] += (
                h / 6.0 * (k_line[0, i] + 2.0 * k_line[1, i] + 2.0 * k_line[2, i] + k_line[3, i])
            )
            machine[i] += h / 6.0 * (
                k_machine[0, i] + 2.0 * k_machine[1, i] + 2.0 * k_machine[2, i]
                + k_machine[3, i]
            )  # fmt: skip


@jit
def switch_pump(line: NDArray[np.float64], s: SupplyConstants) -> None:
    """The accumulator's pressure switch, read at the start of a sample: ``line[3]``."""
    if s.kind == ACCUMULATOR:
        if line[0] < s.cut_in_pressure:
            line[3] = 1.0
        elif line[0] > s.cut_out_pressure:
            line[3] = 0.0


@jit
def log_sample(
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    scratch: MachineScratch,
    k: int,
    log: MachineLog,
) -> None:
    """Record the machine's states and energies at the start of sample ``k``."""
    for i in range(4):
        log.line[k, i] = line[i]
    for a in range(axes.shape[0]):
        for i in range(axes.shape[1]):
            log.states[a, k, i] = axes[a, i]
        for i in range(12):
            log.axis_energy[a, k, i] = scratch.energy[a, i]
    for i in range(3):
        log.machine_energy[k, i] = scratch.machine[i]


@jit
def log_end(scratch: MachineScratch, samples: int, log: MachineLog) -> None:
    """Record the energies at the end of the last sample (index ``samples``)."""
    for a in range(scratch.energy.shape[0]):
        for i in range(12):
            log.axis_energy[a, samples, i] = scratch.energy[a, i]
    for i in range(3):
        log.machine_energy[samples, i] = scratch.machine[i]


@jit_entry
def run_machine(
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    constants: tuple[PlantConstants, ...],
    s: SupplyConstants,
    controllers: tuple[ControllerArrays, ...],
    loops: tuple[AxisLoop, ...],
    limits: NDArray[np.float64],
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    planned: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    scratch: MachineScratch,
    log: MachineLog,
) -> int:
    """Run the machine's closed loop for ``forces.shape[1]`` samples.

    ``axes`` (N, n) and ``line`` (4,) are the start, advanced in place; ``references``
    (N, K, 2), ``forces`` (N, K), ``noise`` (N, K, 3) per axis; ``planned`` (K,) the
    pressure-compensated pump's set point [Pa] per sample (NaN: the supply pressure);
    ``scratch`` from :func:`machine_scratch`. Each sample: the axes' controllers, then
    :func:`advance_machine`. Returns the samples completed: K, or fewer where the state
    stopped being finite.
    """
    count = axes.shape[0]
    samples = forces.shape[1]
    commands = np.zeros((count, 2))
    for a in range(count):
        schedule_law(controllers[a], loops[a].position, loops[a].law)
    for k in range(samples):
        if not (all_finite(axes.ravel()) and all_finite(line)):
            return k
        switch_pump(line, s)
        log_sample(axes, line, scratch, k, log)
        for a in range(count):
            controller, loop = controllers[a], loops[a]
            controller_input(
                controller, axes[a, 1] + noise[a, k, 0], axes[a, 2] + noise[a, k, 1],
                axes[a, 3] + noise[a, k, 2], references[a, k, 0], references[a, k, 1],
                loop.w, 0,
            )  # fmt: skip
            if controller.schedule.shape[0] > 1:
                loop.position[0] = axes[a, 0]
                schedule_law(controller, loop.position, loop.law)
            controller_sample(
                loop.law, controller.command_offset, limits[a], loop.z, loop.w, loop.u,
                loop.raw, loop.z_next, 1,
            )  # fmt: skip
            for j in range(2):
                commands[a, j] = loop.u[j, 0]
                log.commands[a, k, j] = loop.u[j, 0]
                log.raw[a, k, j] = loop.raw[j, 0]
        advance_machine(
            axes, line, commands, forces, k, constants, s, planned[k], sample_time,
            step_limit, max_substeps, scratch,
        )  # fmt: skip
    log_end(scratch, samples, log)
    completed: int = samples
    return completed
