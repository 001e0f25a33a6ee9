"""One description of a realised controller, as JSON: what every generator reads.

A linear controller of smismo is a :class:`~smismo.control.realisation.Realisation`: at
each sample ``w = [y - y_0; r - r_0]``, ``u_raw = u_0 + C z + D w``, ``u = clip(u_raw)``,
``z <- A z + B w + E (u - u_raw)`` (:mod:`smismo.control.controller`), its matrices
interpolated on the measured position when it is scheduled. The description holds all of
it: the matrices (at every grid point), the offsets, the limit, the sample time, the
signals with their units, the range in which each input is plausible and the command given
outside it, and the design each law came from (its operating point, system, gains, poles,
weights). Reading it back gives the same realisation, bit for bit (floats are written with
their shortest round-trip representation), so ``smismo simulate --controller-file`` runs
exactly what was exported. A predictive controller is described as its unconstrained law
and, beside it, its condensed programme (:class:`~smismo.export._predictive.PredictiveLaw`).

Examples
--------
>>> from smismo.control.catalogue import build
>>> from smismo.params import OperatingCondition, SystemParameters
>>> controller = build("lqi", SystemParameters(), OperatingCondition(), anti_windup=True)
>>> description = describe(controller)
>>> again = loads_description(description.dumps())
>>> bool((again.controller.e == controller.e).all()), again.controller.label
(True, 'lqi+aw')
>>> [signal.name for signal in description.inputs]
['v', 'p_p', 'p_r', 'v_ref', 'p_r_ref']
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, fields
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.config import read_text
from smismo.control.controller import COMMAND_LIMIT, Controller
from smismo.control.mpc import PredictiveController
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError
from smismo.export._design import design_document, read_design
from smismo.export._document import Reader, matrix, parse_json
from smismo.export._predictive import PredictiveLaw
from smismo.params import SystemParameters

__all__ = [
    "FORMAT",
    "SAFE_COMMAND",
    "VERSION",
    "ControllerDescription",
    "Signal",
    "describe",
    "load_description",
    "loads_description",
    "plausible_ranges",
]

FORMAT = "smismo-controller"
"""The ``format`` of a description file."""
VERSION = 1
"""Its version; a reader refuses others."""
SAFE_COMMAND = (0.0, 0.0)
"""The valve openings [-] commanded outside the plausible range: both valves closed, which
locks the cylinder hydraulically (the load is held, the motion stops)."""
VELOCITY_MARGIN = 10.0
"""The plausible velocity is this many times the fastest the valves can drive the piston
(full opening, the whole supply pressure across the valve) [-]."""
PRESSURE_MARGIN = 2.0
"""Plausible gauge pressures lie within this many supply pressures either side of zero [-]
(wide enough for simulated sensor noise, narrow enough to catch a broken sensor)."""
STROKE_MARGIN = 0.1
"""Plausible positions lie within this share of the stroke beyond its ends [-]."""


@dataclass(frozen=True, slots=True)
class Signal:
    """One input or output of an exported controller.

    Attributes
    ----------
    name : str
        As in the generated code.
    unit : str
        SI unit (``"1"``: dimensionless).
    description : str
    """

    name: str
    unit: str
    description: str


MEASUREMENTS = (
    Signal("v", "m/s", "piston velocity, positive extending"),
    Signal("p_p", "Pa", "piston-side chamber pressure, gauge"),
    Signal("p_r", "Pa", "rod-side chamber pressure, gauge"),
)
POSITION = Signal("x_p", "m", "piston position from the cap end (the schedule's variable)")
REFERENCES = (
    Signal("v_ref", "m/s", "velocity reference"),
    Signal("p_r_ref", "Pa", "rod-side pressure reference, gauge"),
)
COMMANDS = (
    Signal("x_vp", "1", "piston-side valve opening, +1 open to supply, -1 open to tank"),
    Signal("x_vr", "1", "rod-side valve opening, +1 open to tank, -1 open to supply"),
)


@dataclass(frozen=True, slots=True)
class ControllerDescription:
    """A realised controller with what a target needs besides its equations.

    Attributes
    ----------
    controller : Realisation
        The linear law (a predictive controller's unconstrained law).
    ranges : dict of str to (float, float)
        For each input (:attr:`inputs`), the plausible range [SI units]: outside it, or
        not a finite number, the exported code commands :attr:`safe_command` and latches a
        fault until it is initialised again. smismo's own realisation has no such check
        (its simulated sensors stay within these ranges).
    safe_command : tuple of float
        The commands [-] given on a fault.
    predictive : PredictiveLaw, optional
        A predictive controller's programme and solver (None: a linear controller).
    """

    controller: Realisation
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    safe_command: tuple[float, float] = SAFE_COMMAND
    predictive: PredictiveLaw | None = None

    def build(self) -> Controller:
        """The described controller: the realisation, or the predictive controller on it."""
        if self.predictive is None:
            return self.controller
        return self.predictive.controller(self.controller)

    @property
    def scheduled(self) -> bool:
        """Whether the law follows the measured position (which is then an input)."""
        return self.controller.scheduled

    @property
    def measurements(self) -> tuple[Signal, ...]:
        """``[v, p_p, p_r]``, then ``x_p`` when scheduled."""
        return (*MEASUREMENTS, POSITION) if self.scheduled else MEASUREMENTS

    @property
    def inputs(self) -> tuple[Signal, ...]:
        """The measurements, then the references."""
        return (*self.measurements, *REFERENCES)

    @property
    def commands(self) -> tuple[Signal, ...]:
        """``[x_vp, x_vr]``."""
        return COMMANDS

    @property
    def grid(self) -> np.ndarray:
        """The schedule's positions [m] (one point, 0, for a fixed controller)."""
        return self.controller.positions if self.scheduled else np.zeros(1)

    @property
    def laws(self) -> tuple[Realisation, ...]:
        """The fixed law at each grid point (the controller itself when fixed)."""
        return self.controller.members if self.scheduled else (self.controller,)

    def document(self) -> dict[str, Any]:
        """The description as plain JSON data."""
        controller = self.controller
        return {
            "format": FORMAT,
            "version": VERSION,
            "generator": generator(),
            "name": controller.name,
            "label": controller.label,
            "sample_time": controller.sample_time,
            "command_limit": COMMAND_LIMIT,
            "anti_windup": controller.anti_windup,
            "tracking_time": controller.tracking_time,
            "equations": (
                "w = [y - y_0; r - r_0]; u_raw = u_0 + C z + D w; u = clip(u_raw, -limit, "
                "limit); z <- A z + B w + E (u - u_raw); scheduled: each matrix "
                "interpolated linearly on x_p between the grid points, clamped at the ends"
            ),
            "signals": {
                "measurements": [_signal(s) for s in self.measurements],
                "references": [_signal(s) for s in REFERENCES],
                "commands": [_signal(s) for s in COMMANDS],
            },
            "plausible_range": {name: list(bounds) for name, bounds in self.ranges.items()},
            "safe_command": list(self.safe_command),
            "offsets": {
                "measurement": matrix(controller.measurement_offset),
                "reference": matrix(controller.reference_offset),
                "command": matrix(controller.command_offset),
            },
            "law": _law(controller),
            "schedule": {
                "positions": matrix(controller.positions),
                "members": [_law(member) for member in controller.members],
            },
        }

    def dumps(self) -> str:
        """The description as JSON text (deterministic)."""
        document = self.document()
        if self.predictive is not None:
            document["predictive"] = self.predictive.document()
        return json.dumps(document, indent=1, allow_nan=False) + "\n"

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the description (atomically)."""
        return write_text_atomic(path, self.dumps())


def generator() -> str:
    """``smismo <version>``: what wrote an exported file."""
    try:
        return f"smismo {version('smismo')}"
    except PackageNotFoundError:  # pragma: no cover - a source tree without metadata
        return "smismo"


def plausible_ranges(system: SystemParameters, scheduled: bool) -> dict[str, tuple[float, float]]:
    """The default plausible range of each input of a controller for ``system`` (SI units).

    Velocities within :data:`VELOCITY_MARGIN` times the fastest the valves can drive the
    piston, gauge pressures within :data:`PRESSURE_MARGIN` supply pressures of zero, the
    position within :data:`STROKE_MARGIN` of the stroke beyond its ends.
    """
    supply = system.supply.supply_pressure
    cylinder = system.cylinder
    fastest = max(
        system.piston_valve.flow_gain * math.sqrt(supply) / cylinder.piston_area,
        system.rod_valve.flow_gain * math.sqrt(supply) / cylinder.rod_area,
    )
    velocity = (-VELOCITY_MARGIN * fastest, VELOCITY_MARGIN * fastest)
    pressure = (-PRESSURE_MARGIN * supply, PRESSURE_MARGIN * supply)
    ranges = {"v": velocity, "p_p": pressure, "p_r": pressure}
    if scheduled:
        margin = STROKE_MARGIN * cylinder.stroke
        ranges["x_p"] = (-margin, cylinder.stroke + margin)
    return {**ranges, "v_ref": velocity, "p_r_ref": pressure}


def describe(controller: Controller) -> ControllerDescription:
    """The description of a linear or predictive controller, with the default ranges.

    Raises
    ------
    ParameterError
        For a controller that is neither (a compiled one: describe what it was made from).
    """
    predictive = None
    if isinstance(controller, PredictiveController):
        predictive = PredictiveLaw.of(controller)
        base = {f.name: getattr(controller, f.name) for f in fields(Controller)}
        controller = Realisation(**base)
    if not isinstance(controller, Realisation):
        raise ParameterError(
            f"{controller.name}: only a linear realisation or a predictive controller can be "
            "exported"
        )
    system = controller.design.model.operating_point.system
    ranges = plausible_ranges(system, controller.scheduled)
    return ControllerDescription(controller, ranges, predictive=predictive)


def _signal(signal: Signal) -> dict[str, str]:
    return {"name": signal.name, "unit": signal.unit, "description": signal.description}


def _law(realisation: Realisation) -> dict[str, Any]:
    return {
        "a": matrix(realisation.a),
        "b": matrix(realisation.b),
        "c": matrix(realisation.c),
        "d": matrix(realisation.d),
        "e": matrix(realisation.e),
        "estimate": matrix(realisation.estimate),
        "design": design_document(realisation.design),
    }


def load_description(path: str | os.PathLike[str]) -> ControllerDescription:
    """Read a description file (see :func:`loads_description`)."""
    return loads_description(read_text(path, "controller file"), source=str(path))


def loads_description(text: str, *, source: str = "<string>") -> ControllerDescription:
    """Parse description text, checking every key, type, shape and number.

    Raises
    ------
    ConfigError
        Naming the file and what is wrong: not JSON, not a description, a missing key, an
        array of the wrong shape, a number that is not finite or out of range.
    """
    top = Reader(parse_json(text, source), source)
    if top.data.get("format") != FORMAT:
        raise top.error(f'not a smismo controller description (no "format": "{FORMAT}")')
    found = top.raw("version")
    if type(found) is not int or found != VERSION:
        raise top.error(f"description version {top.raw('version')!r}: this smismo reads {VERSION}")
    name = top.text("name")
    sample_time = top.number("sample_time", low=1e-9, high=10.0)
    limit = top.number("command_limit", low=0.0)
    if limit != COMMAND_LIMIT:
        raise top.error(f"command_limit = {limit!r}: smismo's valves saturate at {COMMAND_LIMIT}")
    anti_windup = top.flag("anti_windup")
    tracking_time = top.number("tracking_time", low=1e-9)
    offsets = top.child("offsets")
    common = {
        "name": name,
        "sample_time": sample_time,
        "measurement_offset": offsets.array("measurement", (3,)),
        "reference_offset": offsets.array("reference", (2,)),
        "command_offset": offsets.array("command", (2,)),
        "anti_windup": anti_windup,
        "tracking_time": tracking_time,
    }
    law = _read_law(top.child("law"), common)
    schedule = top.child("schedule")
    positions = schedule.vector("positions")
    members = tuple(
        _read_law(member, common, member_of=name) for member in schedule.children("members")
    )
    if len(members) != positions.size or positions.size == 1:
        raise top.error(
            f"schedule: {positions.size} positions and {len(members)} members: a schedule "
            "needs at least two of each, as many positions as members (none when fixed)"
        )
    if np.any(np.diff(positions) <= 0.0):
        raise top.error("schedule.positions must increase strictly")
    if any(m.order != law.order for m in members):
        raise top.error("schedule.members must all have the law's order")
    controller = Realisation(
        **{**common, **_fields(law)},
        positions=positions if members else np.zeros(0),
        members=members,
    )
    ranges = _read_ranges(top, controller.scheduled)
    safe = top.array("safe_command", (2,))
    if np.any(np.abs(safe) > COMMAND_LIMIT):
        raise top.error(f"safe_command {safe.tolist()}: allowed within [-1, 1]")
    predictive = PredictiveLaw.read(top.child("predictive")) if top.has("predictive") else None
    if predictive is not None and (controller.scheduled or controller.order < 2):
        raise top.error("predictive: needs a fixed law with the two integrators (order >= 2)")
    return ControllerDescription(controller, ranges, (float(safe[0]), float(safe[1])), predictive)


def _fields(law: Realisation) -> dict[str, Any]:
    return {
        "a": law.a, "b": law.b, "c": law.c, "d": law.d, "e": law.e,
        "estimate": law.estimate, "design": law.design,
    }  # fmt: skip


def _read_law(reader: Reader, common: dict[str, Any], member_of: str = "") -> Realisation:
    """A law; a schedule's member is named after its design method, as when realised."""
    a = reader.raw("a")
    order = len(a) if isinstance(a, list) else -1
    if order < 0:
        raise reader.error(f"{reader.path}.a must be a square array (n_z, n_z)")
    design = read_design(reader.child("design"), common["sample_time"])
    return Realisation(
        **{**common, "name": design.name if member_of else common["name"]},
        a=reader.array("a", (order, order)),
        b=reader.array("b", (order, 5)),
        c=reader.array("c", (2, order)),
        d=reader.array("d", (2, 5)),
        e=reader.array("e", (order, 2)),
        estimate=reader.array("estimate", (3, order + 5)),
        design=design,
    )


def _read_ranges(top: Reader, scheduled: bool) -> dict[str, tuple[float, float]]:
    names = ["v", "p_p", "p_r", *(["x_p"] if scheduled else []), "v_ref", "p_r_ref"]
    section = top.child("plausible_range")
    ranges = {}
    for name in names:
        bounds = section.array(name, (2,))
        if not bounds[0] < bounds[1]:
            raise top.error(f"plausible_range.{name} = {bounds.tolist()}: low must be below high")
        ranges[name] = (float(bounds[0]), float(bounds[1]))
    extra = set(section.data) - set(names)
    if extra:
        raise top.error(f"plausible_range: unknown inputs {', '.join(sorted(extra))}")
    return ranges
