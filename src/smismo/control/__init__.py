"""Controllers (thesis chapter 7): synthesis on python-control, the catalogue, two kinds.

>>> from smismo.params import SystemParameters
>>> from smismo.trim import find_operating_point
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> controller = realise(design("lqi", design_model(op)), anti_windup=True)
>>> controller.order, controller.sample_time, controller.label
(2, 0.001, 'lqi+aw')
"""

from __future__ import annotations

from smismo.control.catalogue import CATALOGUE, CatalogueEntry, design
from smismo.control.controller import (
    COMMAND_LIMIT,
    DEFAULT_TRACKING_TIME,
    Controller,
    ControllerArrays,
    ControllerSession,
    Sample,
)
from smismo.control.model import TRACKED, DesignModel, design_model
from smismo.control.mpc import PredictiveController
from smismo.control.realisation import Realisation, realise
from smismo.control.synthesis import (
    ControllerDesign,
    design_fsf,
    design_fsf_i,
    design_lqg_i,
    design_lqi,
    design_lqr,
)

__all__ = [
    "CATALOGUE",
    "COMMAND_LIMIT",
    "DEFAULT_TRACKING_TIME",
    "TRACKED",
    "CatalogueEntry",
    "Controller",
    "ControllerArrays",
    "ControllerDesign",
    "ControllerSession",
    "DesignModel",
    "PredictiveController",
    "Realisation",
    "Sample",
    "design",
    "design_fsf",
    "design_fsf_i",
    "design_lqg_i",
    "design_lqi",
    "design_lqr",
    "design_model",
    "realise",
]
