"""Modes along the stroke: how the plant's poles move with the piston (thesis 6.1).

The chamber volumes, and with them the hydraulic stiffness, change several-fold over the
stroke; the steady-state pressures and openings do not (the force balance holds no
position). Every position gets its own operating point and Jacobian.

Examples
--------
>>> from smismo.params import OperatingCondition, SystemParameters
>>> result = modes_along_stroke(SystemParameters(), OperatingCondition(), count=5)
>>> result.positions.shape, result.modes.natural_frequency.shape
((5,), (5, 3))
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eigvals

from smismo.errors import ParameterError
from smismo.linear import Modes, modes, output_matrix, state_matrices, state_names
from smismo.params import OperatingCondition, SystemParameters
from smismo.plant import INPUT_NAMES
from smismo.trim import OperatingPoint, operating_point_for

__all__ = [
    "CHOSEN_FRACTIONS",
    "DEFAULT_POSITION_COUNT",
    "MAX_POSITIONS",
    "PoleZeroMap",
    "StrokeModes",
    "checked_positions",
    "chosen_positions",
    "default_positions",
    "modes_along_stroke",
    "operating_points_along_stroke",
    "pole_zero_map",
]

DEFAULT_POSITION_COUNT = 200
"""Positions of a stroke sweep when none are given."""
MAX_POSITIONS = 100_000
"""The most positions a sweep may have (a trim and an eigenvalue problem each)."""


CHOSEN_FRACTIONS = (0.1, 0.5, 0.9)
"""The thesis' chosen positions as fractions of the stroke (0.185, 0.928, 1.67 m)."""


def chosen_positions(system: SystemParameters) -> NDArray[np.float64]:
    """The thesis' chosen positions of ``system``: 10, 50 and 90 % of its stroke [m]."""
    return np.array(CHOSEN_FRACTIONS, dtype=np.float64) * system.cylinder.stroke


def default_positions(
    system: SystemParameters, count: int = DEFAULT_POSITION_COUNT
) -> NDArray[np.float64]:
    """``count`` evenly spaced piston positions from 0 to L, ends included [m]."""
    if not 1 <= count <= MAX_POSITIONS:
        raise ParameterError(
            f"position count = {count} is out of range: allowed [1, {MAX_POSITIONS:,}]"
        )
    return np.linspace(0.0, system.cylinder.stroke, count)


def checked_positions(system: SystemParameters, positions: ArrayLike) -> NDArray[np.float64]:
    """Positions as a 1-D array [m], each checked to lie on the stroke [0, L].

    Raises
    ------
    ParameterError
        If the list is empty or a position lies outside the stroke.
    """
    values = np.atleast_1d(np.asarray(positions, dtype=np.float64))
    stroke = system.cylinder.stroke
    if values.ndim != 1 or values.size == 0:
        raise ParameterError("no positions given: need at least one piston position [m]")
    outside = values[(values < 0.0) | (values > stroke) | ~np.isfinite(values)]
    if outside.size:
        raise ParameterError(
            f"position x_p = {outside[0]:g} m is outside the stroke: allowed [0, {stroke:g}] m"
        )
    return values


def operating_points_along_stroke(
    system: SystemParameters, condition: OperatingCondition, positions: ArrayLike
) -> list[OperatingPoint]:
    """The operating point of ``condition`` at each position [m]."""
    return [
        operating_point_for(system, dataclasses.replace(condition, position=float(x_p)))
        for x_p in checked_positions(system, positions)
    ]


@dataclass(frozen=True, slots=True)
class StrokeModes:
    """Poles of the linear model along the stroke.

    Attributes
    ----------
    system : SystemParameters
    condition : OperatingCondition
        The steady motion linearised about (its position is replaced by each position).
    positions : ndarray, shape (N,)
        Piston positions x_p [m].
    modes : Modes
        Poles [rad/s], damping ratios [-], natural frequencies [rad/s], shape (N, n).
    """

    system: SystemParameters
    condition: OperatingCondition
    positions: NDArray[np.float64]
    modes: Modes

    @property
    def stroke_fraction(self) -> NDArray[np.float64]:
        """Positions as a fraction of the stroke [-], shape (N,)."""
        return self.positions / self.system.cylinder.stroke

    def complex_pair(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Natural frequency [rad/s] and damping [-] of the oscillating pair at each position.

        NaN where all poles are real.
        """
        oscillating = self.modes.poles.imag > 0.0
        return (
            _first(self.modes.natural_frequency, oscillating),
            _first(self.modes.damping, oscillating),
        )

    def real_pole(self) -> NDArray[np.float64]:
        """Natural frequency of the slowest real pole at each position [rad/s]; NaN if none."""
        real = self.modes.poles.imag == 0.0
        frequency = np.where(real, self.modes.natural_frequency, np.inf)
        slowest = frequency.min(axis=1)
        return np.where(np.isfinite(slowest), slowest, np.nan)


def _first(values: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Per row, the first value where ``mask`` holds; NaN for rows where it never does."""
    index = np.argmax(mask, axis=1)
    picked = np.take_along_axis(values, index[:, None], axis=1)[:, 0]
    return np.where(mask.any(axis=1), picked, np.nan)


def modes_along_stroke(
    system: SystemParameters,
    condition: OperatingCondition,
    positions: ArrayLike | None = None,
    *,
    count: int = DEFAULT_POSITION_COUNT,
) -> StrokeModes:
    """Poles, damping and natural frequencies of the linear model along the stroke.

    Parameters
    ----------
    system : SystemParameters
    condition : OperatingCondition
        Velocity, load and given pressure; the position is swept.
    positions : array_like, shape (N,), optional
        Piston positions [m] within [0, L]; ``count`` evenly spaced ones by default.
    count : int
        Number of positions when none are given.

    Returns
    -------
    StrokeModes

    Raises
    ------
    UnreachableOperatingPoint
        If the condition cannot be held.
    ParameterError
        If a position lies outside the stroke.
    """
    points = operating_points_along_stroke(
        system, condition, default_positions(system, count) if positions is None else positions
    )
    matrices = np.stack([state_matrices(op)[0] for op in points])
    return StrokeModes(
        system=system,
        condition=condition,
        positions=np.array([op.position for op in points]),
        modes=modes(matrices),
    )


@dataclass(frozen=True, slots=True)
class PoleZeroMap:
    """Poles and transmission zeros of the square plant from the valves to two outputs.

    Attributes
    ----------
    operating_point : OperatingPoint
    outputs : tuple of str
        The two outputs of the square plant, e.g. ``("v", "p_r")``.
    poles : ndarray of complex, shape (n,)
        [rad/s].
    zeros : ndarray of complex, shape (k,)
        Invariant (transmission) zeros of the square plant [rad/s].
    channel_zeros : dict
        Zeros of each single channel, keyed by ``(output, input)`` [rad/s].
    """

    operating_point: OperatingPoint
    outputs: tuple[str, ...]
    poles: NDArray[np.complex128]
    zeros: NDArray[np.complex128]
    channel_zeros: dict[tuple[str, str], NDArray[np.complex128]]


def pole_zero_map(
    operating_point: OperatingPoint, outputs: Sequence[str] = ("v", "p_r")
) -> PoleZeroMap:
    """Poles and invariant zeros of the plant from ``[x_vp, x_vr]`` to ``outputs``.

    The invariant zeros are the finite generalised eigenvalues of the Rosenbrock pencil
    ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]``.
    """
    a, b, _ = state_matrices(operating_point)
    names = state_names(operating_point)
    c = output_matrix(names, outputs)
    m = b.shape[1]
    if c.shape[0] != m:
        raise ParameterError(
            f"a pole-zero map needs {m} outputs (one per valve); got {len(outputs)}"
        )
    channels = {
        (output, valve): _invariant_zeros(a, b[:, [j]], c[[i], :])
        for i, output in enumerate(outputs)
        for j, valve in enumerate(INPUT_NAMES)
    }
    return PoleZeroMap(
        operating_point=operating_point,
        outputs=tuple(outputs),
        poles=modes(a).poles,
        zeros=_invariant_zeros(a, b, c),
        channel_zeros=channels,
    )


def _invariant_zeros(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.complex128]:
    """Finite generalised eigenvalues of the Rosenbrock pencil of a square (A, B, C, 0)."""
    n, m = a.shape[0], b.shape[1]
    pencil = np.block([[a, b], [c, np.zeros((m, m))]])
    mass = np.zeros_like(pencil)
    mass[:n, :n] = np.eye(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        values: NDArray[np.complex128] = eigvals(pencil, mass)
    return np.sort_complex(values[np.isfinite(values)])
