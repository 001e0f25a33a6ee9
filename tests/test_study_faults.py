"""Studies under faults: damaged files, lost workers, a killed study, two studies at once.

Where the study can complete, its ``results.csv`` is byte-identical to an undisturbed run.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import operator
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import pytest

from smismo.errors import ConfigError, ParameterError
from smismo.scenario import preset, save_scenario
from smismo.study import engines, pools
from smismo.study.engines import StudyError, run_study
from smismo.study.robustness import StudyDefinition, evaluate_runs
from smismo.study.store import DamagedRowsWarning, ResultStore
from smismo.study.uncertainty import default_uncertainty
from smismo.study.workers import RunsStoppedError, completed, stop_requested

SHORT = dataclasses.replace(preset("thesis-horizontal"), duration=2.5, metrics_step=2.0)


def _definition() -> StudyDefinition:
    return StudyDefinition(
        kind="montecarlo",
        controllers=("lqi", "fsf"),
        samples=4,
        seed=3,
        uncertainty=default_uncertainty(),
        scenario=SHORT,
    )


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("study") / "whole"
    run_study(_definition(), folder, engine="serial")
    return folder


Damage = Callable[[list[bytes]], list[bytes]]
DAMAGE: dict[str, tuple[Damage, int]] = {
    "garbage line": (lambda lines: [*lines[:3], b"\x13garbage %%% here", *lines[3:]], 0),
    "cut line then more rows": (
        lambda lines: [*lines[:3], lines[3][:25] + lines[4], *lines[5:]],
        2,
    ),
    "missing field": (lambda lines: [*lines[:2], lines[2].rsplit(b",", 1)[0], *lines[3:]], 1),
    "5,junk": (lambda lines: [*lines[:-1], b"5,junk"], 1),
    "999,junk": (lambda lines: [*lines, b"999,junk"], 0),
    "non-UTF-8 bytes": (
        lambda lines: [*lines[:2], lines[2][:10] + b"\xff\xfe" + lines[2][12:], *lines[3:]],
        1,
    ),
    "wrong controller": (
        lambda lines: [*lines[:1], lines[1].replace(b",lqi,", b",fsf,"), *lines[2:]],
        1,
    ),
    "repeated row": (lambda lines: [*lines, lines[2]], 0),
    "cut last line": (lambda lines: [*lines[:-1], lines[-1][:17]], 1),
}
"""How ``runs.csv`` is damaged (its lines, header first), and how many runs it destroys."""


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_rows_are_dropped_named_and_computed_again(
    undisturbed: Path, tmp_path: Path, damage: str
) -> None:
    folder = tmp_path / "study"
    shutil.copytree(undisturbed, folder)
    (folder / "results.csv").unlink()
    lines = (folder / "runs.csv").read_bytes().rstrip(b"\n").split(b"\n")
    spoil, destroyed = DAMAGE[damage]
    damaged = spoil(lines)
    (folder / "runs.csv").write_bytes(b"\n".join(damaged) + b"\n")
    with pytest.warns(DamagedRowsWarning, match=r"runs.csv: \d+ damaged rows? dropped \(lines? "):
        run = run_study(_definition(), folder, engine="serial")
    assert run.computed == destroyed
    assert (folder / "results.csv").read_bytes() == (undisturbed / "results.csv").read_bytes()


def test_a_damaged_definition_says_what_to_do(undisturbed: Path, tmp_path: Path) -> None:
    folder = tmp_path / "study"
    shutil.copytree(undisturbed, folder)
    manifest = folder / "study.json"
    manifest.write_bytes(manifest.read_bytes()[:100])
    with pytest.raises(ConfigError, match=r"study.json is damaged .* remove the folder"):
        run_study(_definition(), folder, engine="serial")


def test_a_second_study_on_the_same_folder_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "study"
    with ResultStore(folder, _definition()):
        with pytest.raises(ConfigError, match="a study is already running in this folder"):
            run_study(_definition(), folder, engine="serial")
        assert not (folder / "results.csv").exists()
    run_study(_definition(), folder, engine="serial")  # the lock went with the first
    assert (folder / "results.csv").exists()


class _LosingPool:
    """Stands in for a process pool whose workers keep dying: in the first pool the first
    batch finishes (in this process), every other batch in every pool is lost."""

    pools = 0

    def __init__(self, **_: object) -> None:
        type(self).pools += 1
        self.first = type(self).pools == 1

    def __enter__(self) -> _LosingPool:
        return self

    def __exit__(self, *_: object) -> None:
        return None

    def submit(self, function: Callable[..., object], *arguments: object) -> Future[object]:
        future: Future[object] = Future()
        if function is int:  # the pool's first, trivial task (worker_pool): not a batch
            future.set_result(0)
        elif self.first:
            self.first = False
            future.set_result(function(*arguments))
        else:
            future.set_exception(BrokenProcessPool("a worker died"))
        return future


def test_workers_lost_again_and_again_stop_the_study_resumable(
    undisturbed: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _LosingPool)
    folder = tmp_path / "study"
    with pytest.raises(StudyError, match=r"lost 4 times \(3 batches left\).*run the same"):
        run_study(_definition(), folder, engine="local", workers=2, batch=2)
    assert _LosingPool.pools == pools.MAX_LOSSES + 1
    assert not (folder / "results.csv").exists()
    monkeypatch.undo()
    assert run_study(_definition(), folder, engine="serial").computed == 8 - 2
    assert (folder / "results.csv").read_bytes() == (undisturbed / "results.csv").read_bytes()


class _BrokenPool(concurrent.futures.ProcessPoolExecutor):
    """A shared pool whose workers were lost before the study began."""

    def __init__(self) -> None:
        pass

    def submit(self, *_: object, **__: object) -> Future[object]:  # type: ignore[override]
        raise BrokenProcessPool("the pool's workers were lost")


@pytest.mark.slow
def test_studies_in_turn_on_one_pool_give_their_own_tables(
    undisturbed: Path, tmp_path: Path
) -> None:
    with engines.worker_pool(2) as pool:
        for name in ("first", "second"):
            run = run_study(_definition(), tmp_path / name, engine="local", batch=2, executor=pool)
            assert run.computed == 8
            assert run.results.read_bytes() == (undisturbed / "results.csv").read_bytes()
        assert pool.submit(sum, (1, 2)).result() == 3  # still the caller's, working
    lost = run_study(_definition(), tmp_path / "lost", engine="local", workers=2,
                     batch=2, executor=_BrokenPool())  # fmt: skip
    assert lost.results.read_bytes() == (undisturbed / "results.csv").read_bytes()


@pytest.mark.slow
def test_studies_queued_together_on_one_pool_give_their_own_tables(
    undisturbed: Path, tmp_path: Path
) -> None:
    expected = (undisturbed / "results.csv").read_bytes()
    with engines.worker_pool(2) as pool:
        queued = [
            engines.QueuedStudy(_definition(), tmp_path / name, pool, batch=2)
            for name in ("first", "second", "left")
        ]
        queued[2].close()  # given up: its batches withdrawn, its table released
        for study in reversed(queued[:2]):  # finished in either order
            run = study.finish()
            assert run.computed == 8 and run.results.read_bytes() == expected
        assert pool.submit(sum, (1, 2)).result() == 3
    # the one given up resumes from what its workers had finished, here
    again = engines.QueuedStudy(_definition(), tmp_path / "left", None, serial=True)
    assert again.finish().results.read_bytes() == expected
    # queued on a pool lost already: computed on pools of its own when finished
    lost = engines.QueuedStudy(_definition(), tmp_path / "lost", _BrokenPool(), workers=2)
    assert lost.finish().results.read_bytes() == expected
    with pytest.raises(ParameterError, match="batch"):
        engines.QueuedStudy(_definition(), tmp_path / "bad", None, batch=0)
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


@pytest.mark.slow
def test_a_pool_shared_by_studies_is_started_again_once_it_broke() -> None:
    with engines.WorkerPools(2) as pools:
        first = pools.current()
        assert pools.current() is first  # working: the same pool
        with pytest.raises(BrokenProcessPool):
            first.submit(os._exit, 1).result()  # a worker lost
        second = pools.current()
        assert second is not first
        assert second.submit(sum, (1, 2)).result() == 3


def _work_then_mark(marker: str) -> None:
    """A task of many runs, as a study's: it asks between runs whether to stop."""
    for _ in range(400):
        if stop_requested():
            raise RunsStoppedError("stopped")
        time.sleep(0.05)
    Path(marker).touch()


@pytest.mark.slow
def test_a_shared_pool_left_by_an_error_stops_its_workers_tasks(tmp_path: Path) -> None:
    markers = [tmp_path / f"done-{i}" for i in range(3)]
    futures: list[Future[None]] = []

    def interrupted() -> None:
        with engines.WorkerPools(2) as pools:
            pool = pools.current()
            assert pool.submit(sum, (1, 2)).result() == 3  # the workers are up
            futures.extend(pool.submit(_work_then_mark, str(m)) for m in markers)
            time.sleep(0.5)  # both workers within their tasks, the third waiting
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        interrupted()
    # not waited for: every task gave up (or, not handed to a worker yet, was withdrawn)
    assert not any(m.exists() for m in markers)
    assert all(f.cancelled() or isinstance(f.exception(), RunsStoppedError) for f in futures)
    assert _busy(os.getpid()) == []


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_wait_on_a_pool_broken_in_silence_ends(tmp_path: Path) -> None:
    """A worker lost while withdrawn tasks wait: Python 3.11's pool leaves the others
    waiting for ever; the wait sees the pool broken and ends all the same."""
    outcome: list[str] = []
    with engines.worker_pool(1) as pool:
        assert pool.submit(sum, (1, 2)).result() == 3
        first = pool.submit(_work_then_mark, str(tmp_path / "first"))
        later = [pool.submit(operator.add, i, 1) for i in range(8)]
        time.sleep(0.5)  # the first in its worker, the next ones in the pool's call queue
        assert all(future.cancel() for future in later[4:7])  # withdrawn while they wait
        (worker,) = _busy(os.getpid())
        os.kill(worker, signal.SIGKILL)

        waited: list[Future[Any]] = [first, *later[:4], later[7]]

        def wait() -> None:
            try:
                for future in completed(waited, pool):
                    assert isinstance(future.exception(), BrokenProcessPool)
                outcome.append("failed")  # the pool failed them (Python 3.12 on)
            except BrokenProcessPool:
                outcome.append("seen broken")

        waiting = threading.Thread(target=wait, daemon=True)
        waiting.start()
        waiting.join(60.0)
    assert outcome and outcome[0] in ("failed", "seen broken")


def test_runs_asked_to_stop_stop_between_runs() -> None:
    asked: list[int] = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 1  # the first controller's runs, then stop

    with pytest.raises(RunsStoppedError, match="stopped with 4 of 8 runs"):
        evaluate_runs(_definition(), range(8), stop=stop)
    assert len(evaluate_runs(_definition(), range(8), stop=lambda: False)) == 8


_POOL_MASKS = """
import json, os, signal
from smismo.study.engines import worker_pool
signal.signal(signal.SIGINT, signal.default_int_handler)
with worker_pool(2) as pool:
    assert pool.submit(sum, (1, 2)).result() == 3
    threads = {}
    for task in os.listdir("/proc/self/task"):
        status = open(f"/proc/self/task/{task}/status").read().splitlines()
        mask = int(next(l for l in status if l.startswith("SigBlk")).split()[1], 16)
        threads[task] = (mask >> (signal.SIGINT - 1)) & 1
    print(json.dumps({"main": threads.pop(str(os.getpid())), "others": list(threads.values())}))
"""


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="no /proc here")
def test_a_pool_s_threads_leave_ctrl_c_to_the_main_thread() -> None:
    """The threads a pool of workers starts in this process block SIGINT (OSQP's handler
    could otherwise take a Ctrl-C the main thread holds back during a solve)."""
    done = subprocess.run([sys.executable, "-c", _POOL_MASKS], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    masks = json.loads(done.stdout)
    assert masks["main"] == 0  # the main thread lets SIGINT in
    assert len(masks["others"]) >= 2 and all(masks["others"])  # the pool's threads do not


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _study(tmp_path: Path, folder: str, samples: int = 96) -> subprocess.Popen[bytes]:
    scenario = tmp_path / "long.toml"
    save_scenario(dataclasses.replace(SHORT, duration=20.0, metrics_step=8.0), scenario)
    return subprocess.Popen(
        [sys.executable, "-m", "smismo", "study", "montecarlo", "--controllers", "lqi",
         "--samples", str(samples), "--seed", "9", "--engine", "local", "--workers", "2",
         "--scenario", str(scenario), "--quiet", "--out", str(tmp_path / folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )  # fmt: skip


def _until(condition: object, seconds: float = 120.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline
        time.sleep(0.05)


@pytest.mark.slow
def test_workers_end_with_a_killed_study(tmp_path: Path) -> None:
    process = _study(tmp_path, "killed", samples=400)
    workers: list[int] = []

    def started() -> bool:
        workers[:] = [p for p in _children(process.pid) if _alive(p)]
        return len(workers) >= 2 and (tmp_path / "killed" / "runs.csv").exists()

    _until(started)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    _until(lambda: not any(_alive(pid) for pid in workers), seconds=10.0)


@pytest.mark.slow
def test_a_lost_worker_is_replaced_and_the_study_completes(tmp_path: Path) -> None:
    reference = _study(tmp_path, "reference")
    assert reference.wait(timeout=300) == 0
    process = _study(tmp_path, "disturbed")
    runs = tmp_path / "disturbed" / "runs.csv"
    _until(lambda: runs.exists() and len(_busy(process.pid)) >= 1)
    victim = _busy(process.pid)[0]
    os.kill(victim, signal.SIGKILL)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0, err.decode()[-500:]
    expected = (tmp_path / "reference" / "results.csv").read_bytes()
    assert (tmp_path / "disturbed" / "results.csv").read_bytes() == expected


def _busy(pid: int) -> list[int]:
    """The study's worker processes (not its resource tracker)."""
    workers = []
    for child in _children(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"resource_tracker" not in command and _alive(child):
            workers.append(child)
    return workers
