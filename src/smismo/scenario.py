"""Test scenarios for the controllers (thesis 7.1, 7.9, 7.10): references, load, noise.

A :class:`Scenario` says what the closed loop is asked to do: the velocity reference (holds
and sines), the rod-pressure reference, the external force over time, the mounting, the
sensor noise and its seed, the duration and the controller's sample time. The thesis shows
its profiles only as figures (7.1, 7.29, 7.30), so smismo defines its own, written down in
:data:`PRESETS` and the README, and every run is reproducible from its seed.

Examples
--------
>>> scenario = preset("thesis-horizontal")
>>> scenario.samples, scenario.velocity_reference_at([0.0, 2.5]).tolist()
(20000, [0.03, -0.03])
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo._atomic import write_text_atomic
from smismo.errors import ConfigError, ParameterError
from smismo.units import BAR, KILONEWTON

__all__ = [
    "PRESETS",
    "LoadProfile",
    "ReferenceSegment",
    "Scenario",
    "dumps_scenario",
    "load_scenario",
    "preset",
    "save_scenario",
]


def _finite(name: str, value: object, *, low: float = -math.inf, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} is not a finite number")
    number = float(value)
    if number < low or (low_open and number == low):
        bracket = "(" if low_open else "["
        raise ParameterError(f"{name} = {number:g} is out of range: allowed {bracket}{low:g}, inf)")
    return number


@dataclass(frozen=True, kw_only=True, slots=True)
class ReferenceSegment:
    """One piece of the velocity reference: ``value + amplitude sin(frequency (t - start))``.

    It holds from ``start`` until the next segment starts.

    Attributes
    ----------
    start : float
        Start time [s].
    value : float
        Constant part [m/s].
    amplitude : float
        Amplitude of the sine [m/s].
    frequency : float
        Angular frequency of the sine [rad/s].
    """

    start: float
    value: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _finite("velocity_reference.start", self.start, low=0.0))
        for name in ("value", "amplitude"):
            object.__setattr__(
                self, name, _finite(f"velocity_reference.{name}", getattr(self, name))
            )
        object.__setattr__(
            self, "frequency", _finite("velocity_reference.frequency", self.frequency, low=0.0)
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class LoadProfile:
    """External force over time: piecewise linear through the points, constant beyond.

    Attributes
    ----------
    times : tuple of float
        Strictly increasing times [s].
    forces : tuple of float
        Force at each time [N], opposing positive motion.
    """

    times: tuple[float, ...]
    forces: tuple[float, ...]

    def __post_init__(self) -> None:
        times = tuple(_finite("load.times", t, low=0.0) for t in self.times)
        forces = tuple(_finite("load.forces", f) for f in self.forces)
        if not times or len(times) != len(forces):
            raise ParameterError("load: times and forces need the same, non-zero length")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ParameterError("load.times must be strictly increasing [s]")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "forces", forces)

    @classmethod
    def constant(cls, force: float) -> LoadProfile:
        """A constant force [N]."""
        return cls(times=(0.0,), forces=(force,))

    def at(self, time: ArrayLike) -> NDArray[np.float64]:
        """The force at ``time`` [s] in N."""
        return np.asarray(np.interp(np.asarray(time, dtype=float), self.times, self.forces))


@dataclass(frozen=True, kw_only=True, slots=True)
class Scenario:
    """What the closed loop is asked to do.

    Attributes
    ----------
    name : str
    duration : float
        Simulated time [s].
    sample_time : float
        Controller sample time [s] (1 ms).
    velocity_reference : tuple of ReferenceSegment
        The first starts at 0 s.
    rod_pressure_reference : float
        Rod-side pressure reference [Pa] (constant).
    load : LoadProfile
        External force [N].
    vertical : bool
        Mount the cylinder vertically (extending upwards).
    noise_level : float
        Standard deviation of the white measurement noise on v, p_p and p_r, as a
        fraction of their values at the linearisation point [-] (0.1: the thesis' 10 %).
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``).
    start_position : float or None
        Piston position at t = 0 [m]; mid-stroke by default.
    metrics_step : float or None
        Time of the velocity step the step metrics are taken on [s]; the first step of
        the reference by default (the thesis' tables use the step at 8 s).
    valve_limits : bool
        Clip the valve commands to [-1, 1]. Off only for idealised studies: the thesis'
        linear-model comparison (its Table 7.4) is reproduced without the limits.
    """

    name: str = "custom"
    duration: float = 20.0
    sample_time: float = 1.0e-3
    velocity_reference: tuple[ReferenceSegment, ...] = field(
        default_factory=lambda: (ReferenceSegment(start=0.0, value=0.03),)
    )
    rod_pressure_reference: float = 20.0 * BAR
    load: LoadProfile = field(default_factory=lambda: LoadProfile.constant(100.0 * KILONEWTON))
    vertical: bool = False
    noise_level: float = 0.0
    seed: int = 0
    start_position: float | None = None
    metrics_step: float | None = None
    valve_limits: bool = True

    def __post_init__(self) -> None:
        duration = _finite("scenario.duration", self.duration, low=0.0, low_open=True)
        sample_time = _finite("scenario.sample_time", self.sample_time, low=0.0, low_open=True)
        if sample_time > duration:
            raise ParameterError(
                f"scenario.sample_time = {sample_time:g} s is out of range: allowed (0, duration]"
            )
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "sample_time", sample_time)
        segments = tuple(self.velocity_reference)
        if not segments or segments[0].start != 0.0:
            raise ParameterError("velocity_reference: the first segment must start at 0 s")
        if any(b.start <= a.start for a, b in itertools.pairwise(segments)):
            raise ParameterError("velocity_reference: segment starts must increase")
        object.__setattr__(self, "velocity_reference", segments)
        object.__setattr__(
            self,
            "rod_pressure_reference",
            _finite("scenario.rod_pressure_reference", self.rod_pressure_reference, low=0.0),
        )
        object.__setattr__(
            self, "noise_level", _finite("scenario.noise_level", self.noise_level, low=0.0)
        )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(
                f"scenario.seed = {self.seed!r} is out of range: allowed [0, inf) integers"
            )
        for flag in ("vertical", "valve_limits"):
            if not isinstance(getattr(self, flag), bool):
                raise ParameterError(
                    f"scenario.{flag} = {getattr(self, flag)!r} is not true or false"
                )
        if self.start_position is not None:
            object.__setattr__(
                self,
                "start_position",
                _finite("scenario.start_position", self.start_position, low=0.0),
            )
        if self.metrics_step is not None:
            chosen = _finite("scenario.metrics_step", self.metrics_step, low=0.0)
            steps = self.step_times()
            if not np.any(np.isclose(steps, chosen)):
                listed = ", ".join(f"{t:g}" for t in steps) or "none"
                raise ParameterError(
                    f"scenario.metrics_step = {chosen:g} s is not a step of the velocity "
                    f"reference (steps at: {listed} s)"
                )
            object.__setattr__(self, "metrics_step", chosen)

    @property
    def measured_step(self) -> float | None:
        """The step the step metrics are taken on [s], or None if the reference has none."""
        if self.metrics_step is not None:
            return self.metrics_step
        steps = self.step_times()
        return float(steps[0]) if steps.size else None

    @property
    def samples(self) -> int:
        """Number of controller samples N."""
        return round(self.duration / self.sample_time)

    def time(self) -> NDArray[np.float64]:
        """Sample times t_k = k T [s], shape (N,)."""
        return self.sample_time * np.arange(self.samples, dtype=np.float64)

    def velocity_reference_at(self, time: ArrayLike) -> NDArray[np.float64]:
        """The velocity reference [m/s] at ``time`` [s]."""
        t = np.asarray(time, dtype=float)
        starts = np.array([s.start for s in self.velocity_reference])
        index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        value = np.array([s.value for s in self.velocity_reference])[index]
        amplitude = np.array([s.amplitude for s in self.velocity_reference])[index]
        frequency = np.array([s.frequency for s in self.velocity_reference])[index]
        return np.asarray(value + amplitude * np.sin(frequency * (t - starts[index])))

    def references(self) -> NDArray[np.float64]:
        """References ``[v_ref, p_r,ref]`` at every sample (SI units), shape (N, 2)."""
        t = self.time()
        return np.column_stack(
            [self.velocity_reference_at(t), np.full(t.size, self.rod_pressure_reference)]
        )

    def forces(self) -> NDArray[np.float64]:
        """External force at every sample [N], shape (N,)."""
        return self.load.at(self.time())

    def noise(
        self,
        scale: ArrayLike,
        seed: int | Sequence[int] | None = None,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """White Gaussian measurement noise on ``[v, p_p, p_r]``, shape (N, 3).

        Parameters
        ----------
        scale : array_like, shape (3,)
            Magnitudes of v [m/s], p_p [Pa] and p_r [Pa] the noise level refers to.
        seed : int or sequence of int, optional
            Overrides the scenario's seed (a sequence is entropy for ``default_rng``).
        out : ndarray, shape (N, 3), optional
            Receives the noise (C-contiguous float64), e.g. a slot of a batch's array; the
            same numbers as without it.
        """
        generator = np.random.default_rng(self.seed if seed is None else seed)
        factor = self.noise_level * np.abs(np.asarray(scale, dtype=float))
        if out is None:
            return np.asarray(generator.standard_normal((self.samples, 3)) * factor)
        if out.shape != (self.samples, 3):
            raise ValueError(f"out has shape {out.shape}: allowed ({self.samples}, 3)")
        generator.standard_normal(out=out)
        out *= factor
        return out

    def step_times(self) -> NDArray[np.float64]:
        """Times [s] within the run at which the velocity reference jumps (between holds)."""
        times = []
        for before, after in itertools.pairwise(self.velocity_reference):
            jumps = (
                before.amplitude == 0.0 and after.amplitude == 0.0 and before.value != after.value
            )
            if jumps and after.start < self.duration:
                times.append(after.start)
        return np.array(times)


# --- the thesis scenarios ----------------------------------------------------------------

_STEP = 0.03
"""Velocity step level [m/s] (thesis 7.1: within +-0.03 m/s)."""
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
THESIS_NOISE_LEVEL = 0.1
"""10 % white noise on velocity and pressures (thesis figure 7.30)."""

_CAPACITY_STEP = 0.06
"""Velocity steps of the valve-capacity scenario [m/s]: out of the valves' reach against
100 kN while holding 20 bar (the rod valve would open to 1.17), and at 97 % of the piston
valve's inwards."""
_STROKE_MARGIN = 0.02
"""Distance kept from the end stops by the full-stroke scenario [m]."""
_STROKE_SPEED = 0.05
"""Speed of the full-stroke scenario [m/s]."""
_TRAVEL = (1.856 - 2 * _STROKE_MARGIN) / _STROKE_SPEED
"""Time of one full-stroke pass of the thesis cylinder at that speed [s]."""

PRESETS: dict[str, Scenario] = {
    "thesis-linear": Scenario(
        name="thesis-linear",
        velocity_reference=THESIS_VELOCITY_REFERENCE,
        load=LoadProfile.constant(100e3),
        metrics_step=8.0,
        valve_limits=False,
    ),
    "thesis-horizontal": Scenario(
        name="thesis-horizontal",
        velocity_reference=THESIS_VELOCITY_REFERENCE,
        load=THESIS_LOAD,
        noise_level=THESIS_NOISE_LEVEL,
        seed=2020,
        metrics_step=8.0,
    ),
    "thesis-vertical": Scenario(
        name="thesis-vertical",
        velocity_reference=THESIS_VELOCITY_REFERENCE,
        load=THESIS_LOAD,
        vertical=True,
        noise_level=THESIS_NOISE_LEVEL,
        seed=2020,
        metrics_step=8.0,
    ),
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
        load=LoadProfile.constant(100e3),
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
        load=LoadProfile.constant(100e3),
        noise_level=THESIS_NOISE_LEVEL,
        seed=2020,
    ),
}
"""The thesis' test scenarios: the linear comparison (Table 7.4: constant linearisation
load, no noise and, as the thesis' numbers show, no valve limits: FSF-I asks for openings
up to 2 on its steps) and the nonlinear ones horizontal and vertical (Tables 7.6, 7.8);
``valve-capacity``: steps between +-0.06 m/s against 100 kN without noise, where the valve
limits hold for seconds; and ``full-stroke``: from 0.02 m out to L - 0.02 m and back at
0.05 m/s against 100 kN with 10 % noise, where the dynamics change several-fold along
the way."""


def preset(name: str) -> Scenario:
    """The preset scenario ``name`` (a key of :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ParameterError(f"unknown scenario {name!r}: allowed {', '.join(PRESETS)}")
    return PRESETS[name]


# --- TOML -------------------------------------------------------------------------------

_TOP_KEYS = {item.name for item in dataclasses.fields(Scenario)}
_SEGMENT_KEYS = {item.name for item in dataclasses.fields(ReferenceSegment)}


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read a scenario from TOML (as written by :func:`save_scenario`).

    Raises
    ------
    ConfigError
        Missing or malformed file, unknown keys.
    ParameterError
        Values out of range (the message names the file).
    """
    source = Path(path)
    try:
        document = tomllib.loads(source.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such scenario file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{source}: cannot read the scenario file ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML ({error})") from None
    return _from_document(document, str(source))


def _reject_unknown(source: str, keys: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(keys) - allowed)
    if unknown:
        listed = ", ".join(sorted(allowed))
        raise ConfigError(f"{source}: unknown key {unknown[0]!r} in {where} (allowed: {listed})")


def _from_document(document: dict[str, Any], source: str) -> Scenario:
    _reject_unknown(source, document, _TOP_KEYS, "the scenario")
    values = dict(document)
    try:
        if "velocity_reference" in values:
            segments = values["velocity_reference"]
            if not isinstance(segments, list) or not all(isinstance(s, dict) for s in segments):
                raise ConfigError(
                    f"{source}: velocity_reference must be a list of [[velocity_reference]] tables"
                )
            for segment in segments:
                _reject_unknown(source, segment, _SEGMENT_KEYS, "[[velocity_reference]]")
            values["velocity_reference"] = tuple(ReferenceSegment(**s) for s in segments)
        if "load" in values:
            load = values["load"]
            if not isinstance(load, dict) or set(load) != {"times", "forces"}:
                raise ConfigError(f"{source}: [load] needs exactly the keys times and forces")
            values["load"] = LoadProfile(times=tuple(load["times"]), forces=tuple(load["forces"]))
        return Scenario(**values)
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None
    except TypeError as error:
        raise ConfigError(f"{source}: {error}") from None


def dumps_scenario(scenario: Scenario) -> str:
    """Render a scenario as commented TOML (SI units)."""
    lines = [
        "# smismo scenario: what the closed loop is asked to do. SI units.",
        f"name = {scenario.name!r}".replace("'", '"'),
        f"duration = {scenario.duration!r}  # [s]",
        f"sample_time = {scenario.sample_time!r}  # [s] controller sample time",
        f"rod_pressure_reference = {scenario.rod_pressure_reference!r}  # [Pa] "
        f"(= {scenario.rod_pressure_reference / BAR:g} bar)",
        f"vertical = {'true' if scenario.vertical else 'false'}  # mounting, extending upwards",
        f"valve_limits = {'true' if scenario.valve_limits else 'false'}  # clip commands to +-1",
        f"noise_level = {scenario.noise_level!r}  # [-] std of the sensor noise / operating value",
        f"seed = {scenario.seed}  # noise generator seed",
    ]
    if scenario.start_position is not None:
        lines.append(f"start_position = {scenario.start_position!r}  # [m]")
    if scenario.metrics_step is not None:
        lines.append(
            f"metrics_step = {scenario.metrics_step!r}  # [s] step the metrics are taken on"
        )
    lines.append("")
    lines.append("# velocity reference: value + amplitude sin(frequency (t - start)) from start on")
    for segment in scenario.velocity_reference:
        lines += [
            "[[velocity_reference]]",
            f"start = {segment.start!r}  # [s]",
            f"value = {segment.value!r}  # [m/s]",
        ]
        if segment.amplitude or segment.frequency:
            lines += [
                f"amplitude = {segment.amplitude!r}  # [m/s]",
                f"frequency = {segment.frequency!r}  # [rad/s]",
            ]
    lines += [
        "",
        "# external force, piecewise linear through the points, constant beyond",
        "[load]",
        f"times = {_list(scenario.load.times)}  # [s]",
        f"forces = {_list(scenario.load.forces)}  # [N]",
        "",
    ]
    return "\n".join(lines)


def _list(values: Sequence[float]) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def save_scenario(scenario: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write a scenario file atomically."""
    try:
        return write_text_atomic(path, dumps_scenario(scenario))
    except OSError as error:
        raise ConfigError(f"{path}: cannot write the scenario file ({error})") from None
