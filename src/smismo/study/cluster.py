"""The Dask engine: a study's batches on a Dask cluster.

The cluster is an existing scheduler's or a ``LocalCluster``; smismo has no cluster code
of its own.
"""

from __future__ import annotations

import concurrent.futures
import logging
import pickle
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import smismo._numerics  # noqa: F401  (first: see its docstring)

from smismo.errors import ConfigError, SmismoError
from smismo.study.pools import MAX_LOSSES, StudyError, evaluate_single_threaded
from smismo.study.robustness import StudyDefinition

__all__ = ["dask_client", "run_dask"]

_CONNECT_TIMEOUT = "10s"


def _evaluate_packed(packed: bytes, indices: Sequence[int]) -> list[list[Any]]:
    """:func:`evaluate_single_threaded` of a pickled definition (a Dask task)."""
    definition: StudyDefinition = pickle.loads(packed)  # our own, made by this study
    return evaluate_single_threaded(definition, indices)


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A client of the scheduler at ``scheduler``, or of a local cluster of ``workers``."""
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


def run_dask(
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
