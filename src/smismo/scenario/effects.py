"""What a real axis adds between the plant and the controller: sensors, valves, timing.

Each effect is zero by default (the ideal loop of the thesis). The model of each is the
one a data sheet describes:

- a sensor (:class:`PositionSensor`, :class:`VelocitySensor`, :class:`PressureSensor`)
  passes the physical signal through a first-order transducer lag, adds its zero offset
  and the scenario's white noise, converts it to the nearest level of a grid of ``step``
  through zero (or, with ``bits`` over the range ``[low, high]``, to the nearest of the
  converter's ``2^bits`` codes ``low + k step``, ``step = (high - low) / 2^bits``) and
  saturates it at its range; a transport delay (field bus, filter group delay) shifts what
  the controller reads by ``delay``;
- a valve (:class:`ValveEffects`) has an overlapped spool: no flow for openings within
  ``dead_band`` of centre, then the flow of the nominal characteristic rescaled so that a
  full command still gives the nominal flow; its flow gain differs between the two
  directions (``flow_asymmetry`` a: the opening towards supply passes ``1 + a``, the one
  towards tank ``1 - a`` times the nominal flow); its command arrives ``command_delay``
  late (field bus, driver electronics);
- the controller's sampling (:class:`Timing`) jitters (each sample instant off its grid
  point by a seeded normal draw, clipped to 3 standard deviations) and its commands leave
  ``computation_delay`` after the sample.

Examples
--------
>>> effects = AxisEffects(valves=ValveEffects(dead_band=0.03))
>>> effects.active
True
>>> AxisEffects().active
False
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

from smismo.errors import ParameterError
from smismo.params import ANY, NON_NEGATIVE, Bound, Validated, quantity

__all__ = [
    "AXIS_SECTIONS",
    "MAX_DELAY",
    "SIGNALS",
    "AxisEffects",
    "PositionSensor",
    "PressureSensor",
    "RodPressureSensor",
    "Sensor",
    "Sensors",
    "Timing",
    "ValveEffects",
    "VelocitySensor",
]

SIGNALS = ("x_p", "v", "p_p", "p_r")
"""The measured signals, in the order of the kernels' sensor arrays."""
MAX_DELAY = 1.0
"""Longest delay of a sensor or a command [s]."""
_DELAY = Bound(0.0, MAX_DELAY, low_closed=True, high_closed=True)
_BITS = Bound(0.0, 32.0, low_closed=True, high_closed=True)
AXIS_SECTIONS = ("sensors", "valves", "timing")
"""The scenario's keys that hold the axis effects."""


@dataclass(frozen=True, kw_only=True, slots=True)
class Sensor(Validated):
    """A sensor's dynamics and conversion; its subclasses give the signal's unit.

    Attributes
    ----------
    delay : float
        Transport delay [s], at most :data:`MAX_DELAY`.
    lag : float
        Time constant of the first-order transducer dynamics [s].
    step : float
        Quantisation step in the signal's unit (0: none).
    bits : float
        Resolution of the converter over ``[low, high]`` [-] (an integer; 0: none).
    offset : float
        Zero offset in the signal's unit.
    low, high : float or None
        Range of the sensor in the signal's unit: the reading saturates there.
    """

    section: ClassVar[str] = "sensors"
    delay: float = quantity(0.0, "s", _DELAY, doc="transport delay")
    lag: float = quantity(0.0, "s", NON_NEGATIVE, doc="transducer time constant")
    bits: float = quantity(0.0, "1", _BITS, doc="converter resolution over [low, high] (0: none)")

    def _check_relations(self) -> None:
        if self.bits != int(self.bits):
            self._fail("bits", "is not an integer: allowed 0 to 32 bits")
        step = getattr(self, "step")  # noqa: B009 - declared by the subclasses
        low, high = getattr(self, "low"), getattr(self, "high")  # noqa: B009
        if (low is None) != (high is None):
            raise ParameterError(f"{self.section}: give both low and high of the range, or none")
        if low is not None and not high > low:
            self._fail("high", f"must exceed low = {low:g}")
        if self.bits and low is None:
            self._fail("bits", "needs the range low and high it divides")
        if self.bits and step:
            self._fail("step", "cannot be given with bits: give the step or the bits")

    @property
    def quantisation(self) -> float:
        """The quantisation step in the signal's unit (0: none)."""
        step: float = getattr(self, "step")  # noqa: B009
        if self.bits:
            return float((getattr(self, "high") - getattr(self, "low")) / 2.0**self.bits)  # noqa: B009
        return step

    @property
    def active(self) -> bool:
        """Whether the sensor differs from an ideal one."""
        values = [getattr(self, item.name) for item in dataclasses.fields(self)]
        return any(value not in (None, 0.0) for value in values)


@dataclass(frozen=True, kw_only=True, slots=True)
class PositionSensor(Sensor):
    """The piston position's sensor (see :class:`Sensor`); its unit is m."""

    section: ClassVar[str] = "sensors.x_p"
    step: float = quantity(0.0, "m", NON_NEGATIVE, doc="quantisation step (0: none)")
    offset: float = quantity(0.0, "m", ANY, doc="zero offset")
    low: float | None = quantity(None, "m", ANY, doc="range, lower end", optional=True)
    high: float | None = quantity(None, "m", ANY, doc="range, upper end", optional=True)


@dataclass(frozen=True, kw_only=True, slots=True)
class VelocitySensor(Sensor):
    """The piston velocity's sensor (see :class:`Sensor`); its unit is m/s."""

    section: ClassVar[str] = "sensors.v"
    step: float = quantity(0.0, "m/s", NON_NEGATIVE, doc="quantisation step (0: none)")
    offset: float = quantity(0.0, "m/s", ANY, doc="zero offset")
    low: float | None = quantity(None, "m/s", ANY, doc="range, lower end", optional=True)
    high: float | None = quantity(None, "m/s", ANY, doc="range, upper end", optional=True)


@dataclass(frozen=True, kw_only=True, slots=True)
class PressureSensor(Sensor):
    """The piston chamber's pressure sensor (see :class:`Sensor`); its unit is Pa (gauge)."""

    section: ClassVar[str] = "sensors.p_p"
    step: float = quantity(0.0, "Pa", NON_NEGATIVE, doc="quantisation step (0: none)")
    offset: float = quantity(0.0, "Pa", ANY, doc="zero offset")
    low: float | None = quantity(None, "Pa", ANY, doc="range, lower end", optional=True)
    high: float | None = quantity(None, "Pa", ANY, doc="range, upper end", optional=True)


@dataclass(frozen=True, kw_only=True, slots=True)
class RodPressureSensor(PressureSensor):
    """The rod chamber's pressure sensor (see :class:`PressureSensor`)."""

    section: ClassVar[str] = "sensors.p_r"


_SENSOR_CLASSES: dict[str, type[Sensor]] = {
    "x_p": PositionSensor,
    "v": VelocitySensor,
    "p_p": PressureSensor,
    "p_r": RodPressureSensor,
}


@dataclass(frozen=True, kw_only=True, slots=True)
class Sensors:
    """The four sensors of the loop (ideal by default)."""

    x_p: Sensor = field(default_factory=PositionSensor)
    v: Sensor = field(default_factory=VelocitySensor)
    p_p: Sensor = field(default_factory=PressureSensor)
    p_r: Sensor = field(default_factory=RodPressureSensor)

    def __post_init__(self) -> None:
        for name in SIGNALS:
            value = getattr(self, name)
            if not isinstance(value, _SENSOR_CLASSES[name]):
                raise ParameterError(
                    f"sensors.{name} = {value!r} is not a {_SENSOR_CLASSES[name].__name__}"
                )

    @classmethod
    def of(cls, **changes: dict[str, float]) -> Sensors:
        """Sensors from keyword tables, e.g. ``Sensors.of(p_p={"delay": 0.002})``."""
        unknown = sorted(set(changes) - set(SIGNALS))
        if unknown:
            raise ParameterError(
                f"sensors.{unknown[0]}: no such signal (allowed: {', '.join(SIGNALS)})"
            )
        made = {name: _SENSOR_CLASSES[name](**values) for name, values in changes.items()}
        return cls(**made)

    def items(self) -> list[tuple[str, Sensor]]:
        """``(signal, sensor)`` in the order of :data:`SIGNALS`."""
        return [(name, getattr(self, name)) for name in SIGNALS]

    @property
    def active(self) -> bool:
        """Whether any sensor differs from an ideal one."""
        return any(sensor.active for _, sensor in self.items())


@dataclass(frozen=True, kw_only=True, slots=True)
class ValveEffects(Validated):
    """What a real valve adds to both valves' ideal characteristic.

    Attributes
    ----------
    dead_band : float
        Spool overlap as a fraction of the full opening [-], below 0.5.
    flow_asymmetry : float
        Relative difference of the flow gains towards supply (``1 + a``) and towards tank
        (``1 - a``) [-], within +-0.5.
    command_delay : float
        Delay of the command reaching the spool [s], at most :data:`MAX_DELAY`.
    """

    section: ClassVar[str] = "valves"
    dead_band: float = quantity(
        0.0, "1", Bound(0.0, 0.5, low_closed=True), doc="spool overlap / full opening"
    )
    flow_asymmetry: float = quantity(
        0.0, "1", Bound(-0.5, 0.5, low_closed=True, high_closed=True),
        doc="flow gain towards supply 1 + a, towards tank 1 - a",
    )  # fmt: skip
    command_delay: float = quantity(0.0, "s", _DELAY, doc="delay of the command to the spool")

    @property
    def active(self) -> bool:
        """Whether the valves differ from ideal ones."""
        return bool(self.dead_band or self.flow_asymmetry or self.command_delay)


@dataclass(frozen=True, kw_only=True, slots=True)
class Timing(Validated):
    """The controller's real-time behaviour.

    Attributes
    ----------
    jitter : float
        Standard deviation of each sample instant about its grid point [s] (clipped to 3
        standard deviations, which must stay below half a sample).
    computation_delay : float
        Time from a sample to its command leaving the controller [s], at most
        :data:`MAX_DELAY`.
    """

    section: ClassVar[str] = "timing"
    jitter: float = quantity(0.0, "s", NON_NEGATIVE, doc="std of the sample instants")
    computation_delay: float = quantity(0.0, "s", _DELAY, doc="sample to command")

    @property
    def active(self) -> bool:
        """Whether the timing differs from the ideal one."""
        return bool(self.jitter or self.computation_delay)


@dataclass(frozen=True, kw_only=True, slots=True)
class AxisEffects:
    """Sensors, valves and timing of a real axis (every effect zero by default)."""

    sensors: Sensors = field(default_factory=Sensors)
    valves: ValveEffects = field(default_factory=ValveEffects)
    timing: Timing = field(default_factory=Timing)

    @property
    def active(self) -> bool:
        """Whether any effect is on."""
        return self.sensors.active or self.valves.active or self.timing.active

    @property
    def command_delay(self) -> float:
        """Total delay from a sample to its command reaching the spool [s]."""
        return self.valves.command_delay + self.timing.computation_delay

    def check(self, sample_time: float) -> None:
        """Raise :class:`ParameterError` if the timing does not fit ``sample_time`` [s]."""
        if 3.0 * self.timing.jitter >= 0.5 * sample_time:
            raise ParameterError(
                f"timing.jitter = {self.timing.jitter:g} s is out of range: allowed "
                f"[0, {sample_time / 6.0:g}) s (3 standard deviations below half the sample "
                f"time {sample_time:g} s)"
            )
        if not math.isfinite(self.command_delay) or self.command_delay > MAX_DELAY:
            raise ParameterError(
                f"valves.command_delay + timing.computation_delay = {self.command_delay:g} s "
                f"is out of range: allowed [0, {MAX_DELAY:g}] s"
            )
