"""The compiled libraries smismo computes with, loaded so that their threads leave Ctrl-C.

numba's pool is started here, and every later import of scipy, slycot, osqp or
python-control (smismo imports them where they are used, to start quickly) runs with
SIGINT blocked in the importing thread: the threads their BLAS starts when it is loaded
inherit the block, so the kernel delivers a Ctrl-C to the main thread (see
:mod:`smismo._signals`). numpy's BLAS is loaded the same way by ``import smismo``.

Every smismo module that uses scipy, numba or python-control imports this module first,
before any of them (``import smismo._numerics``, its own import section; a test checks it).
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from types import ModuleType
from typing import Any

__all__: list[str] = []

MASKED = ("scipy", "slycot", "osqp", "control")
"""The packages whose modules are loaded with SIGINT blocked (theirs and their BLAS's)."""


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread, whichever it is, inside (the threads started inherit it)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _masked(method: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def run(argument: Any) -> Any:
        with _sigint_blocked():
            return method(argument)

    return run


def _mask_loader(loader: Any) -> None:
    """Make ``loader`` (the spec's own instance) load with SIGINT blocked.

    An extension's library is loaded in ``create_module``, a module runs in
    ``exec_module``; a loader that is a class (the builtin and frozen importers) is left
    as it is.
    """
    if isinstance(loader, type) or getattr(loader, "_smismo_masked", False):
        return
    with contextlib.suppress(AttributeError):  # a loader without an instance dictionary
        loader.create_module = _masked(loader.create_module)
        loader.exec_module = _masked(loader.exec_module)
        loader._smismo_masked = True


class _MaskedFinder(importlib.abc.MetaPathFinder):
    """Finds :data:`MASKED` packages' modules as the other finders do, their loaders masked."""

    def find_spec(
        self, name: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if name.partition(".")[0] not in MASKED:
            return None
        for finder in sys.meta_path:
            if _is_ours(finder) or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                if spec.loader is not None:
                    _mask_loader(spec.loader)
                return spec
        return None


def _is_ours(finder: object) -> bool:
    """Whether ``finder`` is a :class:`_MaskedFinder` (also of this module loaded again)."""
    kind = type(finder)
    return kind.__module__ == __name__ and kind.__qualname__ == _MaskedFinder.__qualname__


if not any(_is_ours(finder) for finder in sys.meta_path):
    sys.meta_path.insert(0, _MaskedFinder())

with _sigint_blocked():
    import numba

    numba.get_num_threads()  # starts numba's pool of the parallel kernels
