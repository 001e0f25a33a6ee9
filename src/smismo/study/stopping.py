"""Asking a worker process's runs to stop: the stop event of its pool, and its error.

:func:`smismo.study.engines.worker_pool` gives each pool an event its workers keep
(:func:`keep_stop_event`); :func:`smismo.study.engines.stop_workers` sets it. A task of
many runs asks :func:`stop_requested` between runs and raises :class:`RunsStoppedError`
once it is set: a pool shut down after an error or a Ctrl-C then waits for no more than
the run each worker is in.
"""

from __future__ import annotations

from typing import Any

from smismo.errors import SmismoError

__all__ = ["RunsStoppedError", "keep_stop_event", "stop_requested"]

_STOP: Any = None
"""In a worker process: its pool's stop event (a ``multiprocessing`` event)."""


class RunsStoppedError(SmismoError, RuntimeError):
    """Runs asked to stop before they were all computed."""


def keep_stop_event(event: Any) -> None:
    """In a worker process, as it starts: the stop event of its pool."""
    global _STOP
    _STOP = event


def stop_requested() -> bool:
    """Whether this process is a worker whose pool was stopped."""
    return _STOP is not None and bool(_STOP.is_set())
