"""The compiled libraries smismo computes with, loaded so that their threads leave Ctrl-C.

numba's pool is started here, and every later import of scipy, slycot, osqp or
python-control (smismo imports them where they are used, to start quickly) runs inside
:func:`~smismo._signals.threads_without_interrupts`: the threads their BLAS starts when
it is loaded block SIGINT, so the kernel delivers a Ctrl-C to the main thread (see
:mod:`smismo._signals`). numpy's BLAS is loaded the same way by ``import smismo``.

Every smismo module that uses scipy, numba or python-control imports this module first,
before any of them (``import smismo._numerics``, its own import section; a test checks it).
Signal masks are the main thread's to set: a program that first uses smismo from another
thread imports ``smismo._numerics`` in its main thread first to keep that guarantee.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from smismo._signals import threads_without_interrupts

__all__: list[str] = []

MASKED = ("scipy", "slycot", "osqp", "control")
"""The packages whose modules are loaded with SIGINT blocked (theirs and their BLAS's)."""


class _MaskedLoader(importlib.abc.Loader):
    """A module's own loader, with SIGINT blocked while it loads and runs its module.

    An extension's library is loaded in ``create_module``; everything else is the loader's.
    """

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        with threads_without_interrupts():
            return self._loader.create_module(spec)  # type: ignore[no-any-return]

    def exec_module(self, module: ModuleType) -> None:
        with threads_without_interrupts():
            self._loader.exec_module(module)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)  # resource readers, get_data, is_package, ...


class _MaskedFinder(importlib.abc.MetaPathFinder):
    """Finds :data:`MASKED` packages' modules as the path does, with :class:`_MaskedLoader`."""

    def find_spec(
        self, name: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if name.partition(".")[0] not in MASKED:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _MaskedLoader(spec.loader)
        return spec


if not any(isinstance(finder, _MaskedFinder) for finder in sys.meta_path):
    sys.meta_path.insert(0, _MaskedFinder())

with threads_without_interrupts():
    import numba

    numba.get_num_threads()  # starts numba's pool of the parallel kernels
