"""A study's table on disk, streamed as runs finish and resumable after an interruption.

The folder holds ``study.json`` (the definition and its fingerprint), ``runs.csv`` (rows
appended as batches finish, in completion order) and, when every run is done,
``results.csv`` (the same rows sorted by run number: the study's table). A run killed
midway leaves at most one partial line at the end of ``runs.csv``.

Reopening the folder reads ``runs.csv`` back row by row and keeps only rows that are this
study's: the right number of fields, a run number of the study with its controller and
sample, a known status, numbers where numbers belong, each run once. Damaged rows are
dropped, counted and named in one warning (:class:`DamagedRowsWarning`); their runs are
computed again, and ``results.csv`` only ever holds checked rows.

While a study runs, ``study.lock`` in its folder is locked: a second study on the same
folder is refused with a message instead of computing every run twice.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import json
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from smismo._atomic import prepare_folder, write_text_atomic
from smismo._csv import cell
from smismo.errors import ConfigError
from smismo.study.robustness import STATUSES, StudyDefinition

__all__ = ["DamagedRowsWarning", "ResultStore"]

_TEXT_COLUMNS = ("controller", "varied", "status")


class DamagedRowsWarning(UserWarning):
    """Rows of a study's ``runs.csv`` were damaged; they are dropped and computed again."""


class ResultStore:
    """The table of a study in ``folder``; use it as a context manager (it holds a lock).

    Parameters
    ----------
    folder : path-like
        Created if missing (its parent must exist).
    definition : StudyDefinition

    Raises
    ------
    ConfigError
        If the folder holds a different study, its ``study.json`` is damaged, or another
        study is running in it.
    """

    def __init__(self, folder: str | os.PathLike[str], definition: StudyDefinition) -> None:
        self.folder = prepare_folder(folder)
        self.definition = definition
        self.header = definition.columns()
        self.runs = self.folder / "runs.csv"
        self.results = self.folder / "results.csv"
        self._lock = self._acquire()
        try:
            self._check_manifest()
            self._done = self._recover()
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Release the folder's lock."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def _acquire(self) -> Any:
        stream = (self.folder / "study.lock").open("a+")
        try:
            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            stream.seek(0)
            holder = stream.read().strip() or "another process"
            stream.close()
            raise ConfigError(
                f"{self.folder}: a study is already running in this folder ({holder}); "
                "wait for it to finish or choose another --out folder"
            ) from None
        stream.seek(0)
        stream.truncate()
        stream.write(f"pid {os.getpid()}\n")
        stream.flush()
        return stream

    def _check_manifest(self) -> None:
        manifest = self.folder / "study.json"
        fingerprint = self.definition.fingerprint()
        if not manifest.exists():
            document = {"fingerprint": fingerprint, **self.definition.document()}
            write_text_atomic(manifest, json.dumps(document, indent=1))
            return
        try:
            stored = json.loads(manifest.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ConfigError(
                f"{manifest} is damaged (not a study definition): remove the folder "
                f"{self.folder} to start this study again, or choose another --out folder"
            ) from None
        if not isinstance(stored, dict) or stored.get("fingerprint") != fingerprint:
            raise ConfigError(
                f"{self.folder} holds a different study (other parameters, controllers, "
                "seed or sample count); choose another --out folder"
            )

    def _recover(self) -> set[int]:
        """Keep the checked rows of ``runs.csv``; return the runs they hold."""
        if not self.runs.exists():
            write_text_atomic(self.runs, ",".join(self.header) + "\n")
            return set()
        data = self.runs.read_bytes()
        lines = data.split(b"\n")
        if lines and lines[-1] == b"":
            lines.pop()
        first = _decoded(lines[0]) if lines else None
        if first is None or next(csv.reader([first]), None) != self.header:
            raise ConfigError(
                f"{self.runs}: its columns are not this study's; choose another --out folder"
            )
        kept: dict[int, str] = {}
        damaged: list[int] = []
        for number, data in enumerate(lines[1:], start=2):
            text = _decoded(data)
            index = None if text is None else self._checked(text)
            if index is None or index in kept:
                damaged.append(number)
            else:
                kept[index] = text  # type: ignore[assignment]
        if damaged or not data.endswith(b"\n"):  # a cut last line must not meet the next row
            body = "".join(line + "\n" for line in kept.values())
            write_text_atomic(self.runs, ",".join(self.header) + "\n" + body)
        if damaged:
            shown = ", ".join(map(str, damaged[:10])) + (", ..." if len(damaged) > 10 else "")
            warnings.warn(
                f"{self.runs}: {len(damaged)} damaged row{'s' if len(damaged) > 1 else ''} "
                f"dropped (line{'s' if len(damaged) > 1 else ''} {shown}); "
                "their runs are computed again",
                DamagedRowsWarning,
                stacklevel=3,
            )
        return set(kept)

    def _checked(self, text: str) -> int | None:
        """The run number of a row of this study, or None if the row is damaged."""
        fields = next(csv.reader([text]), [])
        if len(fields) != len(self.header):
            return None
        try:
            index = int(fields[0])
            sample = int(fields[2])
        except ValueError:
            return None
        if not 0 <= index < self.definition.size:
            return None
        controller, expected_sample, varied = self.definition.identity(index)
        if (fields[1], sample, fields[3]) != (controller, expected_sample, varied):
            return None
        names = [name.split(" [")[0] for name in self.header]
        for name, value in zip(names[4:], fields[4:], strict=True):
            if name in _TEXT_COLUMNS:
                if name == "status" and value not in STATUSES:
                    return None
                continue
            try:
                number = float(value)
            except ValueError:
                return None
            if math.isinf(number):
                return None
        return index

    @property
    def done(self) -> set[int]:
        """Numbers of the runs already in the table."""
        return set(self._done)

    def append(self, rows: Iterable[Sequence[Any]]) -> None:
        """Append finished rows (flushed at once, so a killed study keeps them)."""
        lines = []
        for row in rows:
            if int(row[0]) in self._done:
                continue  # computed again after a lost worker: the first copy stands
            lines.append(",".join(cell(value) for value in row) + "\n")
            self._done.add(int(row[0]))
        with self.runs.open("a", encoding="utf-8") as stream:
            stream.write("".join(lines))
            stream.flush()

    def finalise(self) -> Path:
        """Write ``results.csv``: every checked row, sorted by run number (atomically)."""
        lines = self.runs.read_text(encoding="utf-8").splitlines()
        body: dict[int, str] = {}
        for line in lines[1:]:
            index = self._checked(line) if line else None
            if index is not None:
                body.setdefault(index, line)
        missing = self.definition.size - len(body)
        if missing:
            raise ConfigError(
                f"{self.runs}: {missing} runs are missing; rerun to complete the study"
            )
        text = lines[0] + "\n" + "\n".join(body[i] for i in range(self.definition.size)) + "\n"
        return write_text_atomic(self.results, text)


def _decoded(data: bytes) -> str | None:
    with contextlib.suppress(UnicodeDecodeError):
        text = data.decode("utf-8")
        return None if "\x00" in text else text
    return None
