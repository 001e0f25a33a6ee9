"""The local engine: pools of worker processes, and a study's batches run on them.

A pool's workers block SIGINT and stop with their parent; :func:`stop_workers` asks
their tasks to stop between runs. A pool that loses a worker (killed, out of memory) is
started again, up to :data:`MAX_LOSSES` times, and the batches it did not finish go to
the new one.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba

from smismo._signals import threads_without_interrupts
from smismo.errors import ParameterError, SmismoError
from smismo.study.robustness import StudyDefinition, evaluate_runs
from smismo.study.workers import completed, keep_stop_event, stop_requested

__all__ = [
    "MAX_LOSSES",
    "MAX_WORKERS",
    "Batches",
    "StudyError",
    "WorkerPools",
    "evaluate_single_threaded",
    "run_local",
    "stop_workers",
    "submit_batches",
    "worker_pool",
]

MAX_WORKERS = 256
"""The most worker processes a study may start."""
MAX_LOSSES = 3
"""How often worker processes may be lost (killed, out of memory) before a study stops."""
_WATCH_PERIOD = 0.5
"""How often a worker looks whether its parent is still there [s]."""


class StudyError(SmismoError, RuntimeError):
    """A study could not go on (its workers were lost); it can be resumed."""


def evaluate_single_threaded(
    definition: StudyDefinition, indices: Sequence[int]
) -> list[list[Any]]:
    """:func:`evaluate_runs` on one thread (for worker processes sharing the cores).

    In a worker of :func:`worker_pool`, it stops between runs once the pool is stopped.
    """
    numba.set_num_threads(1)
    return evaluate_runs(definition, indices, stop=stop_requested)


_STOP_EVENTS: weakref.WeakKeyDictionary[concurrent.futures.Executor, Any] = (
    weakref.WeakKeyDictionary()
)
"""The stop event of each pool :func:`worker_pool` started, by pool."""


def _start_worker(parent: int, stop: Any) -> None:
    """A worker process's start: its pool's stop event kept, its parent watched.

    SIGINT is let through (a process started while its parent held it back inherits the
    block), as in any process: a Ctrl-C at the terminal reaches every worker.
    """
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    keep_stop_event(stop)
    _watch_parent(parent)


def _watch_parent(parent: int) -> None:
    """In a worker process: end it as soon as the process that started it is gone."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_WATCH_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, name="smismo-parent-watch", daemon=True).start()


def worker_pool(workers: int | None = None) -> concurrent.futures.ProcessPoolExecutor:
    """Worker processes: the local engine's, and a study's own tasks' (metering draws).

    ``workers`` processes, 1 to :data:`MAX_WORKERS` (by default one per core this process
    may use), started afresh (``spawn``: no state inherited) and each ending as soon as
    the process that started it is gone.

    Raises
    ------
    ParameterError
        If ``workers`` is out of range.
    """
    if workers is None:
        affinity = getattr(os, "sched_getaffinity", None)
        workers = len(affinity(0)) if affinity is not None else os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ParameterError(f"workers = {workers!r} is out of range: allowed 1 to {MAX_WORKERS}")
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_start_worker,
        initargs=(os.getpid(), stop),
    )
    _STOP_EVENTS[pool] = stop
    with threads_without_interrupts():  # the pool's own threads, started by its first task,
        pool.submit(int)  # leave a Ctrl-C to the main thread (smismo._signals)
    return pool


class WorkerPools:
    """One pool of workers (:func:`worker_pool`) for several studies in turn.

    :meth:`current` gives the pool, started on first use and started again should it
    have lost a worker (a broken pool refuses work), so that each study starts on a
    working pool. Use as a context manager: the pool is shut down at its end, the tasks
    no worker has taken withdrawn and those taken finished; left by an exception (a
    Ctrl-C, say), those are stopped first (:func:`stop_workers`).
    """

    def __init__(self, workers: int | None = None) -> None:
        self._workers = workers
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    def current(self) -> concurrent.futures.ProcessPoolExecutor:
        """The pool, working as far as can be told (started again if it broke)."""
        if self._pool is not None:
            try:
                self._pool.submit(int)  # a broken pool raises at once
            except BrokenProcessPool:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
        if self._pool is None:
            self._pool = worker_pool(self._workers)
        return self._pool

    def __enter__(self) -> WorkerPools:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: object) -> None:
        if self._pool is not None:
            if kind is not None:  # an error or a Ctrl-C: the work still queued is not wanted
                stop_workers(self._pool)
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def stop_workers(pool: concurrent.futures.Executor) -> None:
    """Ask the tasks ``pool``'s workers are running to stop (a pool of :func:`worker_pool`).

    A pool shut down otherwise waits for every task its workers have taken (a whole
    batch of runs each): stopped, each gives up at its next run with an error no one
    reads. A pool of another kind is left as it is.
    """
    stop = _STOP_EVENTS.get(pool)
    if stop is not None:
        stop.set()


@contextmanager
def _own_pool(workers: int) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    """A study's own :func:`worker_pool`, its tasks stopped if left by an exception."""
    with worker_pool(workers) as pool:
        try:
            yield pool
        except BaseException:
            stop_workers(pool)  # the batches they have taken are not wanted now
            raise


Batches = dict[int, list[int]]
"""A study's batches still to compute, by their number."""


def submit_batches(
    pool: concurrent.futures.Executor, definition: StudyDefinition, pending: Batches
) -> dict[concurrent.futures.Future[list[list[Any]]], int]:
    """Each batch of ``pending`` handed to ``pool``: its future and the batch's number."""
    return {
        pool.submit(evaluate_single_threaded, definition, indices): key
        for key, indices in pending.items()
    }


def _collect(
    futures: dict[concurrent.futures.Future[list[list[Any]]], int],
    pending: Batches,
    finished: Callable[[list[list[Any]]], None],
    pool: concurrent.futures.Executor,
) -> bool:
    """Each batch's rows to ``finished`` as it comes; whether a worker was lost.

    A finished batch leaves ``pending``; a lost worker's stay in it. A pool goes on to
    other work: on the way out, this study's batches that no worker has taken yet are
    withdrawn.
    """
    lost = False
    try:
        for future in completed(futures, pool):
            if isinstance(future.exception(), BrokenProcessPool):
                lost = True  # its worker died; the others' results are still here
                continue
            finished(future.result())
            del pending[futures[future]]
    finally:
        for future in futures:
            future.cancel()
    return lost


def run_local(
    definition: StudyDefinition,
    pending: Batches,
    count: int,
    finished: Callable[[list[list[Any]]], None],
    executor: concurrent.futures.ProcessPoolExecutor | None = None,
    submitted: dict[concurrent.futures.Future[list[list[Any]]], int] | None = None,
) -> None:
    """The batches on worker processes; a pool that loses a worker is started again.

    The first pool is ``executor`` where given, with ``submitted``, the batches handed to
    it already; else (and after a loss) one of ``count`` workers of the study's own.
    Batches the lost pool finished are kept; the rest go to the new pool.
    """
    for attempt in range(MAX_LOSSES + 1):
        try:
            if attempt == 0 and executor is not None and submitted is not None:
                lost = _collect(submitted, pending, finished, executor)
            else:
                with _own_pool(count) as pool:
                    lost = _collect(
                        submit_batches(pool, definition, pending), pending, finished, pool
                    )
        except BrokenProcessPool:
            lost = True  # the pool broke while batches were being submitted or run
        if not lost:
            return
    raise StudyError(
        f"worker processes were lost {MAX_LOSSES + 1} times ({len(pending)} batches left); "
        "the finished runs are kept: run the same command again to resume"
    )
