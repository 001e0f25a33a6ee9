"""The thesis' controllers on a real axis: a realistic sensor and valve set, and a Monte Carlo.

:data:`REALISTIC` is a sensor, valve and timing set an engineer would expect on a
machine like the thesis' (the values and where they come from: :data:`SOURCES`);
:func:`axis_uncertainty` spans the two effects that matter most for a state feedback with
pressure feedback, a delay of every measurement from 0 to 5 ms and a valve dead band from
0 to 5 %, for a Monte Carlo ranking of every controller.
"""

from __future__ import annotations

import dataclasses

from smismo.control import catalogue
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import AxisEffects, Scenario, Sensors, Timing, ValveEffects
from smismo.study.robustness import StudyDefinition
from smismo.study.uncertainty import Distribution, UncertainParameters
from smismo.units import BAR

__all__ = [
    "AXIS_DEAD_BAND",
    "AXIS_DELAY",
    "REALISTIC",
    "SOURCES",
    "axis_ranking_definition",
    "axis_uncertainty",
    "on_a_real_axis",
]

_PRESSURE_RANGE = (0.0, 250.0 * BAR)
REALISTIC = AxisEffects(
    sensors=Sensors.of(
        x_p={"delay": 1e-3, "step": 5e-6},
        v={"delay": 1e-3, "lag": 1e-3, "step": 1e-4},
        p_p={
            "delay": 1e-3,
            "lag": 1e-3,
            "bits": 12,
            "low": _PRESSURE_RANGE[0],
            "high": _PRESSURE_RANGE[1],
            "offset": 0.5 * BAR,
        },
        p_r={
            "delay": 1e-3,
            "lag": 1e-3,
            "bits": 12,
            "low": _PRESSURE_RANGE[0],
            "high": _PRESSURE_RANGE[1],
            "offset": -0.5 * BAR,
        },
    ),
    valves=ValveEffects(dead_band=0.03, flow_asymmetry=0.05, command_delay=1e-3),
    timing=Timing(jitter=2e-5, computation_delay=0.0),
)
"""A realistic axis for the thesis' machine (:data:`SOURCES` gives the reasons)."""

SOURCES: tuple[tuple[str, str, str], ...] = (
    (
        "every sensor: transport delay",
        "1 ms",
        "one cycle of a 1 kHz field bus between the sensor's converter and the controller "
        "(EtherCAT or PROFINET IRT at the thesis' 1 ms sample time)",
    ),
    (
        "pressure transmitters: lag, range, resolution",
        "1 ms; 0-250 bar; 12 bit (6.1 kPa); offset +-0.5 bar",
        "industrial thin-film transmitters state response times of about 1 ms and an "
        "accuracy of 0.25-0.5 % of span (0.6-1.25 bar at 250 bar); a PLC analog input card "
        "converts with 12 to 16 bits; a hose between cylinder and transducer adds dynamics "
        "(Klarecki and Rabsztyn, Sensors 23(16):7056)",
    ),
    (
        "velocity: lag, resolution",
        "1 ms; 0.1 mm/s",
        "a velocity differentiated from a position encoder and filtered; a 5 um encoder",
    ),
    (
        "valves: dead band, flow asymmetry, command delay",
        "3 %; +-5 %; 1 ms",
        "proportional valves with overlapped spools have 5-20 % overlap, a few per cent "
        "left after the driver's dead-band compensation (the thesis' MOOG D633, a "
        "servo-proportional valve, is near zero-lapped); flow curves of the two directions "
        "differ by a few per cent; the driver's electronics and the bus add a sample",
    ),
    (
        "controller: sample jitter",
        "20 us standard deviation",
        "a real-time task on a PLC or an embedded target at 1 kHz",
    ),
)
"""Each effect of :data:`REALISTIC`: what, the value, where the value comes from. The values
are typical of data sheets of their classes of device, not of one named product."""

AXIS_DELAY = (0.0, 5e-3)
"""Range of the Monte Carlo's delay of every measurement [s]."""
AXIS_DEAD_BAND = (0.0, 0.05)
"""Range of the Monte Carlo's valve dead band [-]."""
AXIS_SEED = 2021


def on_a_real_axis(scenario: Scenario) -> Scenario:
    """``scenario`` with :data:`REALISTIC` (named ``<name>, real axis``)."""
    return dataclasses.replace(scenario, name=f"{scenario.name}, real axis", axis=REALISTIC)


def axis_uncertainty() -> UncertainParameters:
    """Every measurement's delay and the valves' dead band, each uniform on its range.

    :data:`AXIS_DELAY` and :data:`AXIS_DEAD_BAND`; the other parameters nominal.
    """
    return UncertainParameters(
        sensor_delay=Distribution.uniform(*AXIS_DELAY),
        dead_band=Distribution.uniform(*AXIS_DEAD_BAND),
    )


def axis_ranking_definition(
    system: SystemParameters,
    condition: OperatingCondition,
    scenario: Scenario,
    samples: int,
    controllers: tuple[str, ...] | None = None,
) -> StudyDefinition:
    """The Monte Carlo of every controller over delay and dead band (:func:`axis_uncertainty`).

    With anti-windup where it applies, as the ranking of the ideal axis; every controller
    of the catalogue by default.
    """
    return StudyDefinition(
        kind="montecarlo",
        controllers=catalogue.names() if controllers is None else controllers,
        samples=samples,
        seed=AXIS_SEED,
        uncertainty=axis_uncertainty(),
        scenario=scenario,
        system=system,
        condition=condition,
        anti_windup=True,
    )
