"""A study's table on disk, streamed as runs finish and resumable after an interruption.

The folder holds ``study.json`` (the definition and its fingerprint), ``runs.csv`` (rows
appended as batches finish, in completion order) and, when every run is done,
``results.csv`` (the same rows sorted by run number: the study's table). A run killed
midway leaves at most one partial line at the end of ``runs.csv``; reopening the folder
drops it and lists the runs already done, which are not computed again.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from smismo._atomic import prepare_folder, write_text_atomic
from smismo._csv import cell
from smismo.errors import ConfigError
from smismo.study.robustness import StudyDefinition

__all__ = ["ResultStore"]


class ResultStore:
    """The table of a study in ``folder``.

    Parameters
    ----------
    folder : path-like
        Created if missing (its parent must exist).
    definition : StudyDefinition

    Raises
    ------
    ConfigError
        If the folder holds a different study.
    """

    def __init__(self, folder: str | os.PathLike[str], definition: StudyDefinition) -> None:
        self.folder = prepare_folder(folder)
        self.definition = definition
        self.header = definition.columns()
        self.runs = self.folder / "runs.csv"
        self.results = self.folder / "results.csv"
        manifest = self.folder / "study.json"
        fingerprint = definition.fingerprint()
        if manifest.exists():
            stored = json.loads(manifest.read_text())
            if stored.get("fingerprint") != fingerprint:
                raise ConfigError(
                    f"{self.folder} holds a different study (other parameters, controllers, "
                    "seed or sample count); choose another --out folder"
                )
        else:
            document = {"fingerprint": fingerprint, **definition.document()}
            write_text_atomic(manifest, json.dumps(document, indent=1))
        self._done = self._recover()

    def _recover(self) -> set[int]:
        """Drop a partial last line of ``runs.csv``; return the runs it holds."""
        if not self.runs.exists():
            write_text_atomic(self.runs, ",".join(self.header) + "\n")
            return set()
        data = self.runs.read_bytes()
        complete = data[: data.rfind(b"\n") + 1]
        if len(complete) != len(data):
            with self.runs.open("r+b") as stream:
                stream.truncate(len(complete))
        reader = csv.reader(io.StringIO(complete.decode("utf-8")))
        header = next(reader, None)
        if header != self.header:
            raise ConfigError(
                f"{self.runs}: its columns are not this study's; choose another --out folder"
            )
        return {int(row[0]) for row in reader if row}

    @property
    def done(self) -> set[int]:
        """Numbers of the runs already in the table."""
        return set(self._done)

    def append(self, rows: Iterable[Sequence[Any]]) -> None:
        """Append finished rows (flushed at once, so a killed study keeps them)."""
        lines = []
        for row in rows:
            lines.append(",".join(cell(value) for value in row) + "\n")
            self._done.add(int(row[0]))
        with self.runs.open("a", encoding="utf-8") as stream:
            stream.write("".join(lines))
            stream.flush()

    def finalise(self) -> Path:
        """Write ``results.csv``: every row, sorted by run number (atomically)."""
        with self.runs.open(encoding="utf-8") as stream:
            lines = stream.read().splitlines()
        body = {int(line.split(",", 1)[0]): line for line in lines[1:] if line}
        missing = self.definition.size - len(body)
        if missing:
            raise ConfigError(
                f"{self.runs}: {missing} runs are missing; rerun to complete the study"
            )
        text = lines[0] + "\n" + "\n".join(body[i] for i in range(self.definition.size)) + "\n"
        return write_text_atomic(self.results, text)
