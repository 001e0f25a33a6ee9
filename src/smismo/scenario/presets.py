"""The thesis' test scenarios (thesis 7.1, 7.9, 7.10) and the ones beyond it, by name.

The thesis shows its profiles only as figures (7.1, 7.29, 7.30), so smismo defines its
own, written down here and in the README, and every run is reproducible from its seed.
"""

from __future__ import annotations

import dataclasses

from smismo.control.presets import THESIS_NOISE_LEVEL
from smismo.errors import ParameterError
from smismo.params import Cylinder, OperatingCondition
from smismo.scenario.model import LoadProfile, ReferenceSegment, Scenario

__all__ = ["PRESETS", "THESIS_LOAD", "THESIS_NOISE_LEVEL", "THESIS_VELOCITY_REFERENCE", "preset"]

_LINEARISATION = OperatingCondition()
"""The thesis' linearisation point (Table 6.11): its velocity and load set the levels."""
_STEP = _LINEARISATION.velocity
"""Velocity step level [m/s] (thesis 7.1: within +-0.03 m/s, the linearisation velocity)."""
_LOAD = _LINEARISATION.external_force
"""The constant load of the scenarios without a load profile [N]: the linearisation load."""
THESIS_VELOCITY_REFERENCE = (
    ReferenceSegment(start=0.0, value=_STEP),
    ReferenceSegment(start=2.0, value=-_STEP),
    ReferenceSegment(start=4.0, value=_STEP),
    ReferenceSegment(start=5.0, value=-_STEP),
    ReferenceSegment(start=8.0, value=_STEP),
    ReferenceSegment(start=11.0, value=-_STEP),
    ReferenceSegment(start=12.0, amplitude=_STEP, frequency=2.0),
    ReferenceSegment(start=18.0, value=_STEP),
)
"""Steps between +-0.03 m/s of 1-3 s, then a 2 rad/s sine (like thesis figure 7.1)."""
THESIS_LOAD = LoadProfile(
    times=(0.0, 3.0, 3.5, 6.0, 6.5, 9.0, 9.5, 13.0, 13.5, 20.0),
    forces=(0.0, 0.0, 100e3, 100e3, 150e3, 150e3, 50e3, 50e3, 100e3, 100e3),
)
"""Unloaded for 3 s, then 100 / 150 / 50 / 100 kN with 0.5 s ramps (like figure 7.29)."""

_CAPACITY_STEP = 2.0 * _STEP
"""Velocity steps of the valve-capacity scenario [m/s], 0.06: out of the valves' reach
against 100 kN while holding 20 bar (the rod valve would open to 1.17), and at 97 % of the
piston valve's inwards."""
_STROKE_MARGIN = 0.02
"""Distance kept from the end stops by the full-stroke scenario [m]."""
_STROKE_SPEED = 0.05
"""Speed of the full-stroke scenario [m/s]."""
_TRAVEL = (Cylinder().stroke - 2 * _STROKE_MARGIN) / _STROKE_SPEED
"""Time of one full-stroke pass of the thesis cylinder at that speed [s]."""

_PRESS_CYCLE = Scenario(
    name="press-cycle",
    duration=15.0,
    velocity_reference=(
        ReferenceSegment(start=0.0, value=0.0),
        ReferenceSegment(start=1.0, value=0.03),
        ReferenceSegment(start=4.0, value=0.01),
        ReferenceSegment(start=8.0, value=-0.01),
        ReferenceSegment(start=10.0, value=-0.03),
        ReferenceSegment(start=14.0, value=0.0),
    ),
    load=LoadProfile(
        times=(0.0, 4.0, 5.0, 8.0, 10.0, 10.5, 15.0),
        forces=(0.0, 0.0, 150e3, 150e3, 50e3, 0.0, 0.0),
    ),
    noise_level=THESIS_NOISE_LEVEL,
    seed=2020,
)
"""A press's work cycle, horizontal: a fast unloaded approach (0.03 m/s, 1-4 s), pressing
at 0.01 m/s as the force builds to 150 kN, a slow return of 2 s while the die cushion
still pushes (150 to 50 kN: the load drives the motion), and a fast unloaded return;
10 % sensor noise."""

_HORIZONTAL = Scenario(
    name="thesis-horizontal",
    velocity_reference=THESIS_VELOCITY_REFERENCE,
    load=THESIS_LOAD,
    noise_level=THESIS_NOISE_LEVEL,
    seed=2020,
    metrics_step=8.0,
)
"""The thesis' nonlinear scenario (Table 7.6): its load profile and 10 % sensor noise."""

PRESETS: dict[str, Scenario] = {
    "thesis-linear": Scenario(
        name="thesis-linear",
        velocity_reference=THESIS_VELOCITY_REFERENCE,
        load=LoadProfile.constant(_LOAD),
        metrics_step=8.0,
        valve_limits=False,
    ),
    "thesis-horizontal": _HORIZONTAL,
    "thesis-vertical": dataclasses.replace(_HORIZONTAL, name="thesis-vertical", vertical=True),
    "valve-capacity": Scenario(
        name="valve-capacity",
        duration=8.0,
        velocity_reference=(
            ReferenceSegment(start=0.0, value=0.0),
            ReferenceSegment(start=1.0, value=_CAPACITY_STEP),
            ReferenceSegment(start=3.0, value=-_CAPACITY_STEP),
            ReferenceSegment(start=5.0, value=_CAPACITY_STEP),
            ReferenceSegment(start=7.0, value=0.0),
        ),
        load=LoadProfile.constant(_LOAD),
        metrics_step=3.0,
    ),
    "full-stroke": Scenario(
        name="full-stroke",
        duration=1.0 + 2.0 * _TRAVEL,
        start_position=_STROKE_MARGIN,
        velocity_reference=(
            ReferenceSegment(start=0.0, value=0.0),
            ReferenceSegment(start=1.0, value=_STROKE_SPEED),
            ReferenceSegment(start=1.0 + _TRAVEL, value=-_STROKE_SPEED),
        ),
        load=LoadProfile.constant(_LOAD),
        noise_level=THESIS_NOISE_LEVEL,
        seed=2020,
    ),
    "press-cycle": _PRESS_CYCLE,
}
"""The thesis' test scenarios: the linear comparison (Table 7.4: constant linearisation
load, no noise and, as the thesis' numbers show, no valve limits: FSF-I asks for openings
up to 2 on its steps) and the nonlinear ones horizontal and vertical (Tables 7.6, 7.8);
``valve-capacity``: steps between +-0.06 m/s against 100 kN without noise, where the valve
limits hold for seconds; and ``full-stroke``: from 0.02 m out to L - 0.02 m and back at
0.05 m/s against 100 kN with 10 % noise, where the dynamics change several-fold along
the way; ``press-cycle``: a press's work cycle with resistive and overrunning phases
(for the metering modes)."""


def preset(name: str) -> Scenario:
    """The preset scenario ``name`` (a key of :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ParameterError(f"unknown scenario {name!r}: allowed {', '.join(PRESETS)}")
    return PRESETS[name]
