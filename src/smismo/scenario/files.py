"""Scenario files: a scenario as TOML (as ``smismo scenario --write`` gives it), SI units."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from smismo._atomic import write_text_atomic
from smismo.config import field_lines, read_toml
from smismo.errors import ConfigError, ParameterError
from smismo.scenario.effects import SIGNALS, AxisEffects, Sensors, Timing, ValveEffects
from smismo.scenario.model import LoadProfile, ReferenceSegment, Scenario

__all__ = ["axis_lines", "dumps_scenario", "load_scenario", "save_scenario"]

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
    return _from_document(read_toml(path, "scenario file"), str(path))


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
            for key, unit in (("times", "s"), ("forces", "N")):
                if not isinstance(load[key], list):
                    raise ConfigError(f"{source}: load.{key} must be a list of numbers [{unit}]")
            values["load"] = LoadProfile(times=tuple(load["times"]), forces=tuple(load["forces"]))
        if "axis" in values:
            values["axis"] = _axis(values["axis"], source)
        return Scenario(**values)
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None
    except TypeError as error:
        raise ConfigError(f"{source}: {error}") from None


def _table(source: str, value: object, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    return value


def _axis(value: object, source: str) -> AxisEffects:
    """``[axis.sensors.<signal>]``, ``[axis.valves]`` and ``[axis.timing]`` (SI units)."""
    document = _table(source, value, "[axis]")
    _reject_unknown(source, document, {"sensors", "valves", "timing"}, "[axis]")
    sensors = _table(source, document.get("sensors", {}), "[axis.sensors]")
    _reject_unknown(source, sensors, set(SIGNALS), "[axis.sensors]")
    tables = {
        name: _table(source, entry, f"[axis.sensors.{name}]") for name, entry in sensors.items()
    }
    valves = _table(source, document.get("valves", {}), "[axis.valves]")
    timing = _table(source, document.get("timing", {}), "[axis.timing]")
    return AxisEffects(
        sensors=Sensors.of(**tables), valves=ValveEffects(**valves), timing=Timing(**timing)
    )


def axis_lines(effects: AxisEffects) -> list[str]:
    """The TOML tables of the effects that are on (none for an ideal axis)."""
    lines: list[str] = []
    for name, sensor in effects.sensors.items():
        if sensor.active:
            lines += ["", f"[axis.sensors.{name}]", *field_lines(sensor)]
    for key, part in (("valves", effects.valves), ("timing", effects.timing)):
        if part.active:
            lines += ["", f"[axis.{key}]", *field_lines(part)]
    return lines


_SCALARS = (
    "name",
    "duration",
    "sample_time",
    "rod_pressure_reference",
    "vertical",
    "valve_limits",
    "noise_level",
    "seed",
    "start_position",
    "metrics_step",
    "tracking_time",
)
"""The scenario's single values, in the order they are written."""
_COMMENTS = {
    "name": "what the scenario is called in tables and figures",
    "vertical": "mounting, extending upwards",
    "valve_limits": "clip the valve commands to +-1",
    "seed": "noise generator seed",
}
"""Comments of the fields that carry no unit."""


def dumps_scenario(scenario: Scenario) -> str:
    """Render a scenario as commented TOML (SI units)."""
    lines = ["# smismo scenario: what the closed loop is asked to do. SI units."]
    for line in field_lines(scenario, _SCALARS):
        key = line.split(" ", 1)[0]
        lines.append(f"{line}  # {_COMMENTS[key]}" if key in _COMMENTS else line)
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
    ]
    if scenario.axis.active:
        lines += ["", "# what a real axis adds to the loop (smismo.scenario.effects)"]
        lines += axis_lines(scenario.axis)[1:]
    lines.append("")
    return "\n".join(lines)


def _list(values: Sequence[float]) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def save_scenario(scenario: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write a scenario file atomically."""
    return write_text_atomic(path, dumps_scenario(scenario))
