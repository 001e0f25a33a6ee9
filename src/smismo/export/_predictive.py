"""The predictive part of a controller description: the condensed programme and its solver.

A predictive controller (:mod:`smismo.control.mpc`) is described as its unconstrained law
(the LQI or LQG-I realisation, as a linear controller is) and, beside it, what its sample
adds: the horizon, the programme's matrices (condensed at design) and the active-set
solver's step cap. Read back, they give the same controller, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smismo.control.controller import Controller
from smismo.control.mpc import PredictiveController
from smismo.control.realisation import Realisation
from smismo.export._document import Reader, matrix

__all__ = ["PredictiveLaw"]

EQUATIONS = (
    "xi = [estimate (z, w); z_i] - xi_s, xi_s = steady_state dr, u_s = steady_command dr "
    "(dr = r - r_0); free plan = free_plan xi; where it leaves -limit <= u_0 + u_s + du_j "
    "<= limit: min du' H du / 2 + (gradient xi)' du within those bounds, by the dual "
    "active-set method with inverse_hessian = H^-1, at most step_cap steps, else the "
    "unconstrained u_0 + u_s - lqi_gain xi; u_raw = u_0 + u_s + du_0; u = clip(u_raw); "
    "z <- A z + B w + E (u - (u_0 + u_s - lqi_gain xi))"
)
"""The sample a description's predictive part adds to its law (the file says so too)."""


@dataclass(frozen=True, slots=True)
class PredictiveLaw:
    """What a predictive controller's sample adds to its unconstrained law.

    Attributes
    ----------
    horizon : int
        ``N`` [samples].
    step_cap : int
        The active-set solver's most steps per sample.
    hessian, inverse_hessian : ndarray, shape (2N, 2N)
    gradient, free_plan : ndarray, shape (2N, 5)
    steady_state : ndarray, shape (5, 2)
    steady_command : ndarray, shape (2, 2)
    lqi_gain : ndarray, shape (2, 5)
    """

    horizon: int
    step_cap: int
    hessian: NDArray[np.float64]
    inverse_hessian: NDArray[np.float64]
    gradient: NDArray[np.float64]
    free_plan: NDArray[np.float64]
    steady_state: NDArray[np.float64]
    steady_command: NDArray[np.float64]
    lqi_gain: NDArray[np.float64]

    @property
    def moves(self) -> int:
        """``2N``: the programme's variables."""
        return 2 * self.horizon

    @classmethod
    def of(cls, controller: PredictiveController) -> PredictiveLaw:
        """The predictive part of ``controller``."""
        return cls(**{f.name: getattr(controller, f.name) for f in fields(cls)})

    def controller(self, law: Realisation) -> PredictiveController:
        """The predictive controller of this part on ``law`` (its unconstrained law)."""
        base = {f.name: getattr(law, f.name) for f in fields(Controller)}
        own = {f.name: getattr(self, f.name) for f in fields(self)}
        return PredictiveController(**base, **own, qp_solver="active-set")

    def document(self) -> dict[str, Any]:
        """The part as plain JSON data."""
        return {
            "equations": EQUATIONS,
            "horizon": self.horizon,
            "step_cap": self.step_cap,
            **{name: matrix(getattr(self, name)) for name in _shapes(self.moves)},
        }

    @classmethod
    def read(cls, reader: Reader) -> PredictiveLaw:
        """The part from its JSON object, every key and shape checked.

        Raises
        ------
        ConfigError
            Naming the key that is missing or wrong.
        """
        horizon = _integer(reader, "horizon", 1, 200)
        step_cap = _integer(reader, "step_cap", 1, 10_000)
        shapes = _shapes(2 * horizon)
        arrays = {name: reader.array(name, shape) for name, shape in shapes.items()}
        return cls(horizon=horizon, step_cap=step_cap, **arrays)


def _shapes(moves: int) -> dict[str, tuple[int, int]]:
    """The part's matrices, in the file's order, with their shapes for ``moves`` = 2N."""
    return {
        "hessian": (moves, moves),
        "inverse_hessian": (moves, moves),
        "gradient": (moves, 5),
        "free_plan": (moves, 5),
        "steady_state": (5, 2),
        "steady_command": (2, 2),
        "lqi_gain": (2, 5),
    }


def _integer(reader: Reader, key: str, low: int, high: int) -> int:
    value = reader.raw(key)
    if type(value) is not int or not low <= value <= high:
        raise reader.error(f"{reader.path}.{key} = {value!r}: allowed an integer {low} to {high}")
    return value
