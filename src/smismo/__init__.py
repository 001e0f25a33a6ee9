"""smismo: separate meter-in separate meter-out hydraulic actuators, modelled and controlled.

The names below are smismo's public API; each loads its module when it is first used, so
that ``import smismo`` (and the command line's ``--help``) stays quick.

Examples
--------
>>> from smismo import SystemParameters, find_operating_point, linearise
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> linearise(op).state_labels
['v', 'p_p', 'p_r']
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from smismo._signals import threads_without_interrupts

with threads_without_interrupts():  # numpy's BLAS threads leave Ctrl-C to the main thread
    import numpy  # noqa: F401  (scipy's and numba's: smismo._numerics)

if TYPE_CHECKING:
    from smismo.config import Configuration, load_config, save_config
    from smismo.errors import (
        ConfigError,
        ParameterError,
        SmismoError,
        UnitError,
        UnreachableOperatingPoint,
    )
    from smismo.linear import Modes, linearise, modes
    from smismo.params import (
        Cylinder,
        Fluid,
        Load,
        ModelOptions,
        OperatingCondition,
        Supply,
        SystemParameters,
        Valve,
    )
    from smismo.trim import OperatingPoint, find_operating_point, operating_point_for, steady_state

    __version__: str

_HOMES = {
    "smismo.config": ("Configuration", "load_config", "save_config"),
    "smismo.errors": (
        "ConfigError",
        "ParameterError",
        "SmismoError",
        "UnitError",
        "UnreachableOperatingPoint",
    ),
    "smismo.linear": ("Modes", "linearise", "modes"),
    "smismo.params": (
        "Cylinder",
        "Fluid",
        "Load",
        "ModelOptions",
        "OperatingCondition",
        "Supply",
        "SystemParameters",
        "Valve",
    ),
    "smismo.trim": (
        "OperatingPoint",
        "find_operating_point",
        "operating_point_for",
        "steady_state",
    ),
}
"""Where each public name is defined."""
_HOME = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "ConfigError",
    "Configuration",
    "Cylinder",
    "Fluid",
    "Load",
    "ModelOptions",
    "Modes",
    "OperatingCondition",
    "OperatingPoint",
    "ParameterError",
    "SmismoError",
    "Supply",
    "SystemParameters",
    "UnitError",
    "UnreachableOperatingPoint",
    "Valve",
    "__version__",
    "find_operating_point",
    "linearise",
    "load_config",
    "modes",
    "operating_point_for",
    "save_config",
    "steady_state",
]


def __getattr__(name: str) -> Any:
    """A public name, from its module (imported at first use), or the version."""
    if name == "__version__":
        value: Any = _version()
    elif name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
    else:
        raise AttributeError(f"module 'smismo' has no attribute {name!r}")
    globals()[name] = value
    return value


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("smismo")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
