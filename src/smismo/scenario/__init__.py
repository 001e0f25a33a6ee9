"""Test scenarios for the controllers (thesis 7.1, 7.9, 7.10): references, load, noise.

A :class:`Scenario` says what the closed loop is asked to do: the velocity reference (holds
and sines), the rod-pressure reference, the external force over time, the mounting, the
sensor noise and its seed, the duration, the controller's sample time and the tracking
time of its anti-windup, and what a real axis adds (:mod:`~smismo.scenario.effects`).
:mod:`~smismo.scenario.model` holds the model,
:mod:`~smismo.scenario.presets` the thesis' scenarios by name and
:mod:`~smismo.scenario.files` the TOML files.

Examples
--------
>>> scenario = preset("thesis-horizontal")
>>> scenario.samples, scenario.velocity_reference_at([0.0, 2.5]).tolist()
(20000, [0.03, -0.03])
"""

from __future__ import annotations

from smismo.scenario.effects import (
    AxisEffects,
    PositionSensor,
    PressureSensor,
    Sensors,
    Timing,
    ValveEffects,
    VelocitySensor,
)
from smismo.scenario.files import dumps_scenario, load_scenario, save_scenario
from smismo.scenario.model import LoadProfile, ReferenceSegment, Scenario
from smismo.scenario.presets import (
    PRESETS,
    THESIS_LOAD,
    THESIS_NOISE_LEVEL,
    THESIS_VELOCITY_REFERENCE,
    preset,
)

__all__ = [
    "PRESETS",
    "THESIS_LOAD",
    "THESIS_NOISE_LEVEL",
    "THESIS_VELOCITY_REFERENCE",
    "AxisEffects",
    "LoadProfile",
    "PositionSensor",
    "PressureSensor",
    "ReferenceSegment",
    "Scenario",
    "Sensors",
    "Timing",
    "ValveEffects",
    "VelocitySensor",
    "dumps_scenario",
    "load_scenario",
    "preset",
    "save_scenario",
]
