"""Atomic output: a file or a folder is either the previous one or the complete new one.

Files are written to a temporary file in their folder and renamed into place
(:func:`write_bytes_atomic`); a whole folder is built as a hidden sibling and swapped in
when complete (:func:`atomic_folder`). :func:`prepare_folder` checks and creates an output
folder before anything is written into it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from smismo.errors import OutputError

__all__ = [
    "atomic_folder",
    "check_folder",
    "prepare_folder",
    "write_bytes_atomic",
    "write_files_atomic",
    "write_text_atomic",
]


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()
"""The process umask, read once at import: new files get 0o666 & ~umask like open() gives."""


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Parameters
    ----------
    path : path-like
        Destination; its folder must exist.
    data : bytes
        The complete content.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    target = Path(path)
    if not str(path):
        raise OutputError("no file name given (an empty path)")
    if target.is_dir():
        raise OutputError(f"cannot write {target}: it is a folder, not a file")
    if not target.parent.is_dir():
        raise OutputError(f"cannot write {target}: its folder {target.parent} does not exist")
    try:
        handle, temporary = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=".tmp", dir=target.parent
        )
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror}") from None
    try:
        os.chmod(temporary, 0o666 & ~_UMASK)  # mkstemp makes 0600; use the usual mode
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        if isinstance(error, OSError) and not isinstance(error, OutputError):
            raise OutputError(f"cannot write {target}: {error.strerror}") from None
        raise
    return target


def write_files_atomic(folder: str | os.PathLike[str], files: dict[str, bytes]) -> list[Path]:
    """Write several files into ``folder``: all of them staged first, then each renamed.

    Every target is checked and every content written to a temporary file before the
    first rename, so that a file that cannot be written leaves all the others as they were.
    """
    base = Path(folder)
    targets = [base / name for name in files]
    for target in targets:
        if target.is_dir():
            raise OutputError(f"cannot write {target}: it is a folder, not a file")
    staged: list[tuple[str, Path]] = []
    try:
        for target, data in zip(targets, files.values(), strict=True):
            handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=base)
            staged.append((temporary, target))
            os.chmod(temporary, 0o666 & ~_UMASK)
            with os.fdopen(handle, "wb") as stream:
                stream.write(data)
                stream.flush()
                os.fsync(stream.fileno())
        for temporary, target in staged:
            os.replace(temporary, target)
    except BaseException as error:
        for temporary, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        if isinstance(error, OSError) and not isinstance(error, OutputError):
            raise OutputError(f"cannot write into {base}: {error.strerror}") from None
        raise
    return targets


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


# --- folders ---------------------------------------------------------------------------
#
# A folder is replaced in one move: the new one is built as a hidden sibling
# ``.<name>.partial-<pid>``; when it is complete the old folder is moved aside
# (``.<name>.old-<pid>``), the new one renamed into place and the old one removed. An
# interrupted run (SIGINT, SIGKILL, power loss) leaves the previous folder where it was;
# the next run removes the leftovers and, should it find the folder moved aside but not
# replaced, puts it back first.


def check_folder(path: str | os.PathLike[str]) -> Path:
    """Check that ``path`` can be made an output folder, without making it.

    Raises
    ------
    OutputError
        If the path is empty, a file, or its parent folder is missing.
    """
    if not str(path):
        raise OutputError("output folder: none given (an empty path)")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"output folder {folder} is a file, not a folder")
    if not folder.parent.is_dir():
        raise OutputError(f"output folder {folder}: its parent {folder.parent} does not exist")
    return folder


def prepare_folder(path: str | os.PathLike[str]) -> Path:
    """Create the output folder if needed; its parent must exist.

    Raises
    ------
    OutputError
        If the parent folder is missing, or the path is a file or not writable.
    """
    folder = check_folder(path)
    try:
        folder.mkdir(exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create output folder {folder}: {error.strerror}") from None
    if not os.access(folder, os.W_OK):
        raise OutputError(f"output folder {folder} is not writable")
    return folder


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
    if not str(target):
        raise OutputError("output folder: none given (an empty path)")
    final = Path(target)
    if not final.parent.is_dir():
        raise OutputError(f"output folder {final}: its parent {final.parent} does not exist")
    if final.exists() and not final.is_dir():
        raise OutputError(f"output folder {final} is a file, not a folder")
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    try:
        _recover(final)
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir()
    except OSError as error:
        raise OutputError(f"cannot write the folder {final}: {error.strerror}") from None
    try:
        yield partial
    except BaseException as error:
        shutil.rmtree(partial, ignore_errors=True)
        if isinstance(error, OSError):  # name the folder asked for, not the one built
            message = str(error).replace(str(partial), str(final))
            raise OutputError(" ".join(message.split())) from None
        raise
    aside = final.parent / f".{final.name}.old-{os.getpid()}"
    try:
        if final.exists():
            os.replace(final, aside)
        os.replace(partial, final)
    except OSError as error:
        raise OutputError(f"cannot replace the folder {final}: {error.strerror}") from None
    shutil.rmtree(aside, ignore_errors=True)
