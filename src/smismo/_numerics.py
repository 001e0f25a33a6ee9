"""The compiled libraries smismo computes with, loaded so that their threads leave Ctrl-C.

scipy's and slycot's BLAS start their threads when they are loaded, and numba's pool is
started here. Loaded inside :func:`~smismo._signals.threads_without_interrupts`, every one
of those threads blocks SIGINT, so the kernel delivers a Ctrl-C to the main thread (see
:mod:`smismo._signals`). numpy's BLAS is loaded the same way by ``import smismo``.

Every smismo module that uses scipy, numba or python-control imports this module first,
before any of them (``import smismo._numerics``, its own import section; a test checks it).
Signal masks are the main thread's to set: a program that first uses smismo from another
thread imports ``smismo._numerics`` in its main thread first to keep that guarantee.
"""

from __future__ import annotations

import contextlib

from smismo._signals import threads_without_interrupts

__all__: list[str] = []

with threads_without_interrupts():
    import numba
    import scipy.linalg  # noqa: F401  (scipy's BLAS)

    with contextlib.suppress(ImportError):  # python-control's, imported where it is used
        import slycot  # noqa: F401  (slycot's BLAS)
    numba.get_num_threads()  # starts numba's pool of the parallel kernels
