"""Where a study's runs are computed: serially, on all local cores, or on a Dask cluster.

Every engine hands batches of run numbers to :func:`~smismo.study.robustness.evaluate_runs`
and streams the rows into a :class:`~smismo.study.store.ResultStore` as batches finish. A
run's row depends only on the study and its number, so every engine writes the same
table. Dask is the distributed engine (``--scheduler ADDRESS`` for an existing cluster; a
``LocalCluster`` otherwise); smismo has no cluster code of its own.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import math
import multiprocessing
import os
import pickle
import signal
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba

from smismo._atomic import check_folder
from smismo._signals import threads_without_interrupts
from smismo.errors import ConfigError, ParameterError, SmismoError
from smismo.simulation.batch_kernel import LANES
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.store import ResultStore
from smismo.study.workers import completed, keep_stop_event, stop_requested

__all__ = [
    "ENGINES",
    "MAX_WORKERS",
    "QueuedStudy",
    "StudyError",
    "StudyRun",
    "WorkerPools",
    "default_batch",
    "run_study",
    "stop_workers",
    "worker_pool",
]

Engine = Literal["serial", "local", "dask"]
ENGINES = ("serial", "local", "dask")
_CONNECT_TIMEOUT = "10s"


@dataclass(frozen=True, slots=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    results : pathlib.Path
        The finished table (``results.csv``).
    computed : int
        Runs computed now (the rest were in the table already).
    total : int
        Runs of the study.
    """

    results: Path
    computed: int
    total: int


NOISE_BUDGET = 512_000_000
"""What a batch's noise may take in a worker [bytes]: long scenarios get smaller batches."""
NOISE_BYTES = 24
"""A sample's noise [bytes]: three float64."""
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


def _evaluate_packed(packed: bytes, indices: Sequence[int]) -> list[list[Any]]:
    """:func:`evaluate_single_threaded` of a pickled definition (a Dask task)."""
    definition: StudyDefinition = pickle.loads(packed)  # our own, made by this study
    return evaluate_single_threaded(definition, indices)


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


def default_batch(definition: StudyDefinition, workers: int) -> int:
    """Runs per batch: up to :data:`~smismo.simulation.batch_kernel.LANES` of each controller.

    A batch fills the batch kernel's groups (its runs are grouped by controller) while
    there are runs enough for every worker; small batches also lose little work to an
    interruption.
    """
    controllers = len(definition.controllers)
    per_worker = math.ceil(definition.size / (controllers * max(workers, 1)))
    fitting = max(1, NOISE_BUDGET // (NOISE_BYTES * definition.scenario.samples * controllers))
    return controllers * max(1, min(LANES, per_worker, fitting))


def _batches(indices: Sequence[int], size: int) -> list[list[int]]:
    return [list(indices[i : i + size]) for i in range(0, len(indices), size)]


@contextmanager
def _dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - dask is in the [dask] extra
        raise SmismoError("the dask engine needs dask: pip install 'smismo[dask]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=_CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as error:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
        try:
            yield client
        finally:
            client.close()
        return
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_study(
    definition: StudyDefinition,
    folder: str | os.PathLike[str],
    *,
    engine: Engine = "local",
    scheduler: str | None = None,
    workers: int | None = None,
    batch: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    executor: concurrent.futures.ProcessPoolExecutor | None = None,
) -> StudyRun:
    """Compute every run of ``definition`` not yet in ``folder``'s table, then finish it.

    Parameters
    ----------
    definition : StudyDefinition
    folder : path-like
        The study's folder (see :class:`~smismo.study.store.ResultStore`).
    engine : {"serial", "local", "dask"}
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); dask engine only.
    workers : int, optional
        Worker processes of the local engine or of a local Dask cluster; all cores by
        default.
    batch : int, optional
        Runs per batch; :func:`default_batch` by default.
    progress : callable, optional
        Called as ``progress(done, total, label)`` as batches finish.
    executor : concurrent.futures.ProcessPoolExecutor, optional
        The local engine's worker processes (:func:`worker_pool`), for several studies
        in turn: started once, their workers load the kernels once. Should it lose a
        worker, the rest of the study runs on pools of its own. By default each study
        starts its own (``workers`` of them).

    Returns
    -------
    StudyRun
    """
    if engine not in ENGINES:
        raise ParameterError(f"engine {engine!r}: allowed {', '.join(ENGINES)}")
    if scheduler is not None and engine != "dask":
        raise ParameterError("--scheduler needs --engine dask")
    if engine != "dask":
        shared = executor if engine == "local" else None
        queued = QueuedStudy(
            definition, folder, shared, workers=workers, batch=batch, serial=engine == "serial"
        )
        return queued.finish(progress)
    count = _worker_count(workers)
    batch = _batch_size(definition, count, batch)
    check_folder(folder)
    _build_all(definition)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(_dask_client(scheduler, count))
        store = stack.enter_context(ResultStore(folder, definition))
        todo = [i for i in range(definition.size) if i not in store.done]
        finished = _Progress(store, definition.size - len(todo), definition.size, engine, progress)
        finished.start(len(todo))
        if todo:
            _run_dask(client, definition, _batches(todo, batch), finished)
        return StudyRun(results=store.finalise(), computed=len(todo), total=definition.size)
    raise AssertionError("unreachable")  # pragma: no cover


def _worker_count(workers: int | None) -> int:
    """``workers``, all cores by default, checked."""
    count = workers or os.cpu_count() or 1
    if not 1 <= count <= MAX_WORKERS:
        raise ParameterError(f"workers = {count} is out of range: allowed 1 to {MAX_WORKERS}")
    return count


def _batch_size(definition: StudyDefinition, count: int, batch: int | None) -> int:
    """``batch``, :func:`default_batch` for ``count`` workers by default, checked."""
    size = default_batch(definition, count) if batch is None else batch
    if size < 1:
        raise ParameterError(f"batch = {size} is out of range: allowed [1, inf)")
    return size


def _build_all(definition: StudyDefinition) -> None:
    """Every controller of the study designed: one that cannot be built fails here."""
    for name in definition.controllers:
        _controller(definition, name)


class _Progress:
    """A study's finished rows into its store, counted and shown as they come."""

    def __init__(
        self,
        store: ResultStore,
        done: int,
        total: int,
        engine: str,
        progress: Callable[[int, int, str], None] | None,
    ) -> None:
        self._store, self.done, self._total = store, done, total
        self._engine, self._progress = engine, progress

    def start(self, todo: int) -> None:
        if self._progress is not None:
            self._progress(self.done, self._total, f"{self._engine}: {todo} runs to go")

    def __call__(self, rows: list[list[Any]]) -> None:
        self._store.append(rows)
        self.done += len(rows)
        if self._progress is not None:
            label = f"{self._engine}: {self.done} of {self._total} runs"
            self._progress(self.done, self._total, label)


class QueuedStudy:
    """A study whose runs wait on a caller's pool of workers while the caller goes on.

    The constructor checks the study as :func:`run_study` does (every controller
    designed, the folder and its table opened), then hands every batch not yet in the
    table to ``executor`` (:func:`worker_pool`) at once; :meth:`finish` collects their
    rows into the table as they come and finishes it. Several studies queued on one pool
    keep its workers busy while this process computes something else. With ``serial``
    the runs are computed in :meth:`finish`, here, on one thread; without an executor,
    :meth:`finish` runs them on a pool of the study's own. The table is the same
    either way.

    Should the pool have lost a worker, the batches it did not finish run on pools of
    the study's own (``workers`` of them), as with :func:`run_study`. :meth:`close`
    (called by :meth:`finish`, and on leaving a ``with`` block) withdraws the batches
    no worker has taken and releases the table.

    Parameters
    ----------
    definition : StudyDefinition
    folder : path-like
        The study's folder (see :class:`~smismo.study.store.ResultStore`).
    executor : concurrent.futures.ProcessPoolExecutor or None
    workers : int, optional
        Worker processes of the study's own pools, should it need them; all cores by
        default.
    batch : int, optional
        Runs per batch; :func:`default_batch` by default.
    serial : bool
        The local engine's runs (with an ``executor`` or pools of its own) or the serial
        engine's (here, in :meth:`finish`).
    """

    def __init__(
        self,
        definition: StudyDefinition,
        folder: str | os.PathLike[str],
        executor: concurrent.futures.ProcessPoolExecutor | None,
        *,
        workers: int | None = None,
        batch: int | None = None,
        serial: bool = False,
    ) -> None:
        self._definition = definition
        self._count = _worker_count(workers)
        size = _batch_size(definition, 1 if serial else self._count, batch)
        check_folder(folder)
        _build_all(definition)
        self._serial = serial
        self._executor = None if serial else executor
        self._submitted: dict[concurrent.futures.Future[list[list[Any]]], int] | None = None
        self._stack = contextlib.ExitStack()
        with self._stack:
            self._store = self._stack.enter_context(ResultStore(folder, definition))
            todo = [i for i in range(definition.size) if i not in self._store.done]
            self._todo = len(todo)
            self._pending = dict(enumerate(_batches(todo, size)))
            if self._executor is not None and self._pending:
                try:
                    self._submitted = _submit(self._executor, definition, self._pending)
                except BrokenProcessPool:
                    self._executor = None  # the pool is lost already: pools of our own
            self._stack = self._stack.pop_all()  # kept open for finish

    def finish(self, progress: Callable[[int, int, str], None] | None = None) -> StudyRun:
        """Wait for the study's runs (computing them here where serial), then finish it.

        ``progress`` is called as ``progress(done, total, label)`` as batches finish.
        """
        definition = self._definition
        try:
            engine = "serial" if self._serial else "local"
            total = definition.size
            finished = _Progress(self._store, total - self._todo, total, engine, progress)
            finished.start(self._todo)
            if self._serial:
                threads = numba.get_num_threads()
                numba.set_num_threads(1)
                try:
                    for indices in self._pending.values():
                        finished(evaluate_runs(definition, indices))
                finally:
                    numba.set_num_threads(threads)
            elif self._pending:
                _run_local(
                    definition, self._pending, self._count, finished, self._executor,
                    self._submitted,
                )  # fmt: skip
            return StudyRun(results=self._store.finalise(), computed=self._todo, total=total)
        finally:
            self.close()

    def close(self) -> None:
        """Withdraw the batches no worker has taken yet and release the table."""
        for future in self._submitted or ():
            future.cancel()
        self._stack.close()

    def __enter__(self) -> QueuedStudy:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


_Batches = dict[int, list[int]]
"""A study's batches still to compute, by their number."""


def _submit(
    pool: concurrent.futures.Executor, definition: StudyDefinition, pending: _Batches
) -> dict[concurrent.futures.Future[list[list[Any]]], int]:
    """Each batch of ``pending`` handed to ``pool``: its future and the batch's number."""
    return {
        pool.submit(evaluate_single_threaded, definition, indices): key
        for key, indices in pending.items()
    }


def _collect(
    futures: dict[concurrent.futures.Future[list[list[Any]]], int],
    pending: _Batches,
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


def _run_local(
    definition: StudyDefinition,
    pending: _Batches,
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
                    lost = _collect(_submit(pool, definition, pending), pending, finished, pool)
        except BrokenProcessPool:
            lost = True  # the pool broke while batches were being submitted or run
        if not lost:
            return
    raise StudyError(
        f"worker processes were lost {MAX_LOSSES + 1} times ({len(pending)} batches left); "
        "the finished runs are kept: run the same command again to resume"
    )


def _run_dask(
    client: Any,
    definition: StudyDefinition,
    batches: list[list[int]],
    finished: Callable[[list[list[Any]]], None],
) -> None:
    """The batches on a Dask cluster, each retried on other workers if its worker is lost."""
    from distributed import as_completed

    # The definition goes with every task as bytes (a few kB), not scattered once:
    # scattered data dies with the workers that hold it, and with it every task needing it.
    packed = pickle.dumps(definition)
    futures = [
        client.submit(_evaluate_packed, packed, indices, pure=False, retries=MAX_LOSSES)
        for indices in batches
    ]
    try:
        for future in as_completed(futures):
            finished(future.result())
    except (concurrent.futures.CancelledError, OSError) as error:
        raise StudyError(
            f"the Dask cluster lost this study's work ({type(error).__name__}); the finished "
            "runs are kept: run the same command again to resume"
        ) from None
    except Exception as error:
        if type(error).__name__ not in ("KilledWorker", "FutureCancelledError"):
            raise
        raise StudyError(
            f"the Dask workers running this study were lost ({type(error).__name__}); the "
            "finished runs are kept: run the same command again to resume"
        ) from None
