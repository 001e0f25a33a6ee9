"""Open-loop simulation of the nonlinear plant with scipy's ``solve_ivp``: the reference path.

Valve commands and the external force are held constant between breakpoints (a
zero-order hold, as from a sampled controller); each interval is integrated on its own,
so the discontinuities of the inputs never sit inside a solver step. Tight tolerances
make this the trusted reference that faster paths (the compiled kernel) are tested
against.

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import steady_state
>>> system = SystemParameters()
>>> op = steady_state(system, openings=(0.5, 0.25), external_force=100e3)
>>> run = simulate_open_loop(system, op.state(), breakpoints=[0.0, 0.5, 1.0],
...                          commands=[[0.5, 0.25], [0.55, 0.25]], external_force=100e3)
>>> bool(run.velocity[-1] > op.velocity)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from smismo import plant
from smismo.errors import ParameterError
from smismo.params import SystemParameters

__all__ = [
    "MAX_SAMPLES",
    "Trajectory",
    "check_samples",
    "integrate_interval",
    "simulate_open_loop",
]

DEFAULT_SAMPLE_TIME = 1.0e-3
"""Default spacing of the output samples [s]."""
MAX_SAMPLES = 5_000_000
"""The most samples a simulated record may hold (1.4 h at 1 kHz): a closed-loop run keeps
about 30 numbers a sample, some 1.2 GB at this size."""
BYTES_PER_SAMPLE = 240
"""What a closed-loop run keeps per sample, about [bytes] (states, commands, controller
state and input, references, load, noise, measurement, estimate)."""


def check_samples(count: float, what: str) -> None:
    """Raise :class:`ParameterError` if ``count`` samples are more than :data:`MAX_SAMPLES`.

    ``what`` says where the count comes from (``"scenario.duration = 1e+09 s"``).
    """
    if not count <= MAX_SAMPLES:
        raise ParameterError(
            f"{what} is {count:.3g} samples, about {_memory(count)} to simulate: allowed at "
            f"most {MAX_SAMPLES:,} samples ({_memory(MAX_SAMPLES)})"
        )


def _memory(samples: float) -> str:
    size = samples * BYTES_PER_SAMPLE
    for unit in ("B", "kB", "MB", "GB", "TB", "PB", "EB"):
        if size < 1000.0:
            return f"{size:.3g} {unit}"
        size /= 1000.0
    return f"{size:.3g} ZB"


_ABSOLUTE_TOLERANCE = (1e-10, 1e-10, 1e-3, 1e-3, 1e-10, 1e-8, 1e-10, 1e-8)
"""Absolute tolerances per state: m, m/s, Pa, Pa, -, 1/s, -, 1/s."""
_IMPLICIT = ("Radau", "BDF", "LSODA")


@dataclass(frozen=True, slots=True)
class Trajectory(plant.StateSignals):
    """Sampled plant states of a simulation run.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    state : ndarray, shape (N, n)
        Plant states ``[x_p, v, p_p, p_r, ...]`` at the sample times (SI units).
    command : ndarray, shape (N, 2)
        Valve commands ``[x_vp, x_vr]`` held at each sample time [-].
    external_force : ndarray, shape (N,)
        External force at each sample time [N].
    """

    time: NDArray[np.float64]
    state: NDArray[np.float64]
    command: NDArray[np.float64]
    external_force: NDArray[np.float64]


def integrate_interval(
    constants: plant.PlantConstants,
    state: NDArray[np.float64],
    command: NDArray[np.float64],
    external_force: float,
    times: NDArray[np.float64],
    *,
    method: str = "DOP853",
    rtol: float = 1e-9,
) -> NDArray[np.float64]:
    """Integrate the plant over one interval with constant inputs.

    Parameters
    ----------
    constants : PlantConstants
    state : ndarray, shape (n,)
        State at ``times[0]`` (SI units).
    command : ndarray, shape (2,)
        Valve commands held over the interval [-].
    external_force : float
        External force held over the interval [N].
    times : ndarray, shape (M,)
        Increasing times [s]; the first is the start, the last the end of the interval.
    method : str
        A ``solve_ivp`` method; implicit ones get the analytic Jacobian.
    rtol : float
        Relative tolerance.

    Returns
    -------
    ndarray, shape (M, n)
        The states at ``times``.
    """
    command = np.ascontiguousarray(command, dtype=np.float64)
    force = float(external_force)
    n = state.shape[0]
    scratch = np.empty(n)
    a, b, e = np.empty((n, n)), np.empty((n, 2)), np.empty(n)

    def rhs(_t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
        plant.derivatives(x, command, force, constants, scratch)
        return scratch.copy()

    def jac(_t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
        plant.jacobian(x, command, force, constants, a, b, e)
        return a.copy()

    options = {"jac": jac} if method in _IMPLICIT else {}
    solution = solve_ivp(
        rhs,
        (float(times[0]), float(times[-1])),
        np.asarray(state, dtype=np.float64),
        method=method,
        t_eval=times,
        rtol=rtol,
        atol=np.array(_ABSOLUTE_TOLERANCE[:n]),
        **options,
    )
    if not solution.success:
        raise RuntimeError(f"solve_ivp failed: {solution.message}")
    return np.asarray(solution.y.T)


def simulate_open_loop(
    system: SystemParameters,
    initial_state: ArrayLike,
    *,
    breakpoints: ArrayLike,
    commands: ArrayLike,
    external_force: float | ArrayLike,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    method: str = "DOP853",
    rtol: float = 1e-9,
) -> Trajectory:
    """Simulate the nonlinear plant with piecewise-constant valve commands and load.

    Parameters
    ----------
    system : SystemParameters
    initial_state : array_like, shape (n,)
        State at ``breakpoints[0]`` (SI units); see :func:`smismo.plant.state_size`.
    breakpoints : array_like, shape (K + 1,)
        Increasing times [s] at which the inputs change; the last one ends the run.
    commands : array_like, shape (K, 2)
        Valve commands ``[x_vp, x_vr]`` [-] held on each interval.
    external_force : float or array_like, shape (K,)
        External force [N], constant or held on each interval.
    sample_time : float
        Spacing of the output samples [s].
    method : str
        ``solve_ivp`` method.
    rtol : float
        Relative tolerance.

    Returns
    -------
    Trajectory
        States sampled every ``sample_time`` from the first to the last breakpoint.

    Raises
    ------
    ParameterError
        If the shapes do not match or the breakpoints do not increase.
    """
    edges = np.asarray(breakpoints, dtype=np.float64)
    held = np.atleast_2d(np.asarray(commands, dtype=np.float64))
    forces = np.broadcast_to(np.asarray(external_force, dtype=np.float64), (held.shape[0],))
    state = np.asarray(initial_state, dtype=np.float64).copy()
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0.0):
        raise ParameterError("breakpoints must be at least two strictly increasing times [s]")
    check_samples((edges[-1] - edges[0]) / sample_time, f"a record of {edges[-1] - edges[0]:g} s")
    if held.shape != (edges.size - 1, 2):
        raise ParameterError(
            f"commands must have shape ({edges.size - 1}, 2), one row per interval; "
            f"got {held.shape}"
        )
    if state.shape != (plant.state_size(system),):
        raise ParameterError(
            f"initial_state must have {plant.state_size(system)} entries; got {state.shape}"
        )
    if not sample_time > 0.0:
        raise ParameterError(f"sample_time = {sample_time:g} s is out of range: allowed (0, inf)")
    constants = plant.plant_constants(system)
    count = int(np.floor((edges[-1] - edges[0]) / sample_time + 1e-9)) + 1
    samples = edges[0] + sample_time * np.arange(count)
    states = np.empty((count, state.size))
    interval = np.clip(np.searchsorted(edges, samples, side="right") - 1, 0, held.shape[0] - 1)
    for k in range(held.shape[0]):
        inside = np.flatnonzero(interval == k)
        inner = samples[inside]
        has_start = inner.size > 0 and inner[0] == edges[k]
        has_end = inner.size > 0 and inner[-1] == edges[k + 1]
        times = np.concatenate(
            ([] if has_start else [edges[k]], inner, [] if has_end else [edges[k + 1]])
        )
        result = integrate_interval(
            constants, state, held[k], forces[k], times, method=method, rtol=rtol
        )
        first = 0 if has_start else 1
        states[inside] = result[first : first + inner.size]
        state = result[-1]
    return Trajectory(
        time=samples, state=states, command=held[interval], external_force=forces[interval]
    )
