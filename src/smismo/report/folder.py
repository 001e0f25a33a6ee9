"""Replace a whole output folder atomically: the previous one stays until the new one is done.

The new folder is built as a hidden sibling ``.<name>.partial-<pid>``; when it is complete
the old folder is moved aside (``.<name>.old-<pid>``), the new one renamed into place and
the old one removed. An interrupted run (SIGINT, SIGKILL, power loss) leaves the previous
report where it was; the next run removes the leftovers and, should it find the report
moved aside but not replaced, puts it back first.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from smismo.report.output import OutputError

__all__ = ["atomic_folder"]


def _siblings(target: Path, kind: str) -> list[Path]:
    return sorted(target.parent.glob(f".{target.name}.{kind}-*"))


def _recover(target: Path) -> None:
    """Put back a report moved aside by an interrupted swap; drop stale partial folders."""
    old = _siblings(target, "old")
    if old and not target.exists():
        os.replace(old[-1], target)
        old = old[:-1]
    for leftover in [*old, *_siblings(target, "partial")]:
        shutil.rmtree(leftover, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh folder to fill; on success it replaces ``target`` in one move.

    Raises
    ------
    OutputError
        If the parent folder is missing or ``target`` is a file.
    """
    final = Path(target)
    if not final.parent.is_dir():
        raise OutputError(f"output folder {final}: its parent {final.parent} does not exist")
    if final.exists() and not final.is_dir():
        raise OutputError(f"output folder {final} is a file, not a folder")
    _recover(final)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    try:
        yield partial
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    aside = final.parent / f".{final.name}.old-{os.getpid()}"
    if final.exists():
        os.replace(final, aside)
    os.replace(partial, final)
    shutil.rmtree(aside, ignore_errors=True)
