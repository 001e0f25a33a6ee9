"""A controller that switches metering modes on the fly, with a planned pressure level.

:func:`metered_controller` designs the controller once per metering mode, each at its own
operating point: the mode's valve lines, a velocity it holds, a load inside its range and
the planned rod pressure (:class:`~smismo.control.metering_modes.PressurePlanner`). Each sample the
session

1. filters the measurements (first order, the supervisor's ``load_filter``) and estimates
   the load from the quasi-static force balance,
   ``F = A_p p_p - A_r p_r - B_v v - F_c sign(v) - m g sin(inclination)``;
2. lets the :class:`~smismo.control.metering_modes.ModeSupervisor` pick the mode;
3. moves the rod-pressure reference towards the planner's target at its rate limit;
4. runs the mode's law and keeps each valve on the mode's line (anti-windup, where on,
   takes that limit back into the integrators as any clipping).

A switch between modes of one direction changes one valve's line. The rod pressure is first
brought to the next mode's level within the present mode (the *approach*), then the valve
crosses to its new line at the opening that passes the same flow at the filtered pressures
(so the flow does not jump though the command does), and the next mode's law starts from
the state that holds that command (bumpless, :meth:`Controller.bumpless_state`). A change
of direction switches at once to the direction's powered mode, bumpless in the same way.

Examples
--------
>>> from smismo.params import OperatingCondition, SystemParameters
>>> controller = metered_controller("lqi", SystemParameters(), OperatingCondition())
>>> controller.name, sorted(controller.laws)[:2]
('lqi-modes', ['extension', 'high-side regeneration'])
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from smismo import plant
from smismo._jit import bound_entry
from smismo.analysis.mode_ranges import MODES, OVER_PRESSURE, force_range
from smismo.control.catalogue import design, designed_at_one_point, entry
from smismo.control.controller import (
    COMMAND_LIMIT,
    DEFAULT_TRACKING_TIME,
    Controller,
    ControllerSession,
    Sample,
)
from smismo.control.metering_modes import (
    MODE_NAMES,
    ModeSupervisor,
    PressurePlanner,
    powered,
    valve_box,
)
from smismo.control.model import design_model
from smismo.control.realisation import Realisation, realise
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, Domain
from smismo.errors import ParameterError, UnreachableOperatingPoint
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import Line, find_operating_point

__all__ = ["MODES_SUFFIX", "MeteredController", "MeteredSession", "metered_controller"]

MODES_SUFFIX = "-modes"
"""Added to the base controller's name: ``lqi-modes``."""
_SLOWER = (1.0, 0.5, 0.25)
"""Fractions of the design speed tried for a mode that does not hold the full one."""


@dataclass(frozen=True, kw_only=True, slots=True)
class MeteredController(Controller):
    """Laws per metering mode, a pressure planner and a mode supervisor.

    The fields of :class:`~smismo.control.controller.Controller` are the extension law's
    (the margins, the bumpless start and the report read them), and:

    Attributes
    ----------
    laws : dict of str to Realisation
        The law of each mode it may use, designed at the mode's own operating point.
    system : SystemParameters
        The nominal system, mounted as it will run (the planner's and the load
        estimate's model).
    planner : PressurePlanner
    supervisor : ModeSupervisor
    """

    laws: dict[str, Realisation] = field(default_factory=dict)
    system: SystemParameters = field(default_factory=SystemParameters)
    planner: PressurePlanner = field(default_factory=PressurePlanner)
    supervisor: ModeSupervisor = field(default_factory=ModeSupervisor)

    def session(self, limit: float = COMMAND_LIMIT) -> MeteredSession:
        """A run: the supervisor, the planner and the laws sample by sample."""
        return MeteredSession(self, limit)


def _design_point(
    mode: str, system: SystemParameters, planner: PressurePlanner, condition: OperatingCondition
) -> tuple[float, float] | None:
    """A velocity [m/s] and load [N] ``mode`` holds, or None.

    The condition's speed (or less) and its load where the mode holds it, else the middle
    of the mode's force range.
    """
    direction = MODES[mode].direction
    for fraction in _SLOWER:
        velocity = direction * abs(condition.velocity) * fraction
        low, high = force_range(mode, system, velocity, planner.cavitation_margin,
                                planner.opening, planner.least_drop)  # fmt: skip
        if not low <= high:
            continue
        force = condition.external_force
        return velocity, force if low <= force <= high else 0.5 * (low + high)
    return None


def metered_controller(
    name: str,
    system: SystemParameters,
    condition: OperatingCondition,
    *,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    domain: Domain = "discrete",
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
    planner: PressurePlanner | None = None,
    supervisor: ModeSupervisor | None = None,
    suffix: str = MODES_SUFFIX,
) -> MeteredController:
    """Design ``name`` once per metering mode and put the supervisor over them.

    Parameters
    ----------
    name : str
        A controller designed at one point (:func:`smismo.control.catalogue.design`):
        ``fsf``, ``fsf-i``, ``lqr``, ``lqi``, ``lqg-i`` or ``hinf``.
    system : SystemParameters
        The nominal system, mounted as it will run.
    condition : OperatingCondition
        The design speed and load; each mode is designed at this speed (or half or a
        quarter of it where the mode does not hold it) and this load (or the middle of
        the mode's force range), at the planned rod pressure, mid-stroke.
    sample_time, domain, anti_windup, tracking_time
        As for :func:`smismo.control.catalogue.build`.
    planner, supervisor : optional
        Their defaults otherwise.
    suffix : str
        Added to ``name`` for the controller's name.

    Raises
    ------
    ParameterError
        A controller not designed at one point, or a powered mode that does not hold the
        design point.
    """
    found = entry(name)
    if found.method is None:
        raise ParameterError(
            f"metering modes need a controller designed at one point: {name} is not "
            f"(allowed {', '.join(designed_at_one_point())})"
        )
    planner = PressurePlanner() if planner is None else planner
    supervisor = ModeSupervisor() if supervisor is None else supervisor
    laws: dict[str, Realisation] = {}
    for mode in ("extension", "retraction", *supervisor.modes):
        point = _design_point(mode, system, planner, condition)
        if point is None:
            if mode in ("extension", "retraction"):
                raise ParameterError(f"the {mode} mode holds no speed of the design point")
            continue
        velocity, force = point
        connection = MODES[mode]
        lines = cast(tuple[Line, Line], (connection.piston, connection.rod))
        pressure = planner.target(mode, system, force, velocity)
        try:
            op = find_operating_point(
                system, velocity=velocity, external_force=force, position=condition.position,
                rod_pressure=pressure,
                lines=lines, over_pressure=OVER_PRESSURE,
            )  # fmt: skip
        except UnreachableOperatingPoint:
            if mode in ("extension", "retraction"):
                raise
            continue
        designed = design(name, design_model(op), domain=domain, sample_time=sample_time)
        laws[mode] = realise(
            designed, anti_windup=anti_windup and found.winds_up, tracking_time=tracking_time
        )
    supervisor = dataclasses.replace(
        supervisor, modes=tuple(mode for mode in supervisor.modes if mode in laws)
    )  # a mode that could not be designed is not used
    base = laws["extension"]
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(Controller)}
    fields["name"] = name + suffix
    return MeteredController(
        **fields, laws=laws, system=system, planner=planner, supervisor=supervisor
    )


class MeteredSession(ControllerSession):
    """A run of a :class:`MeteredController` (module notes).

    After the run, :meth:`record` gives the mode, the planned reference and the estimate
    of every sample.
    """

    def __init__(self, controller: MeteredController, limit: float) -> None:
        super().__init__(controller, limit)
        self._metered = controller
        self._planner = controller.planner.bound(controller.system)
        self._constants = c = plant.plant_constants(controller.system)
        # the plant's compiled functions without numba's dispatch at every sample
        self._piston_force = bound_entry(plant.piston_force, 0.0, 0.0, 0.0, 0.0, 0.0, c)
        self._chamber_volumes = bound_entry(plant.chamber_volumes, 0.0, c)
        self._bulk_modulus = bound_entry(plant.bulk_modulus, 0.0, c)
        self._valve_flows = bound_entry(plant.valve_flows, 0.0, 0.0, 0.0, 0.0, c)
        self._sample_time = controller.sample_time
        # the load filter's gain per sample [-]
        self._gain = 1.0 - math.exp(-self._sample_time / controller.supervisor.load_filter)
        self._boxes: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._filtered: NDArray[np.float64] | None = None
        self._mode = "extension"
        self._since = 0
        self._approach: str | None = None
        self._approach_since = 0
        self._direction = 1
        self._reference = math.nan
        self._modes: list[int] = []
        self._references: list[float] = []
        self._estimates: list[NDArray[np.float64]] = []
        self._last: NDArray[np.float64] | None = None
        self._anchor = math.nan
        self._holding = False
        self._steady = 0

    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The active law's ``u_0 + C z + D w``, twice."""
        raw = self.law().command_offset + c @ z + d @ w
        return raw, raw

    def law(self) -> Realisation:
        """The law of the present mode."""
        return self._metered.laws[self._mode]

    def command_range(self) -> tuple[float | NDArray[np.float64], float | NDArray[np.float64]]:
        """The commands [-] that keep each valve on the present mode's line.

        At rest the valve limit: either line, as without modes.
        """
        if self._holding:
            return -self.limit, self.limit
        box = self._boxes.get(self._mode)
        if box is None:  # each mode's, made once
            (p_low, p_high), (r_low, r_high) = valve_box(self._mode, self.limit)
            box = (np.array([p_low, r_low]), np.array([p_high, r_high]))
            for bound in box:
                bound.flags.writeable = False  # the same arrays at every sample
            self._boxes[self._mode] = box
        return box

    def record(self) -> dict[str, NDArray[np.float64]]:
        """The run so far, per sample.

        ``mode`` (codes of :data:`~smismo.control.metering_modes.MODE_NAMES`), ``reference``: the
        planned rod-pressure reference [Pa], and ``estimate``: ``[v, p_p, p_r]`` of the
        active law, shape (K, 3) (SI units).
        """
        return {
            "mode": np.array(self._modes, dtype=np.int8),
            "reference": np.array(self._references, dtype=np.float64),
            "estimate": np.array(self._estimates, dtype=np.float64).reshape(-1, 3),
        }

    def _filter(self, measurement: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._filtered is None:
            self._filtered = measurement.astype(np.float64).copy()
        else:
            self._filtered += self._gain * (measurement - self._filtered)
        return self._filtered

    def _load(self, filtered: NDArray[np.float64], position: float) -> float:
        v, p_p, p_r = filtered.tolist()
        return self._piston_force(float(position), v, p_p, p_r, 0.0, self._constants)

    def _passive(
        self, filtered: NDArray[np.float64], position: float, v_ref: float
    ) -> tuple[int, float]:
        """The change of rod pressure only the motion makes in the present mode.

        Its sign and its rate [Pa/s] at the reference velocity, ``beta A_r |v| / V_r``: a
        chamber emptying (extending) rises so, one filling falls so.
        """
        if self._holding:  # at rest either line is free: no change is the motion's alone
            return 0, math.inf
        c = self._constants
        _, volume = self._chamber_volumes(float(position), c)
        rate = self._bulk_modulus(float(filtered[2]), c) * c.rod_area * abs(v_ref) / volume
        return (1 if MODES[self._mode].direction > 0 else -1), rate

    def _matched(
        self, new: str, command: NDArray[np.float64], filtered: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The command of ``new`` passing the flows ``command`` passes now (module notes)."""
        c = self._constants
        p_p, p_r = float(filtered[1]), float(filtered[2])
        flows = self._valve_flows(float(command[0]), float(command[1]), p_p, p_r, c)
        boxes = valve_box(new, self.limit)
        matched = command.copy()
        for j, (low, high) in enumerate(boxes):
            if low <= command[j] <= high:
                continue
            unit = 1.0 if high > 0.0 else -1.0
            per_unit = self._valve_flows(unit, unit, p_p, p_r, c)[j]
            opening = unit * flows[j] / per_unit if per_unit else 0.0
            matched[j] = min(high, max(low, opening))
        return matched

    def _switch(
        self,
        new: str,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        filtered: NDArray[np.float64],
        position: float,
    ) -> NDArray[np.float64]:
        """Switch to ``new``: the new law's state that holds the matched command.

        On a change of direction, the last command as it is: the valves cross zero as the
        law sends them (kept to the new mode's lines from this sample on). The reference
        starts at the filtered rod pressure and holds for the sample.
        """
        if self._last is None:  # the first sample: what the start's law commands
            _, _, c, d, _ = self.law().at(position)
            raw, _ = self.command(z, self.inputs(measurement, reference), c, d)
            now = np.clip(raw, -self.limit, self.limit)
        else:
            now = self._last
        reversing = MODES[new].direction != MODES[self._mode].direction
        command = now if reversing else self._matched(new, now, filtered)
        self._mode, self._since, self._approach = new, 0, None
        self._reference = float(filtered[2])  # the new mode starts where the pressure is
        reference = self._planned(reference)
        return self.law().bumpless_state(measurement, reference, command, position=position)

    def _choose(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        position: float,
    ) -> NDArray[np.float64]:
        """Steps 1 to 3 of the sample (module notes): the mode, its law's state, the reference."""
        metered = self._metered
        supervisor, planner = metered.supervisor, self._planner
        t = self._sample_time
        filtered = self._filter(measurement)
        force = self._load(filtered, position)
        v_ref = float(reference[0])
        moving = abs(v_ref) > supervisor.hold_velocity
        self._holding = not moving
        if abs(v_ref - self._anchor) <= supervisor.steady_tolerance * abs(self._anchor):
            self._steady += 1
        else:
            self._anchor, self._steady = v_ref, 0
        steady = self._steady * t >= supervisor.dwell
        direction = (1 if v_ref > 0.0 else -1) if moving else self._direction
        if self._last is None:
            self._reference = float(reference[1])
        planned = self._planned(reference)
        if self._last is None or direction != self._direction:
            self._direction = direction
            if self._last is not None or powered(direction) != self._mode:
                z = self._switch(powered(direction), z, measurement, planned, filtered, position)
        wanted = powered(direction)
        if moving and steady:
            wanted = supervisor.cheapest_of(direction, planner, force, v_ref, self._mode)
        elif moving and planner.holds(self._mode, force, v_ref, supervisor.exit_margin):
            wanted = self._mode  # not steady: no new mode, but one in use is kept
        if wanted != self._mode and self._approach is None:
            if self._mode not in ("extension", "retraction"):  # leave regeneration at once
                z = self._switch(powered(direction), z, measurement, planned, filtered, position)
            elif self._since * t >= supervisor.dwell:
                self._approach, self._approach_since = wanted, 0
        if self._approach is not None:
            self._approach_since += 1
            target = planner.target(self._approach, force, v_ref)
            if wanted != self._approach or math.isnan(target):
                self._approach = None
            elif (
                abs(filtered[2] - target) <= supervisor.approach_tolerance
                and abs(self._reference - target) <= supervisor.approach_tolerance
            ):
                z = self._switch(self._approach, z, measurement, planned, filtered, position)
            elif self._approach_since * t >= supervisor.approach_timeout:
                self._approach, self._since = None, 0
        if self._since == 0:  # a switch this sample: the new law holds the pressure it met
            return z
        present = planner.interval(self._mode, force, v_ref)
        target = (
            present[0] if self._approach is None
            else planner.target(self._approach, force, v_ref)
        )  # fmt: skip
        passive = self._passive(filtered, position, v_ref)
        self._reference = metered.planner.step(self._reference, target, present, t, passive)
        return z

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        """One sample (module notes), at piston position ``position`` [m].

        The scenario's rod-pressure reference is the planner's start; then its own.
        """
        z = self._choose(z, measurement, reference, position)
        sample = super().step(z, measurement, self._planned(reference), position=position)
        law = self.law()
        self._since += 1
        self._last = sample.command
        self._modes.append(MODE_NAMES.index(self._mode))
        self._references.append(self._reference)
        self._estimates.append(
            law.measurement_offset + law.estimate @ np.concatenate([z, sample.input])
        )
        return sample

    def _planned(self, reference: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([float(reference[0]), self._reference])
