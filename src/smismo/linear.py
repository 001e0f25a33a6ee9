"""The linear model: the plant's analytic Jacobian at an operating point (SPEC section 3).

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

from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo.trim import OperatingPoint

__all__ = ["Modes", "linearise", "modes"]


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
    system = operating_point.system
    c = plant.plant_constants(system)
    a, b, e = plant.state_jacobian(
        operating_point.state(), operating_point.command(), operating_point.external_force, c
    )
    names = list(plant.STATE_NAMES)
    if system.model.spool_dynamics:
        names += list(plant.SPOOL_STATE_NAMES)
    keep = [i for i in range(len(names)) if include_position or i != plant.POSITION]
    a = a[np.ix_(keep, keep)]
    b = b[keep, :]
    inputs = list(plant.INPUT_NAMES)
    if include_load:
        b = np.column_stack([b, e[keep]])
        inputs.append("F_ext")
    states = [names[i] for i in keep]
    n = len(keep)
    return ct.ss(
        a,
        b,
        np.eye(n),
        np.zeros((n, b.shape[1])),
        states=states,
        inputs=inputs,
        outputs=states,
        name="smismo_linear",
    )


def modes(model: ct.StateSpace) -> Modes:
    """Poles, damping ratios and natural frequencies of a linear model.

    Parameters
    ----------
    model : control.StateSpace
        A continuous-time model.

    Returns
    -------
    Modes
    """
    poles = np.linalg.eigvals(np.asarray(model.A, dtype=float))
    frequency = np.abs(poles)
    order = np.lexsort((-poles.imag, frequency))
    poles, frequency = poles[order], frequency[order]
    # A pole at the origin (an integrator, e.g. x_p) is a real, non-oscillating mode: 1.
    safe = np.where(frequency > 0.0, frequency, 1.0)
    damping = np.where(frequency > 0.0, -poles.real / safe, 1.0)
    return Modes(poles=poles, damping=damping, natural_frequency=frequency)
