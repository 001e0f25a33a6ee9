"""Controllers (thesis chapter 7): synthesis on python-control, and one realisation shape.

>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> controller = realise(design("lqi", design_model(op)), anti_windup=True)
>>> controller.order, controller.sample_time
(2, 0.001)
"""

from __future__ import annotations

from smismo.control.model import TRACKED, DesignModel, design_model
from smismo.control.presets import CONTROLLERS, design
from smismo.control.realisation import COMMAND_LIMIT, Realisation, realise
from smismo.control.synthesis import (
    ControllerDesign,
    design_fsf,
    design_fsf_i,
    design_lqg_i,
    design_lqi,
    design_lqr,
)

__all__ = [
    "COMMAND_LIMIT",
    "CONTROLLERS",
    "TRACKED",
    "ControllerDesign",
    "DesignModel",
    "Realisation",
    "design",
    "design_fsf",
    "design_fsf_i",
    "design_lqg_i",
    "design_lqi",
    "design_lqr",
    "design_model",
    "realise",
]
