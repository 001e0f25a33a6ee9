"""Controllability and observability of the linear model: rank and conditioning.

Rank alone says little for this plant: its states span nine orders of magnitude in SI
units (m/s against Pa). The conditioning is therefore computed with the states scaled by
characteristic magnitudes (velocity by the operating velocity, at least 1 mm/s; pressures
and position by the supply pressure and the stroke). The Hankel singular values, which do
not depend on the state scaling at all, complete the picture.

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> result = structural_properties(op)
>>> result.controllable, result.observable
(True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_lyapunov

from smismo.linear import output_matrix, state_matrices, state_names
from smismo.trim import OperatingPoint

__all__ = ["StructuralProperties", "characteristic_scale", "structural_properties"]

_MINIMUM_VELOCITY_SCALE = 1e-3
"""Smallest characteristic velocity used to scale the velocity state [m/s]."""


@dataclass(frozen=True, slots=True)
class StructuralProperties:
    """Controllability and observability at an operating point.

    Attributes
    ----------
    states : tuple of str
    measured : tuple of str
        The outputs the observability refers to.
    state_scale : ndarray, shape (n,)
        Characteristic magnitude of each state (SI units) used for the conditioning.
    controllability_rank, observability_rank : int
        Numerical ranks of the scaled controllability and observability matrices.
    controllability_condition, observability_condition : float
        Condition numbers of the scaled matrices (2-norm).
    hankel_singular_values : ndarray, shape (n,)
        Of the model from the valve commands to the measured outputs, each output scaled
        like its state (the values do not depend on the state scaling), largest first;
        NaN if the model is not stable.
    """

    states: tuple[str, ...]
    measured: tuple[str, ...]
    state_scale: NDArray[np.float64]
    controllability_rank: int
    controllability_condition: float
    observability_rank: int
    observability_condition: float
    hankel_singular_values: NDArray[np.float64]

    @property
    def controllable(self) -> bool:
        """Whether the controllability matrix has full rank."""
        return self.controllability_rank == len(self.states)

    @property
    def observable(self) -> bool:
        """Whether the observability matrix has full rank."""
        return self.observability_rank == len(self.states)


def characteristic_scale(
    operating_point: OperatingPoint, states: Sequence[str]
) -> NDArray[np.float64]:
    """Characteristic magnitude of each named state (SI units), see the module notes."""
    system = operating_point.system
    magnitudes = {
        "x_p": system.cylinder.stroke,
        "v": max(abs(operating_point.velocity), _MINIMUM_VELOCITY_SCALE),
        "p_p": system.supply.supply_pressure,
        "p_r": system.supply.supply_pressure,
    }
    return np.array([magnitudes.get(name, 1.0) for name in states])


def structural_properties(
    operating_point: OperatingPoint, measured: Sequence[str] = ("v", "p_p", "p_r")
) -> StructuralProperties:
    """Controllability and observability of the linear model at ``operating_point``.

    Parameters
    ----------
    operating_point : OperatingPoint
    measured : sequence of str
        The measured states, e.g. ``("v", "p_r")`` when p_p is to be estimated.

    Returns
    -------
    StructuralProperties
    """
    import control as ct

    a, b, _ = state_matrices(operating_point)
    names = state_names(operating_point)
    c = output_matrix(names, measured)
    scale = characteristic_scale(operating_point, names)
    output_scale = characteristic_scale(operating_point, measured)
    # x = T z and y = S w with T, S diagonal: the scaled model is (T^-1 A T, T^-1 B, S^-1 C T).
    a_scaled = a * scale[None, :] / scale[:, None]
    b_scaled = b / scale[:, None]
    c_scaled = c * scale[None, :] / output_scale[:, None]
    controllability = np.asarray(ct.ctrb(a_scaled, b_scaled))
    observability = np.asarray(ct.obsv(a_scaled, c_scaled))
    return StructuralProperties(
        states=tuple(names),
        measured=tuple(measured),
        state_scale=scale,
        controllability_rank=int(np.linalg.matrix_rank(controllability)),
        controllability_condition=float(np.linalg.cond(controllability)),
        observability_rank=int(np.linalg.matrix_rank(observability)),
        observability_condition=float(np.linalg.cond(observability)),
        hankel_singular_values=_hankel_singular_values(a_scaled, b_scaled, c_scaled),
    )


def _hankel_singular_values(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.float64]:
    if np.any(np.linalg.eigvals(a).real >= 0.0):
        return np.full(a.shape[0], np.nan)
    controllability = solve_continuous_lyapunov(a, -b @ b.T)
    observability = solve_continuous_lyapunov(a.T, -c.T @ c)
    values = np.linalg.eigvals(controllability @ observability)
    return np.sort(np.sqrt(np.abs(values.real)))[::-1]
