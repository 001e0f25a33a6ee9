"""Ctrl-C reaches Python's handler in the main thread, also past a solver's own handler.

OSQP installs its own SIGINT handler for the length of a solve (the handler is the
process's, for every thread) and restores Python's after it. A Ctrl-C its handler catches
ends the solve with the status OSQP_SIGINT, but one that arrives after the solver's last
check of its flag is lost, and the run goes on. Two pieces keep every Ctrl-C:

- :func:`threads_without_interrupts`: the threads the libraries start when smismo loads
  them (numpy's BLAS with the package, scipy's and slycot's BLAS and numba's pool with
  :mod:`smismo._numerics`), the OpenMP team of the batch kernel's first call, and those of
  a pool of worker processes (:func:`smismo.study.pools.worker_pool`) block SIGINT, so
  the kernel delivers it to the main thread;
- :func:`interrupts_held`: the main thread blocks SIGINT while OSQP solves (the compiled
  predictive loop: over a piece of its samples and their solves, which ends early once
  :func:`interrupt_pending`); the signal stays pending and reaches Python's handler once
  the solve has returned.

Where signal masks do not exist (Windows) they do nothing and OSQP's status is the only
way through.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["interrupt_pending", "interrupts_held", "threads_without_interrupts"]


def _maskable() -> bool:
    return hasattr(signal, "pthread_sigmask") and (
        threading.current_thread() is threading.main_thread()
    )


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """Hold SIGINT back from the main thread inside; a pending one is delivered after."""
    if not _maskable():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


threads_without_interrupts = interrupts_held
"""Threads started inside inherit the block of SIGINT (the main thread's ends with it)."""


def interrupt_pending() -> bool:
    """Whether a SIGINT waits (held back by :func:`interrupts_held`); false without masks."""
    return _maskable() and signal.SIGINT in signal.sigpending()
