"""The one place that compiles plant physics with numba.

Functions are inlined into their callers at numba's IR level (``inline="always"``): the
physics is written as small functions, and calling them as functions costs about as much
as evaluating them (measured: 84 against 55 ns per state derivative).

Every function of :mod:`smismo.plant` is compiled once (and cached on disk), then
serves the scipy reference solver, the trim and linearisation code and the compiled
fixed-step simulation kernel alike. Setting the environment variable
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, e.g. for debugging.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final, TypeVar, cast

import numba

__all__ = ["jit"]

_Function = TypeVar("_Function", bound=Callable[..., Any])
_ERROR_MODEL: Final = "numpy"
"""Division by zero gives inf or nan instead of raising: no zero checks in the hot loop
(the kernel watches the state for non-finite values itself)."""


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
    compiled = numba.njit(cache=True, nogil=True, error_model=_ERROR_MODEL, inline="always")
    return cast(_Function, compiled(function))
