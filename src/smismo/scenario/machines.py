"""Duty cycles of machines with several axes on one supply, by name.

Each machine is a tuple of :class:`AxisDuty`: an axis' name and its scenario (references,
load and mounting), all of one sample time and length. Every axis is the thesis'
cylinder and load (a 140/90 mm cylinder moving 12 t), so that the cycles differ only in
what the axes do at the same time:

- ``excavator``: a dig-and-dump cycle of an excavator's boom (vertical, the 12 t on it)
  and arm (horizontal). The arm digs in against up to 120 kN while the boom eases down;
  the boom lifts the full bucket while the arm holds; the arm dumps, driven out by the
  bucket's weight; the boom lowers, driven by its own, while the arm curls back.
- ``twin-press``: a press with two cylinders side by side under one eccentric die. Both
  run the press cycle (:data:`~smismo.scenario.presets.PRESETS` ``press-cycle``), and
  the right one carries 60 % of the left one's force.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from smismo.control.presets import THESIS_NOISE_LEVEL
from smismo.errors import ParameterError
from smismo.scenario.model import LoadProfile, ReferenceSegment, Scenario
from smismo.scenario.presets import preset

__all__ = ["MACHINES", "AxisDuty", "machine_duty"]


@dataclass(frozen=True, slots=True)
class AxisDuty:
    """One axis of a machine's duty cycle: its name and its scenario."""

    name: str
    scenario: Scenario


_CYCLE = 16.0
"""Length of the excavator's cycle [s]."""

_BOOM = Scenario(
    name="excavator-boom",
    duration=_CYCLE,
    velocity_reference=(
        ReferenceSegment(start=0.0, value=0.0),
        ReferenceSegment(start=1.0, value=-0.01),
        ReferenceSegment(start=4.0, value=0.04),
        ReferenceSegment(start=8.0, value=0.0),
        ReferenceSegment(start=11.0, value=-0.05),
        ReferenceSegment(start=15.0, value=0.0),
    ),
    load=LoadProfile(times=(0.0, 4.0, 4.5, 8.0, 11.0), forces=(0.0, 0.0, 20e3, 20e3, 0.0)),
    vertical=True,
    noise_level=THESIS_NOISE_LEVEL,
    seed=2021,
)
"""The boom: eases down 3 cm while the arm digs (1-4 s), lifts the full bucket (20 kN
more than the 12 t) at 0.04 m/s (4-8 s), holds while the arm dumps, and lowers at
0.05 m/s, driven by its weight (11-15 s)."""

_ARM = Scenario(
    name="excavator-arm",
    duration=_CYCLE,
    velocity_reference=(
        ReferenceSegment(start=0.0, value=0.0),
        ReferenceSegment(start=1.0, value=0.04),
        ReferenceSegment(start=4.0, value=0.0),
        ReferenceSegment(start=8.0, value=-0.05),
        ReferenceSegment(start=11.0, value=0.03),
        ReferenceSegment(start=15.0, value=0.0),
    ),
    load=LoadProfile(
        times=(0.0, 1.0, 2.0, 3.5, 4.0, 8.0, 8.5, 11.0, 11.5, 16.0),
        forces=(0.0, 0.0, 120e3, 120e3, 40e3, 40e3, 30e3, 30e3, 10e3, 10e3),
    ),
    noise_level=THESIS_NOISE_LEVEL,
    seed=2022,
)
"""The arm: digs in at 0.04 m/s as the soil's force builds to 120 kN (1-4 s), holds the
bucket (40 kN) while the boom lifts, dumps at 0.05 m/s with the bucket's 30 kN driving
it out (8-11 s), and curls back at 0.03 m/s against 10 kN."""


def _press(name: str, share: float, seed: int) -> Scenario:
    cycle = preset("press-cycle")
    return dataclasses.replace(cycle, name=name, load=cycle.load.scaled(share), seed=seed)


MACHINES: dict[str, tuple[AxisDuty, ...]] = {
    "excavator": (AxisDuty("boom", _BOOM), AxisDuty("arm", _ARM)),
    "twin-press": (
        AxisDuty("left", _press("twin-press-left", 1.0, 2023)),
        AxisDuty("right", _press("twin-press-right", 0.6, 2024)),
    ),
}
"""The machines' duty cycles (module notes)."""


def machine_duty(name: str) -> tuple[AxisDuty, ...]:
    """The duty cycle of machine ``name`` (a key of :data:`MACHINES`)."""
    if name not in MACHINES:
        raise ParameterError(f"unknown machine {name!r}: allowed {', '.join(MACHINES)}")
    return MACHINES[name]
