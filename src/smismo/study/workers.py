"""Worker processes and the process waiting for them: stopping their runs, and waiting.

:func:`smismo.study.pools.worker_pool` gives each pool an event its workers keep
(:func:`keep_stop_event`); :func:`smismo.study.pools.stop_workers` sets it. A task of
many runs asks :func:`stop_requested` between runs and raises :class:`RunsStoppedError`
once it is set: a pool shut down after an error or a Ctrl-C then waits for no more than
the run each worker is in. :func:`completed` waits for a pool's tasks and sees the pool
break even where it leaves them waiting.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from smismo.errors import SmismoError

__all__ = ["RunsStoppedError", "completed", "keep_stop_event", "stop_requested"]

BROKEN_CHECK = 1.0
"""How often a wait for a pool's tasks looks whether the pool broke (:func:`completed`) [s]."""
_T = TypeVar("_T")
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


def completed(
    futures: Iterable[concurrent.futures.Future[_T]], pool: concurrent.futures.Executor
) -> Iterator[concurrent.futures.Future[_T]]:
    """:func:`concurrent.futures.as_completed`, ending where ``pool`` broke regardless.

    Where ``pool`` broke without failing ``futures``, it raises
    :class:`BrokenProcessPool`. A pool that loses a worker fails every task waiting on it,
    except on Python 3.11 while tasks withdrawn from it wait too: its manager thread then
    stops with an error at the first of those and leaves the rest waiting for ever. Every
    :data:`BROKEN_CHECK` without a result, the pool's broken mark (CPython's
    ``_broken``) is looked at.
    """
    waiting = set(futures)
    while waiting:
        done, waiting = concurrent.futures.wait(
            waiting, timeout=BROKEN_CHECK, return_when=concurrent.futures.FIRST_COMPLETED
        )
        yield from done
        if waiting and not done and getattr(pool, "_broken", False):
            raise BrokenProcessPool("the pool's workers were lost")
