"""Where a study's runs are computed: serially, on all local cores, or on a Dask cluster.

:func:`run_study` is the front door: the serial and local engines queue a
:class:`~smismo.study.queue.QueuedStudy` (:mod:`~smismo.study.pools`), the Dask engine runs
on a cluster (:mod:`~smismo.study.cluster`). Every engine hands batches of run numbers to
:func:`~smismo.study.robustness.evaluate_runs` and streams the rows into a
:class:`~smismo.study.store.ResultStore` as batches finish. A run's row depends only on the
study and its number, so every engine writes the same table. Dask is the distributed engine
(``--scheduler ADDRESS`` for an existing cluster; a ``LocalCluster`` otherwise); smismo has
no cluster code of its own.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
from collections.abc import Callable
from typing import Literal

import smismo._numerics  # noqa: F401  (first: see its docstring)

from smismo._atomic import check_folder
from smismo.errors import ParameterError
from smismo.study.cluster import dask_client, run_dask
from smismo.study.pools import MAX_WORKERS, StudyError, WorkerPools, stop_workers, worker_pool
from smismo.study.queue import (
    QueuedStudy,
    StoredProgress,
    StudyRun,
    batch_size,
    build_all,
    default_batch,
    split_batches,
    worker_count,
)
from smismo.study.robustness import StudyDefinition
from smismo.study.store import ResultStore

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
    count = worker_count(workers)
    batch = batch_size(definition, count, batch)
    check_folder(folder)
    build_all(definition)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(dask_client(scheduler, count))
        store = stack.enter_context(ResultStore(folder, definition))
        todo = [i for i in range(definition.size) if i not in store.done]
        finished = StoredProgress(
            store, definition.size - len(todo), definition.size, engine, progress
        )
        finished.start(len(todo))
        if todo:
            run_dask(client, definition, split_batches(todo, batch), finished)
        return StudyRun(results=store.finalise(), computed=len(todo), total=definition.size)
    raise AssertionError("unreachable")  # pragma: no cover
