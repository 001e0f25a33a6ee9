"""The linear model: the plant's analytic Jacobian at an operating point (docs: *The model*).

:func:`linearise` takes an :class:`~smismo.trim.OperatingPoint` (as python-control's
``linearize`` takes its ``OperatingPoint``) and returns a python-control ``StateSpace``
with named states, inputs and outputs, in deviation variables about the point.

The thesis' model has the states ``[v, p_p, p_r]``. The 4-state variant keeps ``x_p``; at
a steady state its column is zero, because the volumes enter the pressure equations
only through ``Q - A v``, which vanishes there: position is a pure integrator of the
velocity to first order, and the volumes' effect appears only in *where* one linearises
(see :mod:`smismo.trim`).

Examples
--------
>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> model = linearise(op)
>>> model.state_labels
['v', 'p_p', 'p_r']
>>> [f"{m:.1f}" for m in modes(model).natural_frequency]
['6.8', '52.6', '52.6']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.errors import ParameterError
from smismo.trim import OperatingPoint

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "Modes",
    "linearise",
    "modes",
    "named_model",
    "output_matrix",
    "state_matrices",
    "state_names",
]


@dataclass(frozen=True, slots=True)
class Modes:
    """Poles of a linear model with their damping ratios and natural frequencies.

    Sorted by natural frequency, then by decreasing imaginary part.

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        Eigenvalues of A [rad/s].
    damping : ndarray, shape (n,)
        Damping ratio -Re(s) / |s| of each pole [-] (1 for a pole at the origin).
    natural_frequency : ndarray, shape (n,)
        |s| of each pole [rad/s].
    """

    poles: NDArray[np.complex128]
    damping: NDArray[np.float64]
    natural_frequency: NDArray[np.float64]


def state_names(operating_point: OperatingPoint, *, include_position: bool = False) -> list[str]:
    """Names of the linear model's states (see :func:`linearise`)."""
    names = list(plant.STATE_NAMES)
    if operating_point.system.model.spool_dynamics:
        names += list(plant.SPOOL_STATE_NAMES)
    return names if include_position else names[1:]


def output_matrix(states: Sequence[str], outputs: Sequence[str]) -> NDArray[np.float64]:
    """The output matrix C that selects the named ``outputs`` from the named ``states``.

    Raises
    ------
    ParameterError
        If an output is not one of the states.
    """
    unknown = [name for name in outputs if name not in states]
    if unknown:
        raise ParameterError(f"unknown output {unknown[0]!r}: allowed {', '.join(states)}")
    c = np.zeros((len(outputs), len(states)))
    for row, name in enumerate(outputs):
        c[row, list(states).index(name)] = 1.0
    return c


def state_matrices(
    operating_point: OperatingPoint, *, include_position: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The plant's Jacobians at an operating point as plain arrays.

    Parameters
    ----------
    operating_point : OperatingPoint
    include_position : bool
        Keep ``x_p`` as the first state.

    Returns
    -------
    A : ndarray, shape (n, n)
        State matrix [SI units per second].
    B : ndarray, shape (n, 2)
        Input matrix of the valve commands ``[x_vp, x_vr]``.
    E : ndarray, shape (n,)
        Input vector of the external force [per N].
    """
    c = plant.plant_constants(operating_point.system)
    a, b, e = plant.state_jacobian(
        operating_point.state(), operating_point.command(), operating_point.external_force, c
    )
    if include_position:
        return a, b, e
    return a[1:, 1:], b[1:, :], e[1:]


def linearise(
    operating_point: OperatingPoint,
    *,
    include_position: bool = False,
    include_load: bool = False,
) -> ct.StateSpace:
    """Linearise the plant at a steady state.

    Parameters
    ----------
    operating_point : OperatingPoint
        Where to expand; volumes and bulk moduli are those of this point.
    include_position : bool
        Keep ``x_p`` as the first state (the 4-state variant).
    include_load : bool
        Add the external force ``F_ext`` [N] as a third input (a disturbance).

    Returns
    -------
    control.StateSpace
        States ``[x_p,] v, p_p, p_r`` (+ spool states with spool dynamics) in SI units,
        inputs ``x_vp, x_vr[, F_ext]``, outputs equal to the states (C = I, D = 0); all
        signals are deviations from the operating point.
    """
    a, b, e = state_matrices(operating_point, include_position=include_position)
    states = state_names(operating_point, include_position=include_position)
    return named_model(a, b, e, states, include_load=include_load, name="smismo_linear")


def named_model(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    e: NDArray[np.float64],
    states: Sequence[str],
    *,
    include_load: bool,
    name: str,
) -> ct.StateSpace:
    """The ``StateSpace`` of Jacobians ``(A, B, E)`` with named signals, outputs the states.

    Inputs ``x_vp, x_vr``, and ``F_ext`` [N] (the column ``E``) with ``include_load``.
    """
    import control as ct

    inputs = list(plant.INPUT_NAMES)
    if include_load:
        b = np.column_stack([b, e])
        inputs.append("F_ext")
    n = len(states)
    return ct.ss(
        a,
        b,
        np.eye(n),
        np.zeros((n, b.shape[1])),
        states=list(states),
        inputs=inputs,
        outputs=list(states),
        name=name,
    )


def modes(model: ct.StateSpace | NDArray[np.float64]) -> Modes:
    """Poles, damping ratios and natural frequencies of a linear model.

    Parameters
    ----------
    model : control.StateSpace or ndarray, shape (..., n, n)
        A continuous-time model, or one state matrix or a stack of them.

    Returns
    -------
    Modes
        Arrays of shape (..., n), each row sorted by natural frequency and then by
        decreasing imaginary part.
    """
    import control as ct

    matrix = np.asarray(model.A if isinstance(model, ct.StateSpace) else model, dtype=float)
    poles = np.linalg.eigvals(matrix)
    # Round off the imaginary parts of real poles so conjugates sort as pairs.
    poles = np.where(np.abs(poles.imag) <= 1e-12 * np.abs(poles), poles.real + 0j, poles)
    frequency = np.abs(poles)
    order = np.lexsort((-poles.imag, frequency), axis=-1)
    poles = np.take_along_axis(poles, order, axis=-1)
    frequency = np.take_along_axis(frequency, order, axis=-1)
    # A pole at the origin (an integrator, e.g. x_p) is a real, non-oscillating mode: 1.
    safe = np.where(frequency > 0.0, frequency, 1.0)
    damping = np.where(frequency > 0.0, -poles.real / safe, 1.0)
    return Modes(poles=poles, damping=damping, natural_frequency=frequency)
