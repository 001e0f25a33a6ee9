r"""Configuration files: a system and its operating point as TOML, SI units inside.

``smismo config --write FILE`` writes the thesis preset with the unit of every value in
a comment; ``--config FILE`` on every command reads one back. Keys left out take the
thesis value; unknown sections and keys are errors, so a typo never passes silently.

Examples
--------
>>> text = dumps_config(Configuration())
>>> loads_config(text) == Configuration()
True
>>> loads_config("[cylinder]\nrod_diameter = 0.2\n")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
smismo.errors.ParameterError: <string>: cylinder.rod_diameter = 0.2 m: must be smaller...
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smismo._atomic import write_text_atomic
from smismo.errors import ConfigError, ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.units import BAR, LITRE_PER_MINUTE

__all__ = [
    "Configuration",
    "dumps_config",
    "field_lines",
    "load_config",
    "loads_config",
    "read_text",
    "read_toml",
    "save_config",
]

_HEADER = """\
# smismo configuration: a SMISMO system and the operating point it is linearised at.
# SI units throughout (m, m/s, Pa gauge, m^3, m^3/s, N, kg, rad); the unit of each value
# is in the comment after it. Keys left out take the thesis value (Aalborg 2020);
# unknown keys are errors. Use with: smismo <command> --config FILE
"""

_SYSTEM_SECTIONS = tuple(item.name for item in dataclasses.fields(SystemParameters))
_OPERATING_SECTION = "operating_point"


@dataclass(frozen=True, kw_only=True, slots=True)
class Configuration:
    """What a configuration file holds.

    Attributes
    ----------
    system : SystemParameters
        The machine: cylinder, valves, fluid, supply, load and mounting, model options.
    operating_point : OperatingCondition
        The default linearisation point.
    """

    system: SystemParameters = field(default_factory=SystemParameters)
    operating_point: OperatingCondition = field(default_factory=OperatingCondition)


def load_config(path: str | os.PathLike[str]) -> Configuration:
    """Read a configuration file.

    Parameters
    ----------
    path : path-like
        A TOML file as written by :func:`save_config`.

    Returns
    -------
    Configuration

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, not TOML, or has unknown sections or keys.
    ParameterError
        If a value is out of range (the message names the file, key, value and range).
    """
    return loads_config(read_text(path, "configuration file"), source=str(path))


def read_text(path: str | os.PathLike[str], what: str) -> str:
    """The text of the file ``path`` that should be a ``what`` (e.g. "scenario file").

    Raises
    ------
    ConfigError
        If it is missing, a folder, unreadable, or not text (binary or not UTF-8); the
        message names the file and what it was meant to be.
    """
    source = Path(path)
    if not str(path):
        raise ConfigError(f"no {what} given (an empty path)")
    try:
        data = source.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such {what}") from None
    except IsADirectoryError:
        raise ConfigError(f"{source} is a folder, not a {what}") from None
    except OSError as error:
        raise ConfigError(f"{source}: cannot read the {what} ({error.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{source} is not a {what}: not UTF-8 text") from None
    if "\x00" in text:
        raise ConfigError(f"{source} is not a {what}: it holds NUL bytes (a binary file?)")
    return text


def read_toml(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """The TOML document of the file ``path`` that should be a ``what`` (see :func:`read_text`)."""
    try:
        return tomllib.loads(read_text(path, what))
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None


def loads_config(text: str, *, source: str = "<string>") -> Configuration:
    """Parse configuration text (see :func:`load_config`); ``source`` names it in errors."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML ({error})") from None
    allowed = (*_SYSTEM_SECTIONS, _OPERATING_SECTION)
    for key, value in document.items():
        if key not in allowed:
            raise ConfigError(f"{source}: unknown section [{key}] (allowed: {', '.join(allowed)})")
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {key} must be a section [{key}], not a value")
    try:
        defaults = SystemParameters()
        parts = {
            name: _updated(getattr(defaults, name), name, document.get(name, {}), source)
            for name in _SYSTEM_SECTIONS
        }
        operating = dict(document.get(_OPERATING_SECTION, {}))
        if "piston_pressure" in operating and "rod_pressure" not in operating:
            operating["rod_pressure"] = None
        condition = _updated(OperatingCondition(), _OPERATING_SECTION, operating, source)
        return Configuration(system=SystemParameters(**parts), operating_point=condition)
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None


def _updated(default: Any, section: str, values: dict[str, Any], source: str) -> Any:
    names = [item.name for item in dataclasses.fields(default)]
    for key in values:
        if key not in names:
            raise ConfigError(
                f"{source}: unknown key {key!r} in [{section}] (allowed: {', '.join(names)})"
            )
    return dataclasses.replace(default, **values)


def dumps_config(config: Configuration) -> str:
    """Render a configuration as commented TOML (every value with its unit)."""
    lines = [_HEADER]
    for name in _SYSTEM_SECTIONS:
        lines += _section(name, getattr(config.system, name))
    lines += _section(_OPERATING_SECTION, config.operating_point)
    return "\n".join(lines)


def save_config(config: Configuration, path: str | os.PathLike[str]) -> Path:
    """Write a configuration file atomically (see :func:`dumps_config`).

    Raises
    ------
    OutputError
        If the file cannot be written (e.g. its folder does not exist).
    """
    return write_text_atomic(path, dumps_config(config))


def _section(name: str, part: Any) -> list[str]:
    return [f"[{name}]", *field_lines(part), ""]


def field_lines(part: Any, names: tuple[str, ...] | None = None) -> list[str]:
    """TOML lines ``key = value  # [unit] doc`` of a validated dataclass's fields.

    Parameters
    ----------
    part : dataclass
        Fields declared with :func:`smismo.params.quantity` (and plain bools).
    names : tuple of str, optional
        The fields to write, in this order; every field by default.
    """
    items = {item.name: item for item in dataclasses.fields(part)}
    lines = []
    for name in items if names is None else names:
        item = items[name]
        value = getattr(part, name)
        unit = item.metadata.get("unit", "")
        doc = item.metadata.get("doc", "")
        shown = "-" if unit == "1" else unit
        comment = " ".join(filter(None, [f"[{shown}]" if unit else "", doc, _hint(value, unit)]))
        if value is None:
            lines.append(f"# {name} = ...  # {comment}")
        else:
            lines.append(f"{name} = {_toml_value(value)}  # {comment}".rstrip(" #"))
    return lines


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _hint(value: object, unit: str) -> str:
    """The value in the unit an engineer reads it in, where that is not SI."""
    if not isinstance(value, float) or isinstance(value, bool):
        return ""
    if unit == "Pa" and abs(value) < 1e8:
        return f"(= {value / BAR:g} bar)"
    if unit == "m^3/s":
        return f"(= {value / LITRE_PER_MINUTE:g} l/min)"
    if unit == "rad" and value:
        return f"(= {math.degrees(value):g} deg)"
    return ""
