"""The step-by-step closed loop, for controllers that are not a linear realisation.

A metered controller switches its laws in Python (:mod:`smismo.control.metered`); an
exported controller runs its compiled C (:mod:`smismo.export.in_the_loop`); a predictive
controller's session runs here too when called directly (:func:`simulate` runs it on the
compiled loop of :mod:`smismo.simulation.predictive`, the same samples). This loop
runs the session's closed-loop sample
(:meth:`~smismo.control.controller.ControllerSession.step`) once per sample and advances the
plant with the compiled kernel's own :func:`~smismo.simulation.kernel.plant_step` (the same
physics, the same Runge-Kutta steps) or the linear model's zero-order-hold transition. It
takes the arguments of :func:`~smismo.simulation.kernel.run_closed_loop` with a session in
place of the controller's arrays, fills the same :class:`~smismo.simulation.kernel.RunLog`,
and records each controller step's wall time (a predictive session's own measure of its
solve, else the whole call).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smismo._jit import bound_entry
from smismo.control.controller import ControllerSession
from smismo.plant import PlantConstants
from smismo.simulation.axis import sense
from smismo.simulation.kernel import (
    AxisRun,
    LinearPlant,
    RunLog,
    all_finite,
    axis_step,
    plant_step,
)

__all__ = ["PROGRESS_PERIOD", "LoopInputs", "run_stepwise"]

PROGRESS_PERIOD = 0.25
"""How often a long run reports its progress [s]."""


class LoopInputs(NamedTuple):
    """What a closed loop run sample by sample is given (SI units), by name.

    Attributes
    ----------
    initial_state : NDArray[np.float64]
        The plant's state at t = 0 (the linear model's deviation with ``linear``).
    constants : PlantConstants
    linear : bool
        The linear model (``model``) instead of the nonlinear plant.
    model : LinearPlant
    initial_controller : NDArray[np.float64]
        The controller's state at t = 0.
    references, forces, noise : NDArray[np.float64]
        ``(N, 2)`` references, ``(N,)`` external force [N], ``(N, 3)`` measurement noise.
    sample_time, step_limit : float
        The controller's sample time [s]; the plant's step limit (local rate times step).
    max_substeps : int
        Plant steps per sample at most.
    log : RunLog
        Filled in with the run.
    step_times : NDArray[np.float64]
        ``(N,)``, receives each sample's controller time [s].
    axis : AxisRun
        The run's axis effects (``on`` false for none).
    progress : callable, optional
        Called with the samples done every :data:`PROGRESS_PERIOD` seconds.
    """

    initial_state: NDArray[np.float64]
    constants: PlantConstants
    linear: bool
    model: LinearPlant
    initial_controller: NDArray[np.float64]
    references: NDArray[np.float64]
    forces: NDArray[np.float64]
    noise: NDArray[np.float64]
    sample_time: float
    step_limit: float
    max_substeps: int
    log: RunLog
    step_times: NDArray[np.float64]
    axis: AxisRun
    progress: Callable[[int], None] | None = None


def run_stepwise(session: ControllerSession, inputs: LoopInputs) -> int:
    """Run the closed loop sample by sample, in Python (see :class:`LoopInputs`).

    With the axis on, the session reads the axis' sensors and the plant is advanced over
    the segments the delayed commands fall due in, as in the compiled kernel. Returns the
    number of samples completed (fewer than N if the state stopped being finite).
    """
    initial_state, c, linear, model, initial_controller = inputs[:5]
    references, forces, noise, sample_time, step_limit, max_substeps = inputs[5:11]
    log, step_times_out, axis, progress = inputs[11:]
    shown = time.perf_counter()
    own_times: list[float] | None = getattr(session, "step_times", None)
    x = np.array(initial_state, dtype=np.float64)  # the types the compiled calls are bound to
    z = initial_controller.copy()
    scratch = [np.empty_like(x) for _ in range(5)]
    on = axis is not None and axis.on
    reading, valve = np.empty((4, 1)), np.empty(2)
    finite = bound_entry(all_finite, x)
    # the compiled plant steps without numba's dispatch on every call (_jit.bound_entry)
    step = plant_step
    if not linear and not on:
        step = bound_entry(plant_step, x, np.zeros(2), 0.0, c, sample_time, step_limit,
                           max_substeps, *scratch)  # fmt: skip
    for k in range(references.shape[0]):
        if not finite(x):
            return k
        log.states[k] = x + (model.offset if linear else 0.0)
        if axis is not None and on:
            now = axis.first + k + float(axis.offsets[k])
            s, e = log.states[k], noise[k]
            state = axis.state
            sense(
                axis.sensors, 0, state.lagged, state.previous, state.times, state.history,
                state.recorded, 0, now, s[0], s[1], s[2], s[3], e[0], e[1], e[2], reading,
            )  # fmt: skip
            axis.measured[k] = reading[:, 0]
            measured, position = reading[1:, 0].copy(), float(reading[0, 0])
        else:
            measured, position = log.states[k, 1:4] + noise[k], float(log.states[k, 0])
        log.controller[k] = z
        count = 0 if own_times is None else len(own_times)
        began = time.perf_counter()
        sample = session.step(z, measured, references[k], position=position)
        step_times_out[k] = time.perf_counter() - began
        if own_times is not None:  # the session's own measure of this step (it appends one)
            step_times_out[k] = own_times[count]
        log.inputs[k], log.commands[k], log.raw[k], z = (
            sample.input, sample.command, sample.raw, sample.state,
        )  # fmt: skip
        if linear:
            deviation = np.array(
                [
                    log.commands[k, 0] - model.operating_inputs[0],
                    log.commands[k, 1] - model.operating_inputs[1],
                    forces[k] - model.operating_inputs[2],
                ]
            )
            x = model.transition @ x + model.inputs @ deviation
        elif not math.isfinite(log.commands[k, 0] + log.commands[k, 1]):  # as their sum
            return k
        elif axis is not None and on:
            now = axis.first + k + float(axis.offsets[k])
            axis_step(
                x, log.commands[k].copy(), float(forces[k]), c, sample_time, step_limit,
                max_substeps, axis.state, axis.command_delay, axis.held, k, now,
                axis.first + k + 1 + float(axis.offsets[k + 1]), valve, *scratch,
            )  # fmt: skip
        else:
            step(
                x, log.commands[k].copy(), float(forces[k]), c, sample_time, step_limit,
                max_substeps, *scratch,
            )  # fmt: skip
        if progress is not None and time.perf_counter() - shown > PROGRESS_PERIOD:
            progress(k + 1)
            shown = time.perf_counter()
    log.end_state[:] = x
    log.end_controller[:] = z
    return int(references.shape[0])
