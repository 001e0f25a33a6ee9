"""What the closed loop is asked to do: references, load, noise, mounting, timing.

Every number is a field declared with its unit and range (:func:`smismo.params.quantity`),
checked when a scenario is made, as the system's parameters are.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo._noise import fill_noise, noise_key
from smismo.control.controller import DEFAULT_TRACKING_TIME
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME
from smismo.errors import ParameterError
from smismo.openloop import check_samples
from smismo.params import ANY, NON_NEGATIVE, POSITIVE, OperatingCondition, Validated, quantity
from smismo.scenario.effects import AxisEffects

__all__ = ["LoadProfile", "ReferenceSegment", "Scenario"]

_JITTER_STREAM = 0x6A17
"""Appended to a seed's entropy for the timing jitter's draws (apart from the noise's)."""
_LINEARISATION = OperatingCondition()
"""The thesis' linearisation point: the default reference and load."""


@dataclass(frozen=True, kw_only=True, slots=True)
class ReferenceSegment(Validated):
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

    section: ClassVar[str] = "velocity_reference"
    start: float = quantity(0.0, "s", NON_NEGATIVE, doc="start time")
    value: float = quantity(0.0, "m/s", ANY, doc="constant part")
    amplitude: float = quantity(0.0, "m/s", ANY, doc="amplitude of the sine")
    frequency: float = quantity(0.0, "rad/s", NON_NEGATIVE, doc="angular frequency of the sine")


def _finite(name: str, value: object, *, low: float = -math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} is not a finite number")
    number = float(value)
    if number < low:
        raise ParameterError(f"{name} = {number:g} is out of range: allowed [{low:g}, inf)")
    return number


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

    def scaled(self, factor: float) -> LoadProfile:
        """The profile with every force multiplied by ``factor`` [-]."""
        return LoadProfile(times=self.times, forces=tuple(f * factor for f in self.forces))

    def at(self, time: ArrayLike) -> NDArray[np.float64]:
        """The force at ``time`` [s] in N."""
        return np.asarray(np.interp(np.asarray(time, dtype=float), self.times, self.forces))


@dataclass(frozen=True, kw_only=True, slots=True)
class Scenario(Validated):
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
        Seed of the noise (its key, :meth:`noise_key`; the timing jitter's own stream
        ``numpy.random.default_rng``).
    start_position : float or None
        Piston position at t = 0 [m]; mid-stroke by default.
    metrics_step : float or None
        Time of the velocity step the step metrics are taken on [s]; the first step of
        the reference by default (the thesis' tables use the step at 8 s).
    valve_limits : bool
        Clip the valve commands to [-1, 1]. Off only for idealised studies: the thesis'
        linear-model comparison (its Table 7.4) is reproduced without the limits.
    tracking_time : float
        Time constant of the controllers' anti-windup T_t [s], where it is on.
    axis : AxisEffects
        What a real axis adds: sensor delay, lag, quantisation and offset, valve dead
        band, flow asymmetry and command delay, sampling jitter and computation delay
        (:mod:`smismo.scenario.effects`); none by default.
    """

    section: ClassVar[str] = "scenario"
    name: str = "custom"
    duration: float = quantity(20.0, "s", POSITIVE, doc="simulated time")
    sample_time: float = quantity(
        DEFAULT_SAMPLE_TIME, "s", POSITIVE, doc="controller sample time, at most the duration"
    )
    velocity_reference: tuple[ReferenceSegment, ...] = field(
        default_factory=lambda: (ReferenceSegment(start=0.0, value=_LINEARISATION.velocity),)
    )
    rod_pressure_reference: float = quantity(
        _LINEARISATION.rod_pressure, "Pa", NON_NEGATIVE, doc="rod-side pressure reference"
    )
    load: LoadProfile = field(
        default_factory=lambda: LoadProfile.constant(_LINEARISATION.external_force)
    )
    vertical: bool = False
    noise_level: float = quantity(
        0.0, "1", NON_NEGATIVE, doc="std of the sensor noise / value at the linearisation point"
    )
    seed: int = 0
    start_position: float | None = quantity(
        None, "m", NON_NEGATIVE, doc="piston position at t = 0 (omit for mid-stroke)",
        optional=True,
    )  # fmt: skip
    metrics_step: float | None = quantity(
        None, "s", NON_NEGATIVE, doc="velocity step the step metrics are taken on (omit: the "
        "first)", optional=True,
    )  # fmt: skip
    valve_limits: bool = True
    tracking_time: float = quantity(
        DEFAULT_TRACKING_TIME, "s", POSITIVE, doc="anti-windup time constant of the controllers"
    )
    axis: AxisEffects = field(default_factory=AxisEffects)

    def _check_relations(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"scenario.name = {self.name!r} is not a name (a non-empty text)")
        if self.sample_time > self.duration:
            self._fail(
                "sample_time", f"out of range: allowed (0, duration] = (0, {self.duration:g}] s"
            )
        check_samples(
            self.duration / self.sample_time,
            f"scenario.duration = {self.duration:g} s at {self.sample_time:g} s a sample",
        )
        segments = tuple(self.velocity_reference)
        if not all(isinstance(s, ReferenceSegment) for s in segments):
            raise ParameterError("velocity_reference: a list of [[velocity_reference]] segments")
        if not segments or segments[0].start != 0.0:
            raise ParameterError("velocity_reference: the first segment must start at 0 s")
        if any(b.start <= a.start for a, b in itertools.pairwise(segments)):
            raise ParameterError("velocity_reference: segment starts must increase")
        object.__setattr__(self, "velocity_reference", segments)
        if not isinstance(self.axis, AxisEffects):
            raise ParameterError(f"scenario.axis = {self.axis!r} is not a set of axis effects")
        self.axis.check(self.sample_time)
        if not isinstance(self.load, LoadProfile):
            raise ParameterError(f"scenario.load = {self.load!r} is not a load profile")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(
                f"scenario.seed = {self.seed!r} is out of range: allowed [0, inf) integers"
            )
        if self.metrics_step is not None:
            steps = self.step_times()
            if not np.any(np.isclose(steps, self.metrics_step)):
                listed = ", ".join(f"{t:g}" for t in steps) or "none"
                raise ParameterError(
                    f"scenario.metrics_step = {self.metrics_step:g} s is not a step of the "
                    f"velocity reference (steps at: {listed} s)"
                )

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

    def with_load_level(self, factor: float) -> Scenario:
        """The scenario with its load profile scaled by ``factor`` [-]."""
        return dataclasses.replace(self, load=self.load.scaled(factor))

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

    def noise_factors(self, scale: ArrayLike) -> NDArray[np.float64]:
        """Standard deviations of the noise on ``[v, p_p, p_r]`` (SI units), shape (3,).

        The noise level times the magnitudes ``scale`` [m/s, Pa, Pa] it refers to.
        """
        return np.asarray(self.noise_level * np.abs(np.asarray(scale, dtype=float)))

    def noise_key(self, seed: int | Sequence[int] | None = None) -> int:
        """The counter-based noise key [-] of ``seed`` (the scenario's by default).

        See :mod:`smismo._noise`: the noise of sample ``k`` is a pure function of the key
        and ``k`` (SplitMix64 counters ``2 k`` and ``2 k + 1``, Box-Muller pairs), drawn
        where it is needed (the batch kernel draws it in its loop), the same numbers on
        every engine.
        """
        return noise_key(self.seed if seed is None else seed)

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
            Overrides the scenario's seed (a sequence is entropy for
            ``numpy.random.SeedSequence``, :meth:`noise_key`).
        out : ndarray, shape (N, 3), optional
            Receives the noise (C-contiguous float64); the same numbers as without it.
        """
        if out is None:
            out = np.empty((self.samples, 3))
        elif out.shape != (self.samples, 3):
            raise ValueError(f"out has shape {out.shape}: allowed ({self.samples}, 3)")
        fill_noise(np.uint64(self.noise_key(seed)), self.noise_factors(scale), out)
        return out

    def sample_offsets(self, seed: int | Sequence[int] | None = None) -> NDArray[np.float64]:
        """Each sample instant's offset from its grid point, in samples, shape (N + 1,).

        Normal draws of the timing jitter (clipped to 3 standard deviations) from their
        own stream of ``seed`` (the scenario's by default), apart from the noise's; zeros
        without jitter. The last entry is the instant that ends the run.
        """
        jitter = self.axis.timing.jitter / self.sample_time
        if jitter == 0.0:
            return np.zeros(self.samples + 1)
        chosen = self.seed if seed is None else seed
        entropy = [chosen] if isinstance(chosen, int) else list(chosen)
        generator = np.random.default_rng([*entropy, _JITTER_STREAM])
        draws = generator.standard_normal(self.samples + 1)
        return np.asarray(np.clip(draws, -3.0, 3.0) * jitter)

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
