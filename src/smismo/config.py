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
import json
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
    "Identification",
    "IdentifiedParameter",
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


_IDENTIFIED_SECTION = "identified"


@dataclass(frozen=True, slots=True)
class IdentifiedParameter:
    """A parameter fitted to a record (``smismo identify``): its estimate and uncertainty.

    Attributes
    ----------
    key : str
        The configuration key (``load.viscous_friction``).
    value, std : float
        The estimate and its standard error, in ``unit``.
    unit : str
    determined : bool
        Whether the data determined it (else its value is where the fit left it).
    """

    key: str
    value: float
    std: float
    unit: str
    determined: bool


@dataclass(frozen=True, slots=True)
class Identification:
    """Where a configuration's fitted values come from: the record and the estimates."""

    data: str
    parameters: tuple[IdentifiedParameter, ...]


@dataclass(frozen=True, kw_only=True, slots=True)
class Configuration:
    """What a configuration file holds.

    Attributes
    ----------
    system : SystemParameters
        The machine: cylinder, valves, fluid, supply, load and mounting, model options.
    operating_point : OperatingCondition
        The default linearisation point.
    identified : Identification, optional
        The parameters fitted to a record, when the file is ``smismo identify``'s
        (section ``[identified]``: ``data``, and per key ``{value, std, unit,
        determined}``).
    """

    system: SystemParameters = field(default_factory=SystemParameters)
    operating_point: OperatingCondition = field(default_factory=OperatingCondition)
    identified: Identification | None = None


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
    allowed = (*_SYSTEM_SECTIONS, _OPERATING_SECTION, _IDENTIFIED_SECTION)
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
        identified = (
            _identification(document[_IDENTIFIED_SECTION], source)
            if _IDENTIFIED_SECTION in document
            else None
        )
        return Configuration(
            system=SystemParameters(**parts), operating_point=condition, identified=identified
        )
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


def _identification(section: dict[str, Any], source: str) -> Identification:
    """The ``[identified]`` section, checked."""
    where = f"{source}: [{_IDENTIFIED_SECTION}]"
    unknown = sorted(set(section) - {"data", "parameters"})
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (allowed: data, parameters)")
    data, parameters = section.get("data"), section.get("parameters")
    if not isinstance(data, str) or not isinstance(parameters, dict) or not parameters:
        raise ConfigError(f'{where}: needs data = "record" and a table of parameters')
    found = []
    for key, entry in parameters.items():
        fields = {"value": float, "std": float, "unit": str, "determined": bool}
        if not isinstance(entry, dict) or set(entry) != set(fields):
            raise ConfigError(f"{where}: {key} needs exactly {', '.join(fields)}")
        for name, kind in fields.items():
            value = entry[name]
            if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise ConfigError(f"{where}: {key}.{name} = {value!r} is not a number")
            if kind is not float and not isinstance(value, kind):
                raise ConfigError(f"{where}: {key}.{name} = {value!r} is not a {kind.__name__}")
        if entry["std"] < 0:
            raise ConfigError(f"{where}: {key}.std = {entry['std']!r} is negative")
        found.append(IdentifiedParameter(key, float(entry["value"]), float(entry["std"]),
                                         entry["unit"], entry["determined"]))  # fmt: skip
    return Identification(data=data, parameters=tuple(found))


def _identified_lines(identified: Identification) -> list[str]:
    lines = [
        "# The parameters fitted to a record by smismo identify: estimate, standard error,",
        "# unit, and whether the data determined it (else its value is where the fit left it).",
        f"[{_IDENTIFIED_SECTION}]",
        f"data = {_toml_string(identified.data)}",
        "",
        f"[{_IDENTIFIED_SECTION}.parameters]",
    ]
    for item in identified.parameters:
        std = repr(item.std) if math.isfinite(item.std) else "inf"
        lines.append(
            f"{_toml_string(item.key)} = {{value = {item.value!r}, std = {std}, "
            f"unit = {_toml_string(item.unit)}, determined = {str(item.determined).lower()}}}"
        )
    return [*lines, ""]


def _toml_string(text: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's: quotes, backslashes, controls)."""
    return json.dumps(text, ensure_ascii=False)


def dumps_config(config: Configuration) -> str:
    """Render a configuration as commented TOML (every value with its unit)."""
    lines = [_HEADER]
    for name in _SYSTEM_SECTIONS:
        lines += _section(name, getattr(config.system, name))
    lines += _section(_OPERATING_SECTION, config.operating_point)
    if config.identified is not None:
        lines += _identified_lines(config.identified)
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
