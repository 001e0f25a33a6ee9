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
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numba

from smismo._atomic import check_folder
from smismo.errors import ConfigError, ParameterError, SmismoError
from smismo.simulate.batch_kernel import LANES
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.store import ResultStore

__all__ = [
    "ENGINES",
    "MAX_WORKERS",
    "StudyError",
    "StudyRun",
    "WorkerPools",
    "default_batch",
    "run_study",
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
    """:func:`evaluate_runs` on one thread (for worker processes sharing the cores)."""
    numba.set_num_threads(1)
    return evaluate_runs(definition, indices)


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
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )


class WorkerPools:
    """One pool of workers (:func:`worker_pool`) for several studies in turn.

    :meth:`current` gives the pool, started on first use and started again should it
    have lost a worker (a broken pool refuses work), so that each study starts on a
    working pool. Use as a context manager: the pool is shut down at its end.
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

    def __exit__(self, *_: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def default_batch(definition: StudyDefinition, workers: int) -> int:
    """Runs per batch: up to :data:`~smismo.simulate.batch_kernel.LANES` of each controller.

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
    count = workers or os.cpu_count() or 1
    if not 1 <= count <= MAX_WORKERS:
        raise ParameterError(f"workers = {count} is out of range: allowed 1 to {MAX_WORKERS}")
    if batch is None:
        batch = default_batch(definition, 1 if engine == "serial" else count)
    if batch < 1:
        raise ParameterError(f"batch = {batch} is out of range: allowed [1, inf)")
    check_folder(folder)
    for name in definition.controllers:  # a controller that cannot be built fails here
        _controller(definition, name)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(_dask_client(scheduler, count)) if engine == "dask" else None
        store = stack.enter_context(ResultStore(folder, definition))
        todo = [i for i in range(definition.size) if i not in store.done]
        total, done = definition.size, definition.size - len(todo)
        batches = _batches(todo, batch)

        def finished(rows: list[list[Any]]) -> None:
            nonlocal done
            store.append(rows)
            done += len(rows)
            if progress is not None:
                progress(done, total, f"{engine}: {done} of {total} runs")

        if progress is not None:
            progress(done, total, f"{engine}: {len(todo)} runs to go")
        if engine == "serial":
            threads = numba.get_num_threads()
            numba.set_num_threads(1)
            try:
                for indices in batches:
                    finished(evaluate_runs(definition, indices))
            finally:
                numba.set_num_threads(threads)
        elif engine == "local" and batches:
            _run_local(definition, batches, count, finished, executor)
        elif engine == "dask" and batches:
            _run_dask(client, definition, batches, finished)
        return StudyRun(results=store.finalise(), computed=len(todo), total=total)
    raise AssertionError("unreachable")  # pragma: no cover


def _run_local(
    definition: StudyDefinition,
    batches: list[list[int]],
    count: int,
    finished: Callable[[list[list[Any]]], None],
    executor: concurrent.futures.ProcessPoolExecutor | None = None,
) -> None:
    """The batches on worker processes; a pool that loses a worker is started again.

    The first pool is ``executor`` where given. Batches the lost pool finished are kept;
    the rest go to the new pool.
    """
    pending = dict(enumerate(batches))
    for attempt in range(MAX_LOSSES + 1):
        lost = False
        shared = executor if attempt == 0 else None
        try:
            with contextlib.nullcontext(shared) if shared else worker_pool(count) as pool:
                futures = {
                    pool.submit(evaluate_single_threaded, definition, indices): key
                    for key, indices in pending.items()
                }
                try:
                    for future in concurrent.futures.as_completed(futures):
                        if isinstance(future.exception(), BrokenProcessPool):
                            lost = True  # its worker died; the others' results are still here
                            continue
                        finished(future.result())
                        del pending[futures[future]]
                finally:  # a shared pool goes on to other work: this study's batches that
                    for future in futures:  # no worker has taken yet are withdrawn
                        future.cancel()
        except BrokenProcessPool:
            lost = True  # the pool broke while batches were being submitted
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
