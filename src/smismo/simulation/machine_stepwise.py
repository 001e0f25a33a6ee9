"""A machine's closed loop sample by sample, for axes whose controllers are not linear.

A metered controller switches its laws in Python (:mod:`smismo.control.metered`), an
exported controller runs its C: their sessions' samples
(:meth:`~smismo.control.controller.ControllerSession.step`) run here, once per axis and
sample, and the machine advances by the compiled kernel's own
:func:`~smismo.simulation.machine_kernel.advance_machine` (the same physics, the same
Runge-Kutta steps, the same energy), as the single run's step-by-step path does
(:mod:`smismo.simulation.stepwise`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from smismo._jit import bound_entry
from smismo.control.controller import ControllerSession
from smismo.plant import PlantConstants
from smismo.plant.supply import SupplyConstants
from smismo.simulation.machine_kernel import (
    MachineLog,
    MachineScratch,
    advance_machine,
    log_end,
    log_sample,
    switch_pump,
)

__all__ = ["run_machine_stepwise"]


def run_machine_stepwise(
    sessions: Sequence[ControllerSession],
    starts: Sequence[NDArray[np.float64]],
    axes: NDArray[np.float64],
    line: NDArray[np.float64],
    constants: tuple[PlantConstants, ...],
    s: SupplyConstants,
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    planned: NDArray[np.float64],
    timing: tuple[float, float, int],
    scratch: MachineScratch,
    log: MachineLog,
) -> int:
    """Run the machine sample by sample (module notes).

    As :func:`~smismo.simulation.machine_kernel.run_machine`, with each axis' session and
    its controller state at the start (``starts``) in place of the arrays, and
    ``timing`` = ``(sample_time, step_limit, max_substeps)``. Returns the samples
    completed (fewer than K where a state or a command stopped being finite).
    """
    sample_time, step_limit, max_substeps = timing
    count = axes.shape[0]
    samples = forces.shape[1]
    commands = np.zeros((count, 2))
    states = [np.array(start, dtype=np.float64) for start in starts]
    advance = bound_entry(
        advance_machine, axes, line, commands, forces, 0, constants, s, 0.0, sample_time,
        step_limit, max_substeps, scratch,
    )  # fmt: skip
    record = bound_entry(log_sample, axes, line, scratch, 0, log)
    switch = bound_entry(switch_pump, line, s)
    for k in range(samples):
        if not (np.isfinite(axes).all() and np.isfinite(line).all()):
            return k
        switch(line, s)
        record(axes, line, scratch, k, log)
        for a, session in enumerate(sessions):
            measured = axes[a, 1:4] + noise[a, k]
            sample = session.step(states[a], measured, references[a, k],
                                  position=float(axes[a, 0]))  # fmt: skip
            states[a] = sample.state
            commands[a] = sample.command
            log.commands[a, k] = sample.command
            log.raw[a, k] = sample.raw
        if not math.isfinite(float(commands.sum())):
            return k
        advance(axes, line, commands, forces, k, constants, s, float(planned[k]), sample_time,
                step_limit, max_substeps, scratch)  # fmt: skip
    log_end(scratch, samples, log)
    return int(samples)
