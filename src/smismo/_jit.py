"""The one place that compiles plant physics with numba.

Small functions are inlined into their callers at numba's IR level (``inline="always"``):
the physics is written as small functions, and calling them costs about as much as
evaluating them (measured: 84 against 55 ns per state derivative). The larger ones
(:func:`jit_entry`) stay calls of their own: inlining them as well took the kernel's first
compilation from 2.8 to 9.8 s for a few per cent of speed.

Every function of :mod:`smismo.plant` is compiled once (and cached on disk), then
serves the scipy reference solver, the trim and linearisation code and the compiled
fixed-step simulation kernel alike. Setting the environment variable
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, e.g. for debugging.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final, TypeVar, cast

import numba
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["carray", "jit", "jit_entry", "stack_buffer"]

_Function = TypeVar("_Function", bound=Callable[..., Any])
_ERROR_MODEL: Final = "numpy"
"""Division by zero gives inf or nan instead of raising: no zero checks in the hot loop
(the kernel watches the state for non-finite values itself)."""


def jit_entry(function: _Function) -> _Function:
    """Compile like :func:`jit` but keep the function a call of its own in its callers.

    For the larger functions (a state derivative, a Jacobian, the kernel loop): inlining
    them too multiplies the compile time several-fold for little speed.
    """
    compiled = numba.njit(cache=True, nogil=True, error_model=_ERROR_MODEL)
    return cast(_Function, compiled(function))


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


@intrinsic
def _stack_buffer(typingctx: Any, count: Any) -> Any:  # pragma: no cover - compiled only
    if not isinstance(count, types.IntegerLiteral):
        return None
    size = count.literal_value

    def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)

    return types.CPointer(types.float64)(count), codegen


stack_buffer = cast(Callable[[int], Any], _stack_buffer)
"""``stack_buffer(N)``: a pointer to N float64 on the compiled function's stack (N constant).

``numba.carray(stack_buffer(N), shape)`` is an array that lives as long as the call:
scratch space the compiler keeps in registers where it can, which a heap array (that it
must assume other arrays may alias) never is. Compiled code only.
"""
carray = cast(Callable[..., Any], numba.carray)  # type: ignore[attr-defined]
"""``numba.carray(pointer, shape)``: an array over memory a pointer gives (compiled code)."""
