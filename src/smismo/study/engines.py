"""Where a study's runs are computed: serially, on all local cores, or on a Dask cluster.

Every engine hands batches of run numbers to :func:`~smismo.study.robustness.evaluate_runs`
and streams the rows into a :class:`~smismo.study.store.ResultStore` as batches finish. A
run's row depends only on the study and its number, so every engine writes the same
table. Dask is the distributed engine (``--scheduler ADDRESS`` for an existing cluster; a
``LocalCluster`` otherwise); smismo has no cluster code of its own.
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numba

from smismo.errors import ConfigError, ParameterError, SmismoError
from smismo.simulate.batch_kernel import LANES
from smismo.study.robustness import StudyDefinition, evaluate_runs
from smismo.study.store import ResultStore

__all__ = ["ENGINES", "StudyRun", "default_batch", "run_study"]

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


def evaluate_single_threaded(
    definition: StudyDefinition, indices: Sequence[int]
) -> list[list[Any]]:
    """:func:`evaluate_runs` on one thread (for worker processes sharing the cores)."""
    numba.set_num_threads(1)
    return evaluate_runs(definition, indices)


def default_batch(definition: StudyDefinition, workers: int) -> int:
    """Runs per batch: up to :data:`~smismo.simulate.batch_kernel.LANES` of each controller.

    A batch fills the batch kernel's groups (its runs are grouped by controller) while
    there are runs enough for every worker; small batches also lose little work to an
    interruption.
    """
    controllers = len(definition.controllers)
    per_worker = math.ceil(definition.size / (controllers * max(workers, 1)))
    return controllers * max(1, min(LANES, per_worker))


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
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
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

    Returns
    -------
    StudyRun
    """
    if engine not in ENGINES:
        raise ParameterError(f"engine {engine!r}: allowed {', '.join(ENGINES)}")
    if scheduler is not None and engine != "dask":
        raise ParameterError("--scheduler needs --engine dask")
    count = workers or os.cpu_count() or 1
    if count < 1:
        raise ParameterError(f"workers = {count} is out of range: allowed [1, inf)")
    if batch is None:
        batch = default_batch(definition, 1 if engine == "serial" else count)
    if batch < 1:
        raise ParameterError(f"batch = {batch} is out of range: allowed [1, inf)")
    store = ResultStore(folder, definition)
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
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=count, mp_context=context) as pool:
            futures = [
                pool.submit(evaluate_single_threaded, definition, indices) for indices in batches
            ]
            for future in concurrent.futures.as_completed(futures):
                finished(future.result())
    elif engine == "dask" and batches:
        from distributed import as_completed

        with _dask_client(scheduler, count) as client:
            remote = client.scatter(definition, broadcast=True)
            futures = [
                client.submit(evaluate_single_threaded, remote, indices, pure=False)
                for indices in batches
            ]
            for future in as_completed(futures):
                finished(future.result())
    return StudyRun(results=store.finalise(), computed=len(todo), total=total)
