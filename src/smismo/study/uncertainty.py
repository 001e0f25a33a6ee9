"""Uncertain parameters of a machine: distributions over ranges, sampled with a seed.

The parameters a controller must cope with on a real machine: the moved mass, the oil's
bulk modulus and air content, viscous and Coulomb friction, the load level (a factor on
the scenario's load profile), the supply pressure, the valves' flow gain (a factor on
both valves' nominal flow) and the sensor noise level. Each is fixed at its nominal value
or follows a :class:`Distribution`.

Examples
--------
>>> import numpy as np
>>> space = UncertainParameters(mass=Distribution.uniform(9e3, 15e3))
>>> values = space.sample(np.random.default_rng(1))
>>> 9e3 <= values["mass"] <= 15e3
True
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from smismo.errors import ConfigError, ParameterError
from smismo.params import ANY, NON_NEGATIVE, POSITIVE, Bound, SystemParameters
from smismo.scenario import AxisEffects, Scenario, Sensors, Timing, ValveEffects
from smismo.scenario.effects import MAX_DELAY

__all__ = [
    "AXIS_PARAMETERS",
    "PARAMETERS",
    "Distribution",
    "UncertainParameters",
    "apply",
    "apply_to_axis",
    "apply_to_scenario",
    "apply_to_system",
    "check_axis_draws",
    "default_uncertainty",
    "uncertainty_from_document",
    "uncertainty_to_document",
]

PARAMETERS: dict[str, tuple[str, Bound]] = {
    "mass": ("kg", POSITIVE),
    "bulk_modulus": ("Pa", POSITIVE),
    "air_content": ("-", Bound(0.0, 1.0, low_closed=True)),
    "viscous_friction": ("N s/m", NON_NEGATIVE),
    "coulomb_friction": ("N", NON_NEGATIVE),
    "load_level": ("-", ANY),
    "supply_pressure": ("Pa", POSITIVE),
    "valve_flow_gain": ("-", POSITIVE),
    "noise_level": ("-", NON_NEGATIVE),
    "sensor_delay": ("s", Bound(0.0, MAX_DELAY, low_closed=True, high_closed=True)),
    "sensor_lag": ("s", NON_NEGATIVE),
    "pressure_step": ("Pa", NON_NEGATIVE),
    "pressure_offset": ("Pa", ANY),
    "dead_band": ("-", Bound(0.0, 0.5, low_closed=True)),
    "flow_asymmetry": ("-", Bound(-0.5, 0.5, low_closed=True, high_closed=True)),
    "command_delay": ("s", Bound(0.0, MAX_DELAY, low_closed=True, high_closed=True)),
    "jitter": ("s", NON_NEGATIVE),
    "computation_delay": ("s", Bound(0.0, MAX_DELAY, low_closed=True, high_closed=True)),
    "pump_flow": ("m^3/s", POSITIVE),
    "supply_margin": ("Pa", POSITIVE),
    "pump_time_constant": ("s", POSITIVE),
}
"""Each uncertain parameter: its unit and the range its values must lie in."""
AXIS_PARAMETERS = (
    "sensor_delay",
    "sensor_lag",
    "pressure_step",
    "pressure_offset",
    "dead_band",
    "flow_asymmetry",
    "command_delay",
    "jitter",
    "computation_delay",
)
"""The uncertain parameters that are axis effects (:class:`smismo.scenario.AxisEffects`):
the delay and lag of every sensor, the quantisation step and the zero offset of both
pressure sensors, the valves' dead band, flow asymmetry and command delay, the sampling
jitter and the computation delay."""


@dataclass(frozen=True, slots=True)
class Distribution:
    """A distribution of one parameter.

    Attributes
    ----------
    kind : {"uniform", "normal"}
        Uniform on [low, high], or normal with mean ``low`` and standard deviation
        ``high`` truncated to mean +- 3 standard deviations.
    low, high : float
        Bounds (uniform) or mean and standard deviation (normal), in SI units.
    """

    kind: str
    low: float
    high: float

    @classmethod
    def uniform(cls, low: float, high: float) -> Distribution:
        """Uniform on [low, high]."""
        return cls("uniform", float(low), float(high))

    @classmethod
    def normal(cls, mean: float, std: float) -> Distribution:
        """Normal, truncated at 3 standard deviations."""
        return cls("normal", float(mean), float(std))

    def __post_init__(self) -> None:
        if self.kind not in ("uniform", "normal"):
            raise ParameterError(f"distribution {self.kind!r}: allowed uniform, normal")
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ParameterError("distribution bounds must be finite numbers")
        if self.kind == "uniform" and not self.low <= self.high:
            raise ParameterError(f"uniform [{self.low:g}, {self.high:g}]: need low <= high")
        if self.kind == "normal" and not self.high >= 0.0:
            raise ParameterError(f"normal standard deviation {self.high:g} must be >= 0")

    @property
    def support(self) -> tuple[float, float]:
        """Smallest and largest value the distribution can give."""
        if self.kind == "uniform":
            return self.low, self.high
        return self.low - 3.0 * self.high, self.low + 3.0 * self.high

    @property
    def nominal(self) -> float:
        """The centre: the mean, or the middle of the range."""
        return self.low if self.kind == "normal" else 0.5 * (self.low + self.high)

    def draw(self, generator: np.random.Generator) -> float:
        """One value from ``generator``."""
        if self.kind == "uniform":
            return float(generator.uniform(self.low, self.high))
        value = generator.normal(self.low, self.high)
        lowest, highest = self.support
        return float(min(max(value, lowest), highest))

    def levels(self, count: int) -> np.ndarray:
        """``count`` evenly spaced values over the support (for sensitivity studies)."""
        lowest, highest = self.support
        return np.linspace(lowest, highest, count) if count > 1 else np.array([self.nominal])


@dataclass(frozen=True, kw_only=True, slots=True)
class UncertainParameters:
    """Which parameters vary, and how; ``None`` keeps the nominal value.

    Attributes
    ----------
    mass, bulk_modulus, air_content : Distribution or None
        In SI units (kg, Pa, -).
    viscous_friction, coulomb_friction, supply_pressure : Distribution or None
        In SI units (N s/m, N, Pa).
    load_level : Distribution or None
        Factor on the scenario's load profile [-].
    valve_flow_gain : Distribution or None
        Factor on both valves' nominal flow [-].
    noise_level : Distribution or None
        Sensor noise standard deviation as a fraction of the operating values [-].
    sensor_delay, sensor_lag, pressure_step, pressure_offset, dead_band, flow_asymmetry, \
command_delay, jitter, computation_delay : Distribution or None
        The axis effects of :data:`AXIS_PARAMETERS` (s, s, Pa, Pa, -, -, s, s, s).
    pump_flow, supply_margin, pump_time_constant : Distribution or None
        The supply's pump flow Q_max [m^3/s], load-sensing margin [Pa] and displacement
        time constant [s] (:class:`smismo.supply.Supply`; they act on a supply of its own).
    """

    mass: Distribution | None = None
    bulk_modulus: Distribution | None = None
    air_content: Distribution | None = None
    viscous_friction: Distribution | None = None
    coulomb_friction: Distribution | None = None
    load_level: Distribution | None = None
    supply_pressure: Distribution | None = None
    valve_flow_gain: Distribution | None = None
    noise_level: Distribution | None = None
    sensor_delay: Distribution | None = None
    sensor_lag: Distribution | None = None
    pressure_step: Distribution | None = None
    pressure_offset: Distribution | None = None
    dead_band: Distribution | None = None
    flow_asymmetry: Distribution | None = None
    command_delay: Distribution | None = None
    jitter: Distribution | None = None
    computation_delay: Distribution | None = None
    pump_flow: Distribution | None = None
    supply_margin: Distribution | None = None
    pump_time_constant: Distribution | None = None

    def __post_init__(self) -> None:
        for name, distribution in self.items():
            unit, bound = PARAMETERS[name]
            lowest, highest = distribution.support
            if lowest not in bound or highest not in bound:
                raise ParameterError(
                    f"uncertainty.{name}: values from {lowest:g} to {highest:g} {unit} are out "
                    f"of range: allowed {bound}"
                )

    def items(self) -> list[tuple[str, Distribution]]:
        """The varying parameters and their distributions, in a fixed order."""
        return [
            (name, getattr(self, name)) for name in PARAMETERS if getattr(self, name) is not None
        ]

    @property
    def names(self) -> list[str]:
        """Names of the varying parameters."""
        return [name for name, _ in self.items()]

    def sample(self, generator: np.random.Generator) -> dict[str, float]:
        """One draw of every varying parameter (in the order of :data:`PARAMETERS`)."""
        return {name: distribution.draw(generator) for name, distribution in self.items()}

    def nominal(self) -> dict[str, float]:
        """The centre of every varying parameter."""
        return {name: distribution.nominal for name, distribution in self.items()}


def apply(
    values: Mapping[str, float], system: SystemParameters, scenario: Scenario
) -> tuple[SystemParameters, Scenario]:
    """The system and scenario with the drawn ``values`` put in.

    Raises
    ------
    ParameterError
        If a value is out of its parameter's range.
    """
    return apply_to_system(values, system), apply_to_scenario(values, scenario)


def apply_to_system(values: Mapping[str, float], system: SystemParameters) -> SystemParameters:
    """The system with the drawn plant parameters of ``values`` put in (see :func:`apply`)."""
    load = system.load
    fluid = system.fluid
    supply = system.supply
    if "mass" in values:
        load = dataclasses.replace(load, mass=values["mass"])
    if "viscous_friction" in values:
        load = dataclasses.replace(load, viscous_friction=values["viscous_friction"])
    if "coulomb_friction" in values:
        load = dataclasses.replace(load, coulomb_friction=values["coulomb_friction"])
    if "bulk_modulus" in values:
        fluid = dataclasses.replace(fluid, bulk_modulus=values["bulk_modulus"])
    if "air_content" in values:
        fluid = dataclasses.replace(fluid, air_content=values["air_content"])
    if "supply_pressure" in values:
        supply = dataclasses.replace(supply, supply_pressure=values["supply_pressure"])
    if "pump_flow" in values:
        supply = dataclasses.replace(supply, pump_flow=values["pump_flow"])
    if "supply_margin" in values:
        supply = dataclasses.replace(supply, margin=values["supply_margin"])
    if "pump_time_constant" in values:
        supply = dataclasses.replace(
            supply, displacement_time_constant=values["pump_time_constant"]
        )
    piston, rod = system.piston_valve, system.rod_valve
    if "valve_flow_gain" in values:
        factor = values["valve_flow_gain"]
        piston = dataclasses.replace(piston, nominal_flow=piston.nominal_flow * factor)
        rod = dataclasses.replace(rod, nominal_flow=rod.nominal_flow * factor)
    return dataclasses.replace(
        system, load=load, fluid=fluid, supply=supply, piston_valve=piston, rod_valve=rod
    )


def apply_to_scenario(values: Mapping[str, float], scenario: Scenario) -> Scenario:
    """The scenario with the drawn load level, noise level and axis effects put in."""
    if "load_level" in values:
        scenario = scenario.with_load_level(values["load_level"])
    if "noise_level" in values:
        scenario = dataclasses.replace(scenario, noise_level=values["noise_level"])
    if any(name in values for name in AXIS_PARAMETERS):
        scenario = dataclasses.replace(scenario, axis=apply_to_axis(values, scenario.axis))
    return scenario


def apply_to_axis(values: Mapping[str, float], effects: AxisEffects) -> AxisEffects:
    """The axis effects with the drawn ones of ``values`` (:data:`AXIS_PARAMETERS`) put in."""
    sensors = {}
    for name, sensor in effects.sensors.items():
        changes: dict[str, float] = {}
        if "sensor_delay" in values:
            changes["delay"] = values["sensor_delay"]
        if "sensor_lag" in values:
            changes["lag"] = values["sensor_lag"]
        if name in ("p_p", "p_r") and "pressure_step" in values:
            changes["step"] = values["pressure_step"]
        if name in ("p_p", "p_r") and "pressure_offset" in values:
            changes["offset"] = values["pressure_offset"]
        sensors[name] = dataclasses.replace(sensor, **changes) if changes else sensor
    valves: ValveEffects = dataclasses.replace(
        effects.valves,
        **{
            key: values[key]
            for key in ("dead_band", "flow_asymmetry", "command_delay")
            if key in values
        },
    )
    timing: Timing = dataclasses.replace(
        effects.timing,
        **{key: values[key] for key in ("jitter", "computation_delay") if key in values},
    )
    return AxisEffects(sensors=Sensors(**sensors), valves=valves, timing=timing)


def check_axis_draws(space: UncertainParameters, scenario: Scenario) -> None:
    """Raise :class:`ParameterError` unless every draw of the axis effects fits ``scenario``.

    The bounds of each parameter alone cannot say that a jitter fits the sample time, that
    the command and computation delays together stay within their range, or that a
    quantisation step can join the scenario's sensors: the lowest and the highest values
    of every varying axis parameter, together, are put into the scenario here.
    """
    varying = [(name, d) for name, d in space.items() if name in AXIS_PARAMETERS]
    for corner in (0, 1):
        values = {name: d.support[corner] for name, d in varying}
        if not values:
            return
        try:
            dataclasses.replace(scenario, axis=apply_to_axis(values, scenario.axis))
        except ParameterError as error:
            listed = ", ".join(f"{name} = {value:g}" for name, value in values.items())
            raise ParameterError(
                f"uncertainty: the draws {listed} do not fit the scenario: {error}"
            ) from None


def default_uncertainty() -> UncertainParameters:
    """Ranges an engineer qualifying the thesis' controllers might assume (all uniform).

    Mass 9-15 t, bulk modulus 1.2-1.8 GPa, air content 0-2 %, viscous friction 30-60 kN s/m,
    Coulomb friction 100-400 N, load level 0.8-1.2, supply 190-230 bar, valve flow gain
    0.9-1.1, sensor noise 5-15 %.
    """
    return UncertainParameters(
        mass=Distribution.uniform(9e3, 15e3),
        bulk_modulus=Distribution.uniform(1.2e9, 1.8e9),
        air_content=Distribution.uniform(0.0, 0.02),
        viscous_friction=Distribution.uniform(30e3, 60e3),
        coulomb_friction=Distribution.uniform(100.0, 400.0),
        load_level=Distribution.uniform(0.8, 1.2),
        supply_pressure=Distribution.uniform(190e5, 230e5),
        valve_flow_gain=Distribution.uniform(0.9, 1.1),
        noise_level=Distribution.uniform(0.05, 0.15),
    )


_FORM = "must be {uniform = [low, high]} or {normal = [mean, std]}"


def uncertainty_from_document(document: Mapping[str, Any], source: str) -> UncertainParameters:
    """Read ``[uncertainty]``: ``name = {uniform = [low, high]}`` or ``{normal = [mean, std]}``.

    Raises
    ------
    ConfigError
        Unknown parameters or malformed entries.
    ParameterError
        Ranges out of bounds (the message names the file).
    """
    values: dict[str, Distribution] = {}
    for name, entry in document.items():
        if name not in PARAMETERS:
            raise ConfigError(
                f"{source}: unknown uncertain parameter {name!r} (allowed: {', '.join(PARAMETERS)})"
            )
        if not isinstance(entry, dict) or len(entry) != 1:
            raise ConfigError(f"{source}: {name} {_FORM}")
        ((kind, bounds),) = entry.items()
        if kind not in ("uniform", "normal") or not isinstance(bounds, list) or len(bounds) != 2:
            raise ConfigError(f"{source}: {name} {_FORM}")
        try:
            values[name] = Distribution(kind, float(bounds[0]), float(bounds[1]))
        except (TypeError, ValueError) as error:
            raise ConfigError(f"{source}: {name}: {error}") from None
    try:
        return UncertainParameters(**values)
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None


def uncertainty_to_document(space: UncertainParameters) -> dict[str, dict[str, list[float]]]:
    """The inverse of :func:`uncertainty_from_document`."""
    return {name: {d.kind: [d.low, d.high]} for name, d in space.items()}
