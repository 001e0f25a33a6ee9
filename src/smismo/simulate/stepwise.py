"""The step-by-step closed loop, for controllers that are not a linear realisation.

A predictive controller solves an optimisation problem at every sample, in Python (OSQP);
this loop calls it once per sample and advances the plant with the compiled kernel's own
:func:`~smismo.simulate.kernel.plant_step` (the same physics, the same Runge-Kutta steps)
or the linear model's zero-order-hold transition. It has the arguments and the outputs of
:func:`~smismo.simulate.kernel.run_closed_loop`, and records each controller step's wall
time.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smismo.control.mpc import PredictiveSession
from smismo.plant import PlantConstants
from smismo.simulate.kernel import plant_step

__all__ = ["run_stepwise"]


def run_stepwise(
    session: PredictiveSession,
    initial_state: NDArray[np.float64],
    c: PlantConstants,
    linear: bool,
    transition: NDArray[np.float64],
    input_matrix: NDArray[np.float64],
    linear_offset: NDArray[np.float64],
    linear_inputs: NDArray[np.float64],
    initial_controller: NDArray[np.float64],
    references: NDArray[np.float64],
    forces: NDArray[np.float64],
    noise: NDArray[np.float64],
    sample_time: float,
    step_limit: float,
    max_substeps: int,
    states_out: NDArray[np.float64],
    commands_out: NDArray[np.float64],
    raw_out: NDArray[np.float64],
    controller_out: NDArray[np.float64],
    inputs_out: NDArray[np.float64],
    step_times_out: NDArray[np.float64],
) -> int:
    """Run the closed loop sample by sample; see ``run_closed_loop`` for the arguments.

    ``step_times_out`` (N,) receives each controller step's wall time [s]. Returns the
    number of samples completed (fewer than N if the state stopped being finite).
    """
    x = initial_state.copy()
    z = initial_controller.copy()
    scratch = [np.empty_like(x) for _ in range(5)]
    controller = session.controller
    for k in range(references.shape[0]):
        if not np.all(np.isfinite(x)):
            return k
        states_out[k] = x + (linear_offset if linear else 0.0)
        measured = states_out[k, 1:4] + noise[k]
        inputs_out[k, :3] = measured - controller.measurement_offset
        inputs_out[k, 3:] = references[k] - controller.reference_offset
        controller_out[k] = z
        count = len(session.step_times)
        commands_out[k], raw_out[k], z = session.step(z, measured, references[k])
        step_times_out[k] = session.step_times[count]
        if linear:
            deviation = np.array(
                [
                    commands_out[k, 0] - linear_inputs[0],
                    commands_out[k, 1] - linear_inputs[1],
                    forces[k] - linear_inputs[2],
                ]
            )
            x = transition @ x + input_matrix @ deviation
        elif math.isfinite(float(commands_out[k].sum())):
            plant_step(
                x, commands_out[k].copy(), float(forces[k]), c, sample_time, step_limit,
                max_substeps, *scratch,
            )  # fmt: skip
        else:
            return k
    return int(references.shape[0])
