"""The one place that compiles plant physics with numba.

Small functions are inlined into their callers at numba's IR level (``inline="always"``):
the physics is written as small functions, whose calls would cost about as much as their
work. The larger ones (:func:`jit_entry`) stay calls of their own, which keeps the
kernel's first compilation short for little speed (``benchmarks/`` measures both).

Every function of :mod:`smismo.plant` is compiled once (and cached on disk), then
serves the scipy reference solver, the trim and linearisation code and the compiled
fixed-step simulation kernel alike. Setting the environment variable
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, e.g. for debugging.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterator
from typing import Any, Final, TypeVar, cast

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.caching import NullCache
from numba.extending import intrinsic

__all__ = [
    "CYCLE_COUNTER",
    "bound_entry",
    "carray",
    "compile_shared",
    "cycle_count",
    "jit",
    "jit_entry",
    "stack_buffer",
]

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


CYCLE_COUNTER: Final = platform.machine().lower() in {"x86_64", "amd64"}
"""Whether :func:`cycle_count` reads the processor's time-stamp counter (x86-64: constant
rate on current processors); elsewhere it returns 0 (on AArch64 the corresponding register
may not be readable from user code)."""


@intrinsic
def _cycle_count(typingctx: Any) -> Any:  # pragma: no cover - compiled only
    def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
        if not CYCLE_COUNTER:
            return context.get_constant(types.int64, 0)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(64), []), "llvm.readcyclecounter"
        )
        return builder.call(function, [])

    return types.int64(), codegen


_counter = cast(Callable[[], int], _cycle_count)


def _cycle_count_python() -> int:
    return time.perf_counter_ns()


def _cycle_count_compiled() -> int:  # pragma: no cover - compiled
    return _counter()


cycle_count: Callable[[], int] = (
    _cycle_count_python
    if getattr(numba.config, "DISABLE_JIT", False)
    else numba.njit(cache=True, nogil=True)(_cycle_count_compiled)
)
"""``cycle_count()``: the time-stamp counter [cycles] (0 where :data:`CYCLE_COUNTER` is
false; nanoseconds with ``NUMBA_DISABLE_JIT=1``).

A clock for compiled code (numba has none): calibrate it against :func:`time.perf_counter`
over the interval measured.
"""


def bound_entry(function: _Function, *arguments: Any) -> _Function:
    """``function``'s compiled code for the types of ``arguments``, without numba's dispatch.

    A compiled function called from Python first finds the types of its arguments, which
    for NamedTuples of arrays costs more than a short call itself (about 14 of 18 us for
    the predictive loop's arguments, measured). For a caller that calls ``function``
    many times with arguments of the same types (the same arrays, other integers), this
    resolves them once, compiling (or loading) as a first call would. Calling the result
    with arguments of other types is an error the caller must not make. Returns
    ``function`` itself where it is not compiled (``NUMBA_DISABLE_JIT=1``).
    """
    dispatcher: Any = function
    if not isinstance(dispatcher, numba.core.registry.CPUDispatcher):
        return function
    signature = compile_shared(function, *arguments)
    compiled: Any = dispatcher.overloads[signature]
    return cast(_Function, compiled.entry_point)


def compile_shared(function: Callable[..., Any], *arguments: Any) -> tuple[Any, ...]:
    """Compile (or load) ``function`` for the types of ``arguments``, once per machine.

    Numba's disk cache has no lock: processes that start together (a study's workers and
    the process that queued them) would each compile a kernel that none has cached yet,
    on cores the others need. Here the first to arrive compiles and caches it under a
    file lock while the others wait, then load what it cached (without the lock, so that
    loading stays parallel). Returns the signature (``()`` where ``function`` is not
    compiled, ``NUMBA_DISABLE_JIT=1``).
    """
    dispatcher: Any = function
    if not isinstance(dispatcher, numba.core.registry.CPUDispatcher):
        return ()
    signature = tuple(dispatcher.typeof_pyval(argument) for argument in arguments)
    if signature not in dispatcher.overloads:
        cached = not isinstance(getattr(dispatcher, "_cache", None), NullCache)
        with _compile_lock(dispatcher.py_func) if cached else contextlib.nullcontext():
            dispatcher.compile(signature)
    return signature


_LOCK_WAIT = 900.0
"""The longest a process waits for another's compilation before compiling itself [s]."""


def _lock_folder() -> str:
    """numba's cache folder, or a folder of this user's own in the temporary folder."""
    folder = getattr(numba.config, "CACHE_DIR", "")
    if not folder:
        folder = os.path.join(tempfile.gettempdir(), f"smismo-compile-{os.getuid()}")
    os.makedirs(folder, mode=0o700, exist_ok=True)
    return folder


@contextlib.contextmanager
def _compile_lock(function: Callable[..., Any]) -> Iterator[None]:
    """Held while ``function`` is compiled by the first of the machine's processes.

    A process that finds the lock taken waits until it is free and goes on without it
    (the compilation it waited for is in the cache now). Where locks cannot be had (no
    ``fcntl``, a folder one cannot write to, a file system without ``flock``), or another
    process holds it longer than :data:`_LOCK_WAIT`, nothing is locked: the worst case is
    the compilation twice, as without the lock.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    code = function.__code__
    name = f"{function.__module__}.{function.__qualname__}:{code.co_filename}:{platform.node()}"
    digest = hashlib.sha256(name.encode()).hexdigest()[:16]
    try:
        path = os.path.join(_lock_folder(), f"smismo-compile-{digest}.lock")
        descriptor = os.open(path, os.O_RDONLY | os.O_CREAT, 0o600)
    except OSError:
        yield
        return
    try:
        if _take(fcntl, descriptor):
            try:
                yield
            finally:
                fcntl.flock(descriptor, fcntl.LOCK_UN)
        else:  # waited for another process' compilation (load it), or no lock to be had
            yield
    finally:
        os.close(descriptor)


def _take(fcntl: Any, descriptor: int) -> bool:
    """Whether this process holds the lock now, having taken it at once.

    False after waiting for another process to let go of it (taken and let go again at
    once), or where none can be had (a file system without flock, a wait past
    :data:`_LOCK_WAIT`).
    """
    deadline = time.monotonic() + _LOCK_WAIT
    waited = False
    while True:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:  # another process holds it
            if time.monotonic() > deadline:
                return False
            waited = True
            time.sleep(0.05)
            continue
        except OSError:  # a file system without flock
            return False
        if waited:
            fcntl.flock(descriptor, fcntl.LOCK_UN)
        return not waited
