"""Gain scheduling over the stroke: one design per grid position, interpolated on x_p.

The pressure dynamics scale with 1/V_p: near the cap end the piston chamber holds a few
hundred cm^3 against 15 l at mid-stroke, and a design made at mid-stroke meets a plant
several times faster there (for the LQG-I of the thesis, its Kalman filter's model no
longer matches and the loop goes unstable). A scheduled controller is designed at a grid
of positions, denser towards both ends of the stroke, and follows the measured position.

Examples
--------
>>> from smismo.control.presets import thesis_lqi
>>> from smismo.params import OperatingCondition, SystemParameters
>>> controller = scheduled_controller(
...     thesis_lqi, SystemParameters(), OperatingCondition(), name="lqi-gs"
... )
>>> controller.name, controller.positions.size, controller.scheduled
('lqi-gs', 13, True)
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo.control.controller import DEFAULT_TRACKING_TIME
from smismo.control.model import DesignModel, design_model
from smismo.control.realisation import Realisation, realise_scheduled
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, ControllerDesign, Domain
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import operating_point_for

__all__ = ["SCHEDULE_GRID", "DesignMethod", "schedule_positions", "scheduled_controller"]


class DesignMethod(Protocol):
    """A design method: a design on a model, in a domain, at a sample time."""

    def __call__(
        self, model: DesignModel, *, domain: Domain, sample_time: float
    ) -> ControllerDesign:
        """Design on ``model``."""
        ...


SCHEDULE_GRID = (0.01, 0.03, 0.06, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.94, 0.97, 0.99)
"""Default grid as fractions of the stroke: denser where the dynamics change fastest."""


def schedule_positions(system: SystemParameters) -> NDArray[np.float64]:
    """The default grid of positions [m] for ``system``'s stroke."""
    return np.array(SCHEDULE_GRID, dtype=np.float64) * system.cylinder.stroke


def scheduled_controller(
    method: DesignMethod,
    system: SystemParameters,
    condition: OperatingCondition,
    *,
    name: str,
    positions: ArrayLike | None = None,
    domain: Domain = "discrete",
    sample_time: float = DEFAULT_SAMPLE_TIME,
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
) -> Realisation:
    """Design ``method`` at every grid position and schedule it.

    Parameters
    ----------
    method : callable
        The design method, e.g. :func:`smismo.control.presets.thesis_lqi`.
    system : SystemParameters
        With the mounting it will run in.
    condition : OperatingCondition
        The steady motion to linearise about (its position is replaced by each grid point).
    name : str
        The scheduled controller's name.
    positions : array_like, optional
        Grid [m]; :func:`schedule_positions` by default.
    domain, sample_time, anti_windup, tracking_time
        As for :func:`smismo.control.design` and :func:`smismo.control.realise`.
    """
    grid = schedule_positions(system) if positions is None else np.asarray(positions, dtype=float)
    designs = [
        method(
            design_model(
                operating_point_for(system, dataclasses.replace(condition, position=float(x)))
            ),
            domain=domain,
            sample_time=sample_time,
        )
        for x in grid
    ]
    return realise_scheduled(
        designs, grid, name=name, anti_windup=anti_windup, tracking_time=tracking_time
    )
