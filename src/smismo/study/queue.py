"""A study's batches, checked and queued: :class:`QueuedStudy` and its table's progress."""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numba

from smismo._atomic import check_folder
from smismo.errors import ParameterError
from smismo.simulation.batch_kernel import LANES
from smismo.study.pools import MAX_WORKERS, run_local, submit_batches
from smismo.study.robustness import StudyDefinition, _controller, evaluate_runs
from smismo.study.store import ResultStore

__all__ = [
    "NOISE_BUDGET",
    "NOISE_BYTES",
    "QueuedStudy",
    "StoredProgress",
    "StudyRun",
    "batch_size",
    "build_all",
    "default_batch",
    "split_batches",
    "worker_count",
]


@dataclass(frozen=True, slots=True)
class StudyRun:
    """What :func:`~smismo.study.engines.run_study` did.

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


def split_batches(indices: Sequence[int], size: int) -> list[list[int]]:
    """``indices`` in batches of ``size`` (the last may be shorter)."""
    return [list(indices[i : i + size]) for i in range(0, len(indices), size)]


def worker_count(workers: int | None) -> int:
    """``workers``, all cores by default, checked."""
    count = workers or os.cpu_count() or 1
    if not 1 <= count <= MAX_WORKERS:
        raise ParameterError(f"workers = {count} is out of range: allowed 1 to {MAX_WORKERS}")
    return count


def batch_size(definition: StudyDefinition, count: int, batch: int | None) -> int:
    """``batch``, :func:`default_batch` for ``count`` workers by default, checked."""
    size = default_batch(definition, count) if batch is None else batch
    if size < 1:
        raise ParameterError(f"batch = {size} is out of range: allowed [1, inf)")
    return size


def build_all(definition: StudyDefinition) -> None:
    """Every controller of the study designed: one that cannot be built fails here."""
    for name in definition.controllers:
        _controller(definition, name)


class StoredProgress:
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
        """Show the runs to go."""
        if self._progress is not None:
            self._progress(self.done, self._total, f"{self._engine}: {todo} runs to go")

    def __call__(self, rows: list[list[Any]]) -> None:
        """Store ``rows`` and show the count."""
        self._store.append(rows)
        self.done += len(rows)
        if self._progress is not None:
            label = f"{self._engine}: {self.done} of {self._total} runs"
            self._progress(self.done, self._total, label)


class QueuedStudy:
    """A study whose runs wait on a caller's pool of workers while the caller goes on.

    The constructor checks the study as :func:`~smismo.study.engines.run_study` does (every
    controller designed, the folder and its table opened), then hands every batch not yet in
    the table to ``executor`` (:func:`~smismo.study.pools.worker_pool`) at once;
    :meth:`finish` collects their rows into the table as they come and finishes it. Several
    studies queued on one pool keep its workers busy while this process computes something
    else. With ``serial`` the runs are computed in :meth:`finish`, here, on one thread;
    without an executor, :meth:`finish` runs them on a pool of the study's own. The table is
    the same either way.

    Should the pool have lost a worker, the batches it did not finish run on pools of the
    study's own (``workers`` of them), as with :func:`~smismo.study.engines.run_study`.
    :meth:`close` (called by :meth:`finish`, and on leaving a ``with`` block) withdraws the
    batches no worker has taken and releases the table.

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
        self._count = worker_count(workers)
        size = batch_size(definition, 1 if serial else self._count, batch)
        check_folder(folder)
        build_all(definition)
        self._serial = serial
        self._executor = None if serial else executor
        self._submitted: dict[concurrent.futures.Future[list[list[Any]]], int] | None = None
        self._stack = contextlib.ExitStack()
        with self._stack:
            self._store = self._stack.enter_context(ResultStore(folder, definition))
            todo = [i for i in range(definition.size) if i not in self._store.done]
            self._todo = len(todo)
            self._pending = dict(enumerate(split_batches(todo, size)))
            if self._executor is not None and self._pending:
                try:
                    self._submitted = submit_batches(self._executor, definition, self._pending)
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
            finished = StoredProgress(self._store, total - self._todo, total, engine, progress)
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
                run_local(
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
