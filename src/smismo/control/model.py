"""The design model: the linear plant the controllers are synthesised on.

States ``x = [v, p_p, p_r]`` (deviations from the operating point, SI units), inputs
``u = [x_vp, x_vr]``; the tracked outputs are ``[v, p_r]`` (the thesis' pressure/velocity
strategy: track the velocity, hold the rod-side back pressure). The same model in discrete
time is the zero-order-hold discretisation at the controller's sample time.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from numpy.typing import NDArray

from smismo.errors import ParameterError
from smismo.linear import output_matrix, state_matrices, state_names
from smismo.trim import OperatingPoint

__all__ = ["TRACKED", "DesignModel", "design_model"]

TRACKED = ("v", "p_r")
"""The tracked outputs: velocity and rod-side pressure."""
MEASURED = ("v", "p_p", "p_r")
"""What the sensors measure: every state of the design model."""


@dataclass(frozen=True, slots=True)
class DesignModel:
    """A linear model to design controllers on.

    Attributes
    ----------
    operating_point : OperatingPoint
        Where the model is linearised; the controllers act on deviations from it.
    a : ndarray, shape (3, 3)
        Continuous-time state matrix [1/s, SI units].
    b : ndarray, shape (3, 2)
        Continuous-time input matrix.
    tracked : ndarray, shape (2, 3)
        Output matrix of the tracked outputs ``[v, p_r]``.
    """

    operating_point: OperatingPoint
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    tracked: NDArray[np.float64]

    @property
    def states(self) -> tuple[str, ...]:
        """State names, ``("v", "p_p", "p_r")``."""
        return MEASURED

    def state_scale(self) -> NDArray[np.float64]:
        """Characteristic magnitude of each state: |v| (at least 1 mm/s), p_s, p_s (SI)."""
        op = self.operating_point
        pressure = op.system.supply.supply_pressure
        return np.array([max(abs(op.velocity), 1e-3), pressure, pressure])

    def discrete(self, sample_time: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Zero-order-hold discretisation ``(A_d, B_d)`` at ``sample_time`` [s]."""
        import control as ct

        if not sample_time > 0.0:
            raise ParameterError(
                f"sample_time = {sample_time:g} s is out of range: allowed (0, inf)"
            )
        sampled = ct.c2d(ct.ss(self.a, self.b, np.eye(3), 0), sample_time, method="zoh")
        return np.asarray(sampled.A), np.asarray(sampled.B)

    def offsets(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Operating-point values of the measurements, the references and the commands."""
        op = self.operating_point
        measurement = np.array([op.velocity, op.piston_pressure, op.rod_pressure])
        return measurement, measurement[[0, 2]], op.command()


def design_model(operating_point: OperatingPoint) -> DesignModel:
    """The 3-state linear model at ``operating_point`` with the tracked outputs [v, p_r].

    With spool dynamics in the system the design still uses the thesis' 3-state model
    (spools neglected); the simulator can run the plant with them.
    """
    if operating_point.system.model.spool_dynamics:
        model = operating_point.system.model
        system = dataclasses.replace(
            operating_point.system, model=dataclasses.replace(model, spool_dynamics=False)
        )
        operating_point = dataclasses.replace(operating_point, system=system)
    a, b, _ = state_matrices(operating_point)
    return DesignModel(
        operating_point=operating_point,
        a=a,
        b=b,
        tracked=output_matrix(state_names(operating_point), TRACKED),
    )
