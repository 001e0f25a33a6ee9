"""The one place that compiles plant physics with numba.

Every function of :mod:`smismo.plant` is compiled once (and cached on disk), then
serves the scipy reference solver, the trim and linearisation code and the compiled
fixed-step simulation kernel alike. Setting the environment variable
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, e.g. for debugging.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["jit"]

_Function = TypeVar("_Function", bound=Callable[..., Any])


def jit(function: _Function) -> _Function:
    """Compile ``function`` in nopython mode, cached on disk; the signature is kept for mypy.

    Parameters
    ----------
    function : callable
        A function of plain floats, arrays and NamedTuples.

    Returns
    -------
    callable
        The compiled function, callable from Python and from other compiled code.
    """
    return cast(_Function, numba.njit(cache=True, nogil=True)(function))
