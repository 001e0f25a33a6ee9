"""Valve steps on the linear and on the nonlinear plant (thesis 5.3 and 6.1).

From an operating point one valve command is stepped, in one or several equal stages; the
nonlinear plant runs on the ``solve_ivp`` reference path, the linear model (4 states, so
the position follows too) with python-control's ``forced_response``. The gap between the
two at the end of each stage measures how far the linear model carries.

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import steady_state
>>> op = steady_state(SystemParameters(), openings=(0.5, 0.25), external_force=100e3)
>>> result = step_comparison(op, step=0.05, stages=3, stage_duration=1.0)
>>> result.deviations().shape
(3, 3)
"""

from __future__ import annotations

from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.errors import ParameterError
from smismo.linear import linearise
from smismo.openloop import (
    DEFAULT_SAMPLE_TIME,
    Trajectory,
    check_samples,
    simulate_open_loop,
)
from smismo.plant import INPUT_NAMES
from smismo.trim import OperatingPoint

__all__ = ["StepComparison", "step_comparison"]


@dataclass(frozen=True, slots=True)
class StepComparison:
    """Linear and nonlinear responses to the same valve steps.

    Attributes
    ----------
    operating_point : OperatingPoint
        Where both start and where the linear model is expanded.
    valve : str
        The stepped command, ``"x_vp"`` or ``"x_vr"``.
    stage_ends : ndarray, shape (K,)
        Time at the end of each stage [s].
    nonlinear : Trajectory
        The nonlinear run (states ``[x_p, v, p_p, p_r]``).
    linear_state : ndarray, shape (N, 4)
        The linear model's ``[x_p, v, p_p, p_r]``, absolute values (SI units).
    """

    operating_point: OperatingPoint
    valve: str
    stage_ends: NDArray[np.float64]
    nonlinear: Trajectory
    linear_state: NDArray[np.float64]

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times [s], shape (N,)."""
        return self.nonlinear.time

    def deviations(self) -> NDArray[np.float64]:
        """``|linear - nonlinear|`` of v [m/s], p_p [Pa] and p_r [Pa] at each stage end, (K, 3)."""
        index = np.searchsorted(self.time, self.stage_ends - 1e-9) - 1
        gap = np.abs(self.linear_state[index] - self.nonlinear.state[index, :4])
        return np.asarray(gap[:, 1:4])


def step_comparison(
    operating_point: OperatingPoint,
    *,
    valve: str = "x_vp",
    step: float = 0.01,
    stages: int = 1,
    stage_duration: float = 1.0,
    lead: float = 0.2,
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> StepComparison:
    """Step one valve command from an operating point, on both models.

    Parameters
    ----------
    operating_point : OperatingPoint
    valve : {"x_vp", "x_vr"}
        The command to step.
    step : float
        Total change of the command [-], reached in ``stages`` equal steps.
    stages : int
        Number of equal steps.
    stage_duration : float
        Time each stage is held [s].
    lead : float
        Time at the operating point before the first step [s].
    sample_time : float
        Output sample spacing [s].

    Returns
    -------
    StepComparison

    Raises
    ------
    ParameterError
        If the valve is unknown, the final command leaves [-1, 1], or a duration is not
        positive.
    """
    import control as ct

    if valve not in INPUT_NAMES:
        raise ParameterError(f"unknown valve {valve!r}: allowed {', '.join(INPUT_NAMES)}")
    if stages < 1:
        raise ParameterError(f"stages = {stages} is out of range: allowed [1, inf)")
    if not stage_duration > 0.0 or not lead >= 0.0:
        raise ParameterError("stage_duration must be > 0 s and lead >= 0 s")
    check_samples(
        (lead + stages * stage_duration) / DEFAULT_SAMPLE_TIME,
        f"{stages} stages of {stage_duration:g} s",
    )
    column = INPUT_NAMES.index(valve)
    start = operating_point.command()
    if not -1.0 <= start[column] + step <= 1.0:
        raise ParameterError(
            f"{valve} = {start[column]:g} + step {step:g} = {start[column] + step:g} "
            f"is out of range: allowed [-1, 1]"
        )
    held = np.repeat(start[None, :], stages, axis=0)
    held[:, column] += step / stages * np.arange(1, stages + 1)
    stage_ends = lead + stage_duration * np.arange(1, stages + 1, dtype=np.float64)
    if lead > 0.0:
        breakpoints = np.concatenate(([0.0, lead], stage_ends))
        commands = np.vstack([start, held])
    else:
        breakpoints, commands = np.concatenate(([0.0], stage_ends)), held
    system = operating_point.system
    run = simulate_open_loop(
        system,
        operating_point.state(),
        breakpoints=breakpoints,
        commands=commands,
        external_force=operating_point.external_force,
        sample_time=sample_time,
    )
    model = linearise(operating_point, include_position=True)
    response = ct.forced_response(model, T=run.time, U=(run.command - start).T)
    linear = np.asarray(response.outputs).T[:, :4] + operating_point.state()[:4]
    linear[:, 0] += operating_point.velocity * run.time
    return StepComparison(
        operating_point=operating_point,
        valve=valve,
        stage_ends=stage_ends,
        nonlinear=run,
        linear_state=linear,
    )
