"""Bad input of every kind gets exit status 2, one ``smismo: error:`` line, nothing written.

The corpus is generated over every command and every file it reads: flags, units, sizes,
TOML types and keys, binary and empty files, folders where files belong, output paths.
Each case runs in an empty folder of its own; afterwards the folder holds exactly the
files the case put there.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from smismo.cli import main
from smismo.control.catalogue import build
from smismo.export import describe
from smismo.export.c_code import generate_c
from smismo.params import OperatingCondition, SystemParameters

BINARY = bytes(range(256)) * 4
"""A file that is no text at all."""
NOT_TOML = b"[cylinder\nstroke = \n"


@dataclass(frozen=True)
class Case:
    """One bad input: the arguments and the files they name (``None``: a folder)."""

    name: str
    argv: tuple[str, ...]
    files: dict[str, bytes | None] = field(default_factory=dict)
    message: str = ""
    environment: dict[str, str] = field(default_factory=dict)

    def __str__(self) -> str:
        return self.name


OPERATING_COMMANDS = (
    ("trim",),
    ("linearise",),
    ("analyse", "modes", "--out", "out"),
    ("analyse", "steps", "--out", "out"),
    ("analyse", "rga", "--out", "out", "--count", "5", "--frequencies", "1:10:5"),
    ("analyse", "svd", "--out", "out", "--frequencies", "1:10:5"),
    ("analyse", "supply", "--out", "out"),
    ("simulate", "--controller", "lqi", "--duration", "1", "--out", "out"),
    ("compare", "--duration", "1", "--out", "out"),
)
"""Every command that takes the operating-point flags (writing into ``out`` where it can)."""
QUANTITY_FLAGS = (
    "--velocity",
    "--load",
    "--rod-pressure",
    "--piston-pressure",
    "--position",
    "--mass",
    "--air-content",
)
NOT_QUANTITIES = ("3 furlongs", "1e999", "nan", "fast", "", "-")
"""Values that are no quantity of any flag: an unknown unit, infinity, NaN, text, nothing."""
OUT_OF_RANGE = {
    "--velocity": ("10", "unreachable"),
    "--load": ("1e12", "unreachable"),
    "--rod-pressure": ("500bar", "out of range"),
    "--piston-pressure": ("-50bar", "out of range"),
    "--position": ("100m", "outside the stroke"),
    "--mass": ("0", "out of range"),
    "--air-content": ("100%", "out of range"),
}


def _operating_point_cases() -> Iterator[Case]:
    values = itertools.cycle(NOT_QUANTITIES)
    for command in OPERATING_COMMANDS:
        for flag in QUANTITY_FLAGS:
            value = next(values)
            yield Case(f"{command[0]}{command[1:2]}-{flag}={value!r}", (*command, flag, value))
            if command[0] in ("trim", "linearise", "simulate"):
                bad, message = OUT_OF_RANGE[flag]
                yield Case(f"{command[0]}-{flag}={bad}", (*command, flag, bad), message=message)


def _flag_cases() -> Iterator[Case]:
    for command in (*OPERATING_COMMANDS, ("reproduce", "--out", "out"), ("config",)):
        name = "-".join(command[:2]) if command[0] == "analyse" else command[0]
        yield Case(f"{name}-unknown-flag", (*command, "--frobnicate"))
        yield Case(f"{name}-missing-value", (*command, "--config"))
    for argv in (
        ("simulate", "--controller", "pid"),
        ("simulate",),
        ("simulate", "--controller", "lqr", "--anti-windup", "on"),
        ("simulate", "--controller", "lqi", "--plant", "quantum"),
        ("simulate", "--controller", "lqi", "--domain", "hybrid"),
        ("simulate", "--controller", "lqi", "--anti-windup", "always"),
        ("simulate", "--controller", "mpc", "--qp-solver", "cvxopt"),
        ("simulate", "--controller", "mpc", "--qp-solver"),
        ("compare", "--controllers", "mpc,lqi", "--qp-solver", ""),
        ("simulate", "--controller", "lqi", "--seed", "-1"),
        ("simulate", "--controller", "lqi", "--supply", "gear"),
        ("machine", "--machine", "crane"),
        ("serve",),
        ("serve", "--stepped", "--realtime"),
        ("serve", "--stepped", "--opcua", "http://127.0.0.1:4840"),
        ("serve", "--stepped", "--opcua", "opc.tcp://127.0.0.1:99999"),
        ("serve", "--stepped", "--opcua", "opc.tcp://192.0.2.1:4840"),
        ("serve", "--realtime", "--watchdog", "-1"),
        ("serve", "--realtime", "--watchdog", "2min"),
        ("serve", "--stepped", "--seed", "-3"),
        ("serve", "--stepped", "--modbus", "5020"),
        ("serve", "--stepped", "--modbus", "127.0.0.1:0"),
        ("serve", "--stepped", "--modbus", "0.0.0.0:5020"),
        ("serve", "--stepped", "--no-opcua", "--no-modbus"),
        ("serve", "--stepped", "--modbus-encoding", "bcd"),
        ("serve", "--stepped", "--certificates", "nowhere"),
        ("serve", "--stepped", "--certificates", "nowhere", "--users", "nowhere.toml"),
        ("serve", "--hash-password", "not a name"),
        ("serve", "--stepped", "--scenario", "nope"),
        ("serve", "--stepped", "--velocity", "10"),
        ("analyse", "supply", "--out", "out", "--supply", "gear"),
        ("analyse", "supply", "--out", "out", "--supply", "fixed-relief", "--line-pressure", "2e7"),
        ("analyse", "supply", "--out", "out", "--velocity", "10"),
        ("analyse", "supply", "--out", "out", "--supply", "accumulator", "--line-pressure", "9"),
        ("analyse", "supply", "--out", "out", "--supply", "load-sensing", "--velocity", "0.3"),
        ("study", "montecarlo", "--samples", "1", "--out", "out", "--supply", "gear"),
        ("machine", "--frobnicate"),
        ("simulate", "--controller", "lqi", "--supply"),
        ("simulate", "--controller", "lqi", "--supply", "accumulator", "--plant", "linear"),
        ("simulate", "--controller", "lqi", "--supply", "fixed-relief", "--dead-band", "3%"),
        ("simulate", "--controller", "lqi", "--seed", "1.5"),
        ("simulate", "--controller", "lqi", "--rod-pressure", "20bar", "--piston-pressure", "8"),
        ("simulate", "--controller", "lqi", "--open", "0.5"),
        ("trim", "--open", "0.5", "0.2", "--velocity", "0.03"),
        ("trim", "--open", "2", "0.2"),
        ("compare", "--controllers", "lqi,xyz"),
        ("compare", "--controllers", " , "),
        ("compare", "--controllers", ""),
        ("compare", "--controllers", "lqi", "--metering", "eco"),
        ("compare", "--controllers", "lqi", "--metering", ","),
        ("compare", "--controllers", "mpc", "--metering", "auto", "--duration", "1"),
        ("scenario", "--preset", "nope"),
        ("analyse", "nothing", "--out", "out"),
        ("analyse", "rga", "--pairing", "tertiary", "--out", "out"),
        ("analyse", "steps", "--valve", "x_vq", "--out", "out"),
        ("analyse", "steps", "--step", "0.9", "--out", "out"),
        ("analyse", "steps", "--step", "5 meters", "--out", "out"),
        ("analyse", "modes", "--positions", "2.5", "--out", "out"),
        ("analyse", "modes", "--positions", "120%", "--out", "out"),
        ("analyse", "modes", "--positions", "-1", "--out", "out"),
        ("analyse", "modes", "--positions", ",", "--out", "out"),
        ("analyse", "modes", "--positions", "half", "--out", "out"),
        ("analyse", "modes", "--velocities", "0.01,abc", "--out", "out"),
        ("analyse", "modes", "--velocities", ",", "--out", "out"),
        ("analyse", "modes", "--count", "1", "--out", "out"),
        ("analyse", "modes", "--count", "many", "--out", "out"),
        ("analyse", "rga", "--frequencies", "100:10", "--out", "out"),
        ("analyse", "rga", "--frequencies", "1:10:0", "--out", "out"),
        ("analyse", "rga", "--frequencies", "fast", "--out", "out"),
        ("analyse", "rga", "--frequencies", "1:10:5:7", "--out", "out"),
        ("analyse", "rga", "--frequencies", "-1:10", "--out", "out"),
        ("analyse", "steps", "--stages", "0", "--out", "out"),
        ("analyse", "steps", "--stage-duration", "-1", "--out", "out"),
        ("analyse", "steps", "--stage-duration", "0", "--out", "out"),
        ("analyse", "modes"),
        ("study", "montecarlo", "--out", "out", "--samples", "0"),
        ("study", "montecarlo", "--out", "out", "--samples", "-3"),
        ("study", "montecarlo", "--out", "out", "--samples", "two"),
        ("study", "montecarlo", "--out", "out", "--seed", "-1"),
        ("study", "montecarlo", "--out", "out", "--workers", "0"),
        ("study", "montecarlo", "--out", "out", "--engine", "cloud"),
        ("study", "montecarlo", "--out", "out", "--scheduler", "tcp://127.0.0.1:9"),
        ("study", "montecarlo", "--out", "out", "--controllers", "pid"),
        ("study", "montecarlo", "--out", "out", "--controllers", ""),
        ("study", "montecarlo", "--out", "out", "--scenario", "no-such-preset"),
        ("study", "montecarlo", "--out", "out", "--tracking-time", "0"),
        ("study", "sensitivity", "--out", "out", "--samples", "0"),
        ("study", "everything", "--out", "out"),
        ("study", "montecarlo"),
        ("simulate", "--controller", "lqi", "--dead-band", "60%"),
        ("simulate", "--controller", "lqi", "--flow-asymmetry", "-0.7"),
        ("simulate", "--controller", "lqi", "--sensor-delay", "2s"),
        ("simulate", "--controller", "lqi", "--sensor-lag", "-1ms"),
        ("simulate", "--controller", "lqi", "--sensor", "p_x.delay=1e-3"),
        ("simulate", "--controller", "lqi", "--sensor", "p_p.speed=1"),
        ("simulate", "--controller", "lqi", "--sensor", "p_p.delay"),
        ("simulate", "--controller", "lqi", "--sensor", "p_p.delay=soon"),
        ("simulate", "--controller", "lqi", "--sensor", "p_p.bits=12"),
        ("simulate", "--controller", "lqi", "--sensor", "v.bits=8.5"),
        ("compare", "--controllers", "lqi", "--jitter", "1ms"),
        (
            "compare",
            "--controllers",
            "lqi",
            "--command-delay",
            "0.8s",
            "--computation-delay",
            "0.5s",
        ),
        ("simulate", "--controller", "lqi", "--plant", "linear", "--sensor-delay", "1ms"),
        ("study", "montecarlo", "--out", "out", "--dead-band", "0.5"),
    ):
        yield Case("-".join(argv)[:60], argv)


def _size_cases() -> Iterator[Case]:
    for argv, message in (
        (("simulate", "--controller", "lqi", "--duration", "1e9", "--out", "out"), "samples"),
        (("simulate", "--controller", "lqi", "--duration", "1e5"), "samples"),
        (("simulate", "--controller", "lqi", "--duration", "0"), "duration"),
        (("simulate", "--controller", "lqi", "--duration", "-2"), "duration"),
        (("simulate", "--controller", "lqi", "--duration", "1e999"), "finite"),
        (("simulate", "--controller", "mpc", "--duration", "1e9"), "samples"),
        (("simulate", "--controller", "lqi", "--qp-solver", "osqp"), "applies to the predictive"),
        (("compare", "--controllers", "lqi,hinf", "--qp-solver", "osqp"), "applies to the predic"),
        (("compare", "--duration", "1e9", "--out", "out"), "samples"),
        (("analyse", "rga", "--frequencies", "0.1:1000:1000000000000", "--out", "out"), ""),
        (("analyse", "svd", "--frequencies", "0.1:1000:1e12", "--out", "out"), ""),
        (("analyse", "rga", "--count", "100000000000", "--out", "out"), ""),
        (("analyse", "modes", "--count", "100000000000", "--out", "out"), ""),
        (("analyse", "steps", "--positions", "50%", "--stage-duration", "1e9", "--out", "o"), ""),
        (("analyse", "steps", "--stages", "1000000000", "--out", "out"), ""),
        (("study", "montecarlo", "--samples", "1000000000000", "--out", "out"), "runs"),
        (("study", "sensitivity", "--samples", "1000000000", "--out", "out"), "runs"),
        (("study", "montecarlo", "--workers", "100000", "--out", "out"), "workers"),
    ):
        yield Case("size-" + "-".join(argv)[:50], argv, message=message)


CONFIG_SECTIONS = {
    "cylinder": ("piston_diameter", "rod_diameter", "stroke", "dead_volume_piston"),
    "piston_valve": ("nominal_flow", "nominal_pressure_drop", "spool_natural_frequency"),
    "rod_valve": ("nominal_flow", "spool_damping_ratio"),
    "fluid": ("bulk_modulus", "air_content", "polytropic_index", "atmospheric_pressure"),
    "supply": ("supply_pressure", "tank_pressure"),
    "load": ("mass", "viscous_friction", "coulomb_friction", "inclination", "gravity"),
    "model": ("laminar_pressure", "friction_velocity", "cavitation_pressure"),
    "operating_point": ("velocity", "external_force", "position", "rod_pressure"),
}
WRONG_VALUES = ('"fast"', "[1.0, 2.0]", "true", "-1.0", "{a = 1}", "nan", "inf")


def _config_documents() -> Iterator[tuple[str, bytes]]:
    values = itertools.cycle(WRONG_VALUES)
    for section, keys in CONFIG_SECTIONS.items():
        for key in keys:
            value = next(values)
            if value == "-1.0" and key in ("velocity", "external_force", "inclination"):
                value = '"fast"'  # these may be negative
            yield f"{section}.{key}={value}", f"[{section}]\n{key} = {value}\n".encode()
    yield "unknown-section", b"[pump]\npressure = 1.0\n"
    yield "unknown-key", b"[cylinder]\nstrokes = 1.0\n"
    yield "section-as-value", b"cylinder = 5\n"
    yield "rod-too-thick", b"[cylinder]\nrod_diameter = 0.2\n"
    yield "tank-above-supply", b"[supply]\ntank_pressure = 3e7\n"
    yield "supply-kind-unknown", b'[supply]\nkind = "gear"\n'
    yield "supply-kind-number", b"[supply]\nkind = 3\n"
    yield "supply-relief-below", b'[supply]\nkind = "load-sensing"\nrelief_pressure = 2e7\n'
    yield "supply-cut-in-above", b'[supply]\nkind = "accumulator"\ncut_in_pressure = 2.25e7\n'
    yield "supply-efficiency-above-one", b"[supply]\nvolumetric_efficiency = 1.5\n"
    yield "supply-flow-negative", b"[supply]\npump_flow = -1.0\n"
    yield "supply-line-volume-text", b'[supply]\nline_volume = "big"\n'
    yield "spool-as-number", b"[model]\nspool_dynamics = 1\n"
    yield "both-pressures", b"[operating_point]\nrod_pressure = 2e6\npiston_pressure = 8e6\n"
    yield "not-toml", NOT_TOML
    yield "binary", BINARY
    yield "nul-bytes", b"[cylinder]\nstroke = 1.0\x00\n"


CONFIG_COMMANDS = (
    ("trim",),
    ("linearise",),
    ("config",),
    ("analyse", "modes", "--out", "out"),
    ("simulate", "--controller", "lqi", "--duration", "1", "--out", "out"),
    ("reproduce", "--quick", "--out", "out"),
    ("study", "montecarlo", "--samples", "1", "--out", "out"),
    ("machine", "--out", "out"),
)


def _config_cases() -> Iterator[Case]:
    commands = itertools.cycle(CONFIG_COMMANDS)
    for name, document in _config_documents():
        command = next(commands)
        yield Case(f"config-{name}-{command[0]}", (*command, "--config", "c.toml"),
                   {"c.toml": document})  # fmt: skip
    for command in CONFIG_COMMANDS:
        yield Case(f"config-missing-{command[0]}", (*command, "--config", "none.toml"))
        yield Case(
            f"config-folder-{command[0]}", (*command, "--config", "c.toml"), {"c.toml": None}
        )


SCENARIO_DOCUMENTS = {
    "axis-not-a-table": b"axis = 3\n",
    "axis-unknown-part": b"[axis.pumps]\nspeed = 1.0\n",
    "axis-unknown-signal": b"[axis.sensors.force]\ndelay = 0.001\n",
    "axis-unknown-key": b"[axis.valves]\ndeadband = 0.03\n",
    "axis-dead-band-text": b'[axis.valves]\ndead_band = "some"\n',
    "axis-sensor-range-reversed": b"[axis.sensors.p_r]\nlow = 1e7\nhigh = 0.0\n",
    "axis-jitter-too-large": b"[axis.timing]\njitter = 0.001\n",
    "duration-huge": b"duration = 1e9\n",
    "duration-text": b'duration = "long"\n',
    "duration-negative": b"duration = -1.0\n",
    "sample-time-above-duration": b"sample_time = 30.0\n",
    "sample-time-zero": b"sample_time = 0.0\n",
    "name-number": b"name = 5\n",
    "name-empty": b'name = ""\n',
    "seed-negative": b"seed = -3\n",
    "seed-float": b"seed = 1.5\n",
    "seed-bool": b"seed = true\n",
    "vertical-number": b"vertical = 1\n",
    "valve-limits-text": b'valve_limits = "yes"\n',
    "noise-negative": b"noise_level = -0.1\n",
    "noise-list": b"noise_level = [0.1]\n",
    "tracking-zero": b"tracking_time = 0.0\n",
    "metrics-step-not-a-step": b"metrics_step = 3.0\n",
    "start-negative": b"start_position = -1.0\n",
    "unknown-key": b"dureation = 3.0\n",
    "reference-number": b"velocity_reference = 5\n",
    "reference-late-start": b"[[velocity_reference]]\nstart = 1.0\n",
    "reference-unknown-key": b"[[velocity_reference]]\nstart = 0.0\nslope = 1.0\n",
    "reference-text": b'[[velocity_reference]]\nstart = 0.0\nvalue = "fast"\n',
    "reference-order": (
        b"[[velocity_reference]]\nstart = 0.0\n[[velocity_reference]]\nstart = 0.0\n"
    ),
    "load-number": b"load = 5\n",
    "load-missing-forces": b"[load]\ntimes = [0.0]\n",
    "load-times-number": b"[load]\ntimes = 5\nforces = [1.0]\n",
    "load-forces-text": b'[load]\ntimes = [0.0]\nforces = ["big"]\n',
    "load-lengths": b"[load]\ntimes = [0.0, 1.0]\nforces = [1.0]\n",
    "load-backwards": b"[load]\ntimes = [1.0, 0.0]\nforces = [1.0, 2.0]\n",
    "load-empty": b"[load]\ntimes = []\nforces = []\n",
    "not-toml": NOT_TOML,
    "binary": BINARY,
    "empty-name-key": b'"" = 1\n',
}
SCENARIO_COMMANDS = (
    ("simulate", "--controller", "lqi", "--out", "out"),
    ("compare", "--controllers", "lqi", "--out", "out"),
    ("study", "montecarlo", "--samples", "1", "--out", "out"),
)


def _scenario_cases() -> Iterator[Case]:
    commands = itertools.cycle(SCENARIO_COMMANDS)
    for name, document in SCENARIO_DOCUMENTS.items():
        command = next(commands)
        yield Case(f"scenario-{name}-{command[0]}", (*command, "--scenario", "s.toml"),
                   {"s.toml": document})  # fmt: skip
    for command in SCENARIO_COMMANDS:
        yield Case(f"scenario-missing-{command[0]}", (*command, "--scenario", "none.toml"))
        yield Case(f"scenario-folder-{command[0]}", (*command, "--scenario", "s.toml"),
                   {"s.toml": None})  # fmt: skip


UNCERTAINTY_DOCUMENTS = {
    "no-section": b"mass = {uniform = [1.0, 2.0]}\n",
    "two-sections": b"[uncertainty]\n[other]\n",
    "unknown-parameter": b"[uncertainty]\nlength = {uniform = [1.0, 2.0]}\n",
    "bad-form": b"[uncertainty]\nmass = 5\n",
    "unknown-kind": b"[uncertainty]\nmass = {triangular = [1.0, 2.0]}\n",
    "one-bound": b"[uncertainty]\nmass = {uniform = [1.0]}\n",
    "text-bounds": b'[uncertainty]\nmass = {uniform = ["a", "b"]}\n',
    "negative-mass": b"[uncertainty]\nmass = {uniform = [-1.0, 2.0]}\n",
    "reversed": b"[uncertainty]\nmass = {uniform = [2.0, 1.0]}\n",
    "negative-std": b"[uncertainty]\nmass = {normal = [1e4, -1.0]}\n",
    "air-content-one": b"[uncertainty]\nair_content = {uniform = [0.5, 1.0]}\n",
    "infinite": b"[uncertainty]\nmass = {uniform = [1.0, inf]}\n",
    "noise-negative": b"[uncertainty]\nnoise_level = {normal = [0.0, 0.1]}\n",
    "delay-too-long": b"[uncertainty]\nsensor_delay = {uniform = [0.0, 2.0]}\n",
    "dead-band-half": b"[uncertainty]\ndead_band = {uniform = [0.0, 0.5]}\n",
    "jitter-beyond-the-sample": b"[uncertainty]\njitter = {uniform = [0.0, 0.001]}\n",
    "delays-together-too-long": b"[uncertainty]\ncommand_delay = {uniform = [0.5, 0.6]}\n"
    b"computation_delay = {uniform = [0.5, 0.6]}\n",
    "not-toml": NOT_TOML,
    "binary": BINARY,
    "empty": b"",
}


def _uncertainty_cases() -> Iterator[Case]:
    kinds = itertools.cycle(("montecarlo", "sensitivity"))
    for name, document in UNCERTAINTY_DOCUMENTS.items():
        kind = next(kinds)
        yield Case(
            f"uncertainty-{name}-{kind}",
            ("study", kind, "--samples", "1", "--out", "out", "--uncertainty", "u.toml"),
            {"u.toml": document},
        )
    study = ("study", "montecarlo", "--samples", "1", "--out", "out", "--uncertainty", "u.toml")
    yield Case("uncertainty-missing", study)
    yield Case("uncertainty-folder", study, {"u.toml": None}, "u.toml")


def _output_cases() -> Iterator[Case]:
    writers: tuple[tuple[str, ...], ...] = (
        ("simulate", "--controller", "lqi", "--duration", "1"),
        ("compare", "--controllers", "lqi", "--duration", "1"),
        ("analyse", "modes", "--count", "3"),
        ("study", "montecarlo", "--samples", "1"),
        ("reproduce", "--quick"),
        ("machine", "--machine", "twin-press"),
    )
    for command in writers:
        yield Case(f"out-empty-{command[0]}", (*command, "--out", ""))
        yield Case(f"out-file-{command[0]}", (*command, "--out", "f"), {"f": b"x"}, "f")
        yield Case(f"out-no-parent-{command[0]}", (*command, "--out", "no/such/dir"))
        yield Case(f"out-under-file-{command[0]}", (*command, "--out", "f/out"), {"f": b"x"})
    files: tuple[tuple[tuple[str, ...], str], ...] = (
        (("config", "--write"), "c.toml"),
        (("scenario", "--write"), "s.toml"),
        (("study", "uncertainty", "--write"), "u.toml"),
    )
    for command, target in files:
        yield Case(f"write-empty-{command[0]}", (*command, ""))
        yield Case(f"write-exists-{command[0]}", (*command, target), {target: b"keep"}, "exists")
        yield Case(f"write-folder-{command[0]}", (*command, "d", "--force"), {"d": None})
        yield Case(f"write-no-parent-{command[0]}", (*command, "no/such/file.toml"))


def _description() -> dict[str, Any]:
    controller = build("lqi", SystemParameters(), OperatingCondition())
    return describe(controller).document()


def _broken_descriptions() -> Iterator[tuple[str, bytes]]:
    """Controller files that are not one: keys missing, shapes wrong, NaN, not JSON."""
    good = _description()
    for key in ("format", "version", "sample_time", "offsets", "law", "plausible_range"):
        document = copy.deepcopy(good)
        del document[key]
        yield f"without-{key}", json.dumps(document).encode()
    for key in ("a", "b", "c", "d", "e"):
        document = copy.deepcopy(good)
        document["law"][key] = [row[:-1] for row in document["law"][key]] or [[1.0]]
        yield f"short-{key}", json.dumps(document).encode()
    edits: dict[str, tuple[tuple[str, ...], Any]] = {
        "nan-in-c": (("law", "c"), [[math.nan, 0.0], [0.0, 0.0]]),
        "text-in-d": (("law", "d"), "gains"),
        "null-offsets": (("offsets", "command"), None),
        "long-command-offset": (("offsets", "command"), [0.1, 0.2, 0.3]),
        "other-format": (("format",), "simulink"),
        "newer-version": (("version",), 99),
        "negative-sample-time": (("sample_time",), -0.001),
        "inverted-range": (("plausible_range", "v"), [1.0, -1.0]),
    }
    for name, (path, value) in edits.items():
        document = copy.deepcopy(good)
        *parents, last = path
        target = document
        for parent in parents:
            target = target[parent]
        target[last] = value
        yield name, json.dumps(document).encode()  # json writes math.nan as NaN
    yield "not-json", b"{format: smismo-controller"
    yield "a-list", b"[1, 2, 3]"
    yield "empty", b""
    yield "binary", BINARY


def _export_cases() -> Iterator[Case]:
    export = ("export", "--controller", "lqi", "--out", "out")
    yield Case("export-unknown-controller", ("export", "--controller", "pid", "--out", "out"),
               message="unknown controller")  # fmt: skip
    for name in ("mpc", "mpc-kf"):
        yield Case(f"export-{name}-continuous", ("export", "--controller", name, "--domain",
                                                 "continuous", "--out", "out"),
                   message="sampled controller only")  # fmt: skip
        yield Case(f"export-{name}-single", ("export", "--controller", name, "--format", "c",
                                             "--precision", "single", "--out", "out"),
                   message="double precision only")  # fmt: skip
    yield Case("export-no-out", ("export", "--controller", "lqi"))
    yield Case("export-format", (*export, "--format", "simulink"))
    yield Case("export-precision", (*export, "--precision", "half"))
    yield Case("export-single-st", (*export, "--format", "st", "--precision", "single"))
    for value in ("0", "-1ms", "2s", "nan", "fast"):
        yield Case(f"export-sample-time={value}", (*export, "--sample-time", value))
    yield Case("export-tracking-time=0", (*export, "--tracking-time", "0"))
    yield Case("export-anti-windup-fsf", ("export", "--controller", "fsf", "--anti-windup",
                                          "--out", "out"), message="no integrator")  # fmt: skip
    for name in ("", "f", "no/such/dir", "f/out"):
        files: dict[str, bytes | None] = {"f": b"x"} if name.startswith("f") else {}
        yield Case(f"export-out={name!r}", ("export", "--controller", "lqi", "--out", name), files)
    for compiler in ("no-such-compiler", "false"):
        yield Case(f"export-fmu-CC={compiler}", (*export, "--format", "fmu"),
                   message="C compiler", environment={"CC": compiler})  # fmt: skip
    yield Case("export-fmu-no-compiler", (*export, "--format", "fmu"), message="no C compiler",
               environment={"CC": "", "PATH": "/nonexistent"})  # fmt: skip
    commands = (
        ("simulate", "--duration", "1", "--controller-file"),
        ("compare", "--duration", "1", "--controller-file"),
        ("study", "montecarlo", "--samples", "1", "--out", "out", "--controller-file"),
    )
    broken = list(_broken_descriptions())
    for index, (name, content) in enumerate(broken):
        command = commands[index % len(commands)]
        yield Case(f"controller-file-{name}-{command[0]}", (*command, "x/controller.json"),
                   {"x": None, "x/controller.json": content}, "controller.json")  # fmt: skip
    good = json.dumps(_description()).encode()
    for command in commands:
        yield Case(f"controller-file-missing-{command[0]}", (*command, "none.json"))
        yield Case(f"controller-file-empty-folder-{command[0]}", (*command, "x"), {"x": None})
        yield Case(f"controller-file-txt-{command[0]}", (*command, "x.txt"), {"x.txt": good})
        yield Case(f"controller-file-c-alone-{command[0]}", (*command, "x/smismo_controller.c"),
                   {"x": None, "x/smismo_controller.c": b"int x;"}, "controller.json")  # fmt: skip
        yield Case(
            f"controller-file-c-no-header-{command[0]}",
            (*command, "x/smismo_controller.c"),
            {"x": None, "x/smismo_controller.c": b"int x;", "x/controller.json": good},
            "smismo_controller.h",
        )
    other = generate_c(describe(build("lqg-i-gs", SystemParameters(), OperatingCondition())))
    own = generate_c(describe(build("lqi", SystemParameters(), OperatingCondition())))
    pairs = {
        "c-of-another-controller": (other.header, other.source, "was not exported with"),
        "c-header-edited": (own.header.replace("SMISMO_NZ 2", "SMISMO_NZ 5"), own.source,
                            "SMISMO_NZ is 5"),
    }  # fmt: skip
    for name, (header, source, message) in pairs.items():
        yield Case(
            f"controller-file-{name}", ("simulate", "--controller-file", "x/smismo_controller.c"),
            {"x": None, "x/controller.json": describe(
                build("lqi", SystemParameters(), OperatingCondition())).dumps().encode(),
             "x/smismo_controller.h": header.encode(), "x/smismo_controller.c": source.encode()},
            message,
        )  # fmt: skip
    yield Case(
        "export-a-target-is-a-folder", (*export, "--format", "c"),
        {"out": None, "out/smismo_controller.h": None}, "smismo_controller.h",
    )  # fmt: skip
    yield Case(
        "controller-file-and-controller",
        ("simulate", "--controller", "lqi", "--controller-file", "x.json"),
        {"x.json": good},
    )
    yield Case(
        "controller-file-anti-windup",
        ("simulate", "--controller-file", "x.json", "--anti-windup", "on"),
        {"x.json": good},
        "designed at export",
    )
    yield Case(
        "controller-file-vertical-sample-time",
        ("simulate", "--controller-file", "x.json", "--scenario", "s.toml"),
        {"x.json": good, "s.toml": b'name = "slow"\nsample_time = 0.002\n'},
    )


def _record_csv(rows: int = 50, moving: bool = True, header: str = "") -> bytes:
    """A small record in SI: the piston moving 10 mm (or not at all)."""
    names = header or "time,x_vp,x_vr,x_p,p_p,p_r"
    lines = [names]
    for k in range(rows):
        position = 0.9 + (0.01 * k / rows if moving else 0.0)
        lines.append(f"{k * 1e-3!r},0.3,0.3,{position!r},7.7e6,2e6")
    return ("\n".join(lines) + "\n").encode()


def _identify_cases() -> Iterator[Case]:
    run = ("identify", "--data", "r.csv", "--out", "out", "--quiet")
    good = _record_csv()
    bodies = {
        "missing-commands": good.replace(b"time,x_vp,x_vr,", b"time,").replace(b",0.3,0.3,", b","),
        "unknown-column": good.replace(b"p_r\n", b"p_r,temperature\n").replace(
            b"2e6\n", b"2e6,40\n"),
        "time-backwards": good.replace(b"\n0.003,", b"\n0.001,", 1),
        "no-motion": _record_csv(moving=False),
        "unit-not-one": good.replace(b"p_p,", b"p_p [psi],", 1),
        "nan-row": good.replace(b",7.7e6,", b",nan,", 1),
        "empty": b"",
        "binary": BINARY,
    }  # fmt: skip
    messages = {"missing-commands": "missing columns x_vp, x_vr", "no-motion": "does not move",
                "unit-not-one": "'psi' is not a unit", "time-backwards": "does not increase",
                "unknown-column": "unknown column 'temperature'"}  # fmt: skip
    for name, body in bodies.items():
        yield Case(f"identify-{name}", run, {"r.csv": body}, messages.get(name, "r.csv"))
    yield Case("identify-missing-file", run, {}, "r.csv")
    yield Case("identify-bad-key", (*run, "--fit", "load.viscosity"), {"r.csv": good},
               "not a numeric parameter")  # fmt: skip
    yield Case("identify-key-twice", (*run, "--fit", "load.mass,load.mass"), {"r.csv": good},
               "named twice")  # fmt: skip
    yield Case("identify-segment-zero", (*run, "--segment", "0"), {"r.csv": good}, "--segment")
    yield Case("identify-bad-validation", (*run, "--validate", "v.csv"),
               {"r.csv": good, "v.csv": b"time,x_vp\n0,0\n"}, "v.csv")  # fmt: skip
    yield Case("identify-mat-not-mat", ("identify", "--data", "r.mat", "--out", "out"),
               {"r.mat": b"not a mat file"}, "not a MATLAB")  # fmt: skip
    yield Case("identify-no-out", ("identify", "--data", "r.csv"), {"r.csv": good})
    experiment = ("experiment", "--duration", "5", "--out")
    yield Case("experiment-not-csv", (*experiment, "exp.txt"), {}, "CSV")
    yield Case("experiment-no-folder", (*experiment, "no/exp.csv"))
    yield Case("experiment-too-short", ("experiment", "--duration", "0.5", "--out", "e.csv"),
               message="out of range")  # fmt: skip
    yield Case("experiment-step-zero", (*experiment, "e.csv", "--step", "0"), {}, "--step")
    yield Case("experiment-negative-seed", (*experiment, "e.csv", "--seed", "-1"), {}, "--seed")


CASES = [
    *_identify_cases(),
    *_export_cases(),
    *_operating_point_cases(),
    *_flag_cases(),
    *_size_cases(),
    *_config_cases(),
    *_scenario_cases(),
    *_uncertainty_cases(),
    *_output_cases(),
]


def _listing(folder: Path) -> dict[str, bytes | None]:
    return {
        str(path.relative_to(folder)): None if path.is_dir() else path.read_bytes()
        for path in sorted(folder.rglob("*"))
    }


def test_the_corpus_is_large_and_its_names_are_distinct() -> None:
    assert len(CASES) >= 150
    names = [case.name for case in CASES]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    assert not duplicates


@pytest.mark.parametrize("case", CASES, ids=str)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    case: Case,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    for key, value in case.environment.items():
        monkeypatch.setenv(key, value)
    for name, content in case.files.items():
        if content is None:
            (tmp_path / name).mkdir()
        else:
            (tmp_path / name).write_bytes(content)
    before = _listing(tmp_path)
    status = main(list(case.argv))
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2, (status, captured.err[-500:])
    assert len(lines) == 1 and lines[0].startswith("smismo: error: "), captured.err[-2000:]
    assert "Traceback" not in captured.err
    assert case.message in lines[0]
    assert ".partial-" not in lines[0] and ".tmp" not in lines[0]  # the user's paths only
    assert captured.out == ""
    assert _listing(tmp_path) == before  # nothing written, nothing removed
