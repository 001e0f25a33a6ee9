"""smismo: separate meter-in separate meter-out hydraulic actuators, modelled and controlled.

The layers, each importing only from those before it::

    units -> params -> config -> plant -> trim -> linear -> cli

Examples
--------
>>> from smismo import SystemParameters, find_operating_point, linearise
>>> op = find_operating_point(SystemParameters(), velocity=0.03, external_force=100e3,
...                           rod_pressure=20e5)
>>> linearise(op).state_labels
['v', 'p_p', 'p_r']
"""

from __future__ import annotations

import contextlib
from importlib.metadata import PackageNotFoundError, version

from smismo._signals import threads_without_interrupts

with threads_without_interrupts():  # the threads the libraries start leave Ctrl-C to main
    import numba
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401  (scipy's BLAS)

    with contextlib.suppress(ImportError):  # python-control, imported where it is used
        import slycot  # noqa: F401  (slycot's BLAS)
    numba.get_num_threads()  # starts numba's pool of the parallel kernels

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

try:
    __version__ = version("smismo")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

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
