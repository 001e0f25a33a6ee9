"""What a test run makes once for all its pytest-xdist workers, in its shared folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from filelock import FileLock

QUICK_REPORT = "quick-reproduce"
"""The name of the suite's one ``smismo reproduce --quick`` in the shared folder."""


def made_folder(shared_folder: Path, name: str) -> Path:
    """Where :func:`made_once` makes ``name``: ``shared_folder/name/out``."""
    return shared_folder / name / "out"


def made_once(shared_folder: Path, name: str, make: Callable[[Path], object]) -> Path:
    """``shared_folder/name/out``, made by ``make(out)`` by the first worker that asks.

    The others wait on the file lock and read the same folder; ``make`` writes it in one
    move (smismo's commands write their folders atomically), so it is whole or absent.
    """
    out = made_folder(shared_folder, name)
    with FileLock(shared_folder / f"{name}.lock"):
        if not out.exists():
            out.parent.mkdir(exist_ok=True)
            make(out)
    return out
