"""The axis-effect options of ``simulate``, ``compare`` and ``study`` (sensors, valves, timing).

Each option changes the scenario's :class:`~smismo.scenario.AxisEffects` (none by default):
the scenario file's ``[axis.*]`` tables, then these flags on top.
"""

from __future__ import annotations

import argparse
import dataclasses

from smismo.cli._parser import CommandLineError, quantity
from smismo.errors import ParameterError, UnitError
from smismo.scenario import AxisEffects, Scenario, Sensors
from smismo.scenario.effects import SIGNALS
from smismo.units import parse_quantity

__all__ = ["add_axis_arguments", "with_axis_arguments"]

_SENSOR_KEYS = ("delay", "lag", "step", "bits", "offset", "low", "high")
_DIMENSIONS = {"x_p": "length", "v": "velocity", "p_p": "pressure", "p_r": "pressure"}
"""The unit suffixes a sensor's step, offset and range take (delay and lag: times)."""


def add_axis_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``axis effects`` argument group to ``parser``."""
    group = parser.add_argument_group(
        "axis effects", "what a real axis adds to the loop (default: none; SI units or ms, %)"
    )
    group.add_argument(
        "--sensor-delay", type=quantity("time"), metavar="T",
        help="transport delay of every sensor [s]",
    )  # fmt: skip
    group.add_argument(
        "--sensor-lag", type=quantity("time"), metavar="T",
        help="first-order time constant of every transducer [s]",
    )  # fmt: skip
    group.add_argument(
        "--sensor", action="append", default=[], metavar="SIGNAL.KEY=VALUE",
        help=f"one sensor's setting, SIGNAL one of {', '.join(SIGNALS)}, KEY one of "
        f"{', '.join(_SENSOR_KEYS)} (SI units or with a unit, e.g. p_p.high=250bar, "
        "v.delay=2ms); repeatable",
    )  # fmt: skip
    group.add_argument(
        "--dead-band", type=quantity("fraction"), metavar="F",
        help="valve spool overlap as a fraction of the full opening [-], e.g. 3%%",
    )  # fmt: skip
    group.add_argument(
        "--flow-asymmetry", type=quantity("fraction"), metavar="A",
        help="valve flow gain 1 + A towards supply, 1 - A towards tank [-]",
    )  # fmt: skip
    group.add_argument(
        "--command-delay", type=quantity("time"), metavar="T",
        help="delay of the valve commands [s]",
    )  # fmt: skip
    group.add_argument(
        "--jitter", type=quantity("time"), metavar="S",
        help="standard deviation of the sample instants [s] (seeded by the noise seed)",
    )  # fmt: skip
    group.add_argument(
        "--computation-delay", type=quantity("time"), metavar="T",
        help="time from a sample to its command [s]",
    )  # fmt: skip


def _sensor_settings(entries: list[str]) -> dict[str, dict[str, float]]:
    settings: dict[str, dict[str, float]] = {}
    for entry in entries:
        name, equals, text = entry.partition("=")
        signal, dot, key = name.partition(".")
        if not equals or not dot:
            raise CommandLineError(
                f"--sensor {entry!r}: expected SIGNAL.KEY=VALUE, e.g. p_p.bits=12"
            )
        if signal not in SIGNALS:
            raise CommandLineError(
                f"--sensor {entry!r}: signal {signal!r}: allowed {', '.join(SIGNALS)}"
            )
        if key not in _SENSOR_KEYS:
            raise CommandLineError(
                f"--sensor {entry!r}: key {key!r}: allowed {', '.join(_SENSOR_KEYS)}"
            )
        dimension = "time" if key in ("delay", "lag") else _DIMENSIONS[signal]
        try:
            value = float(text) if key == "bits" else parse_quantity(text, dimension)
        except (ValueError, UnitError) as error:
            raise CommandLineError(f"--sensor {entry!r}: {error}") from None
        settings.setdefault(signal, {})[key] = value
    return settings


def with_axis_arguments(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    """``scenario`` with the axis-effect flags of ``args`` applied.

    Raises
    ------
    CommandLineError
        A malformed ``--sensor`` entry.
    ParameterError
        A value out of its range (the message names the setting and the range).
    """
    effects = scenario.axis
    sensors = {name: _fields(sensor) for name, sensor in effects.sensors.items()}
    for name in SIGNALS:
        if args.sensor_delay is not None:
            sensors[name]["delay"] = args.sensor_delay
        if args.sensor_lag is not None:
            sensors[name]["lag"] = args.sensor_lag
    for name, values in _sensor_settings(args.sensor).items():
        sensors[name].update(values)
    valves = _fields(effects.valves)
    timing = _fields(effects.timing)
    for key, flag in (("dead_band", "dead_band"), ("flow_asymmetry", "flow_asymmetry"),
                      ("command_delay", "command_delay")):  # fmt: skip
        if getattr(args, flag) is not None:
            valves[key] = getattr(args, flag)
    for key in ("jitter", "computation_delay"):
        if getattr(args, key) is not None:
            timing[key] = getattr(args, key)
    changed = AxisEffects(
        sensors=Sensors.of(**sensors),
        valves=type(effects.valves)(**valves),
        timing=type(effects.timing)(**timing),
    )
    if changed == effects:
        return scenario
    try:
        return dataclasses.replace(scenario, axis=changed)
    except ParameterError as error:
        raise ParameterError(f"axis effects: {error}") from None


def _fields(part: object) -> dict[str, float]:
    return {item.name: getattr(part, item.name) for item in dataclasses.fields(part)}  # type: ignore[arg-type]
