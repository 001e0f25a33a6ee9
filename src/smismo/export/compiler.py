"""The system's C compiler, for an FMU's binary and the in-the-loop controller.

The compiler is ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on the
``PATH``. Generated code is compiled as C99 with ``-O2 -ffp-contract=off`` (no fused
multiply-adds, so that it computes the simulator's numbers) into a shared library.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from smismo.errors import ToolError

__all__ = ["FLAGS", "cached_library", "compile_library", "find_compiler"]

FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")
"""Flags of every build."""
LIBRARIES = ("-lm",)
"""Linked into every build: the C library's mathematics, for a predictive controller's sqrt."""
CANDIDATES = ("cc", "gcc", "clang")
"""Compilers looked for on the PATH when ``$CC`` is not set."""


def find_compiler() -> list[str]:
    """The C compiler's command (a list: ``$CC`` may carry flags).

    Raises
    ------
    ToolError
        If there is none.
    """
    chosen = os.environ.get("CC", "").strip()
    if chosen:
        command = shlex.split(chosen)
        if shutil.which(command[0]) is None:
            raise ToolError(f"the C compiler CC={chosen!r} was not found")
        return command
    for name in CANDIDATES:
        found = shutil.which(name)
        if found is not None:
            return [found]
    raise ToolError(
        "no C compiler found (looked for $CC, cc, gcc, clang): an FMU's binary and the "
        "in-the-loop controller are compiled with it; install one (Debian: apt install gcc) "
        "or export --format c and build it yourself"
    )


def compile_library(
    sources: Mapping[str, str],
    output: str | os.PathLike[str],
    *,
    include: Sequence[str | os.PathLike[str]] = (),
) -> Path:
    """Compile ``sources`` (file name to text; ``.c`` files are compiled) into ``output``.

    The build runs in a temporary folder and the library is renamed into place, so that
    ``output`` is either the complete library or untouched.

    Raises
    ------
    ToolError
        If there is no compiler or it fails (its first lines of errors in the message).
    """
    compiler = find_compiler()
    target = Path(output)
    with tempfile.TemporaryDirectory(prefix="smismo-build-") as folder:
        build = Path(folder)
        for name, text in sources.items():
            (build / name).write_text(text, encoding="utf-8")
        units = [name for name in sources if name.endswith(".c")]
        command = [
            *compiler, *FLAGS, *(f"-I{Path(path).resolve()}" for path in include),
            *units, "-o", "library.so", *LIBRARIES,
        ]  # fmt: skip
        try:
            done = subprocess.run(
                command, cwd=build, capture_output=True, text=True, check=False, timeout=300
            )
        except (OSError, subprocess.TimeoutExpired) as error:
            raise ToolError(f"the C compiler {compiler[0]} could not run: {error}") from None
        if done.returncode != 0:
            first = " ".join(done.stderr.strip().splitlines()[:3])
            said = first or f"it exited with status {done.returncode} and said nothing"
            raise ToolError(f"the C compiler {compiler[0]} failed: {said}")
        staged = target.with_name(f".{target.name}.{os.getpid()}.tmp")
        shutil.copyfile(build / "library.so", staged)
        os.replace(staged, target)
    return target


def cached_library(sources: Mapping[str, str]) -> Path:
    """The shared library of ``sources``, compiled once per content into a cache folder.

    The folder is ``smismo-compiled-<user>`` in the system's temporary folder; libraries
    are named by the SHA-256 of their sources and the compiler command.
    """
    key = hashlib.sha256()
    for name in sorted(sources):
        key.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    key.update(" ".join((*find_compiler(), *FLAGS, *LIBRARIES)).encode())
    cache = Path(tempfile.gettempdir()) / f"smismo-compiled-{os.getuid()}"
    cache.mkdir(mode=0o700, exist_ok=True)
    status = cache.lstat()
    if not stat.S_ISDIR(status.st_mode) or status.st_uid != os.getuid() or status.st_mode & 0o077:
        raise ToolError(
            f"the folder of compiled controllers {cache} is not this user's private folder "
            "(a library loaded from it would run as this user): remove it"
        )
    library = cache / f"{key.hexdigest()[:32]}.so"
    if not library.exists():
        compile_library(sources, library)
    return library
