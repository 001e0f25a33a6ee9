"""Runs every page's examples in the build and shows what they print.

- A ``python`` block runs in one namespace per page, in order; what it prints is shown
  under it.
- A ``console`` block's ``$ smismo ...`` lines run through smismo's own ``main``, in this
  process (as the tests run commands: no interpreter start per line), each followed on
  the page by what it printed. Lines the source gives after a command are what the page
  says the command prints: the build fails if it prints anything else. A command that
  fails fails the build, unless the page gives what it prints.
- ``python no-run`` and ``console no-run`` blocks are shown as written (a Dask cluster,
  a machine on the network).
- ``console figures=out/a.png,out/b.png`` shows the PNG figures the block's commands
  wrote, under it, embedded in the page (the build's folder is gone once it ends).

Everything runs in one temporary folder per build, with an ``out/`` folder in it, so the
commands' files land there and a page can read what an earlier line wrote.
"""

from __future__ import annotations

import base64
import contextlib
import io
import logging
import os
import re
import shlex
import shutil
import tempfile
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

_BLOCK = re.compile(r"^```(python|console)([^\n]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
_FOLDER: Path | None = None
_LOG = logging.getLogger("mkdocs.hooks.examples")


def on_config(config: Any) -> Any:
    """A fresh folder for this build's commands."""
    global _FOLDER
    _FOLDER = Path(tempfile.mkdtemp(prefix="smismo-docs-"))
    (_FOLDER / "out").mkdir()
    return config


def on_post_build(config: Any) -> None:
    """Remove the build's folder."""
    if _FOLDER is not None:
        shutil.rmtree(_FOLDER, ignore_errors=True)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """The page with each example's output after it."""
    namespace: dict[str, object] = {"__name__": "__docs__"}
    where = page.file.src_uri

    def run(match: re.Match[str]) -> str:
        language, options, body = match.group(1), match.group(2).split(), match.group(3)
        if "no-run" in options:
            return f"```{language}\n{body}```"
        if language == "python":
            return _python(body, namespace, where)
        figures = [o.split("=", 1)[1] for o in options if o.startswith("figures=")]
        return _console(body, where) + _figures(",".join(figures), where)

    return _BLOCK.sub(run, markdown)


@contextlib.contextmanager
def _in_folder() -> Iterator[None]:
    assert _FOLDER is not None
    previous = Path.cwd()
    os.chdir(_FOLDER)
    try:
        yield
    finally:
        os.chdir(previous)


def _figures(paths: str, where: str) -> str:
    """The PNG files ``paths`` (comma separated, in the build's folder) as page images."""
    assert _FOLDER is not None
    shown = ""
    for name in filter(None, paths.split(",")):
        path = _FOLDER / name
        if not path.is_file():
            raise PluginError(f"{where}: the figure {name} was not written")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        shown += f"\n\n![{path.stem}](data:image/png;base64,{data})"
    return shown


def _python(body: str, namespace: dict[str, object], where: str) -> str:
    printed = io.StringIO()
    with _in_folder(), contextlib.redirect_stdout(printed):
        try:
            exec(compile(body, where, "exec"), namespace)
        except Exception as error:
            trace = traceback.format_exc(limit=-3)
            raise PluginError(f"{where}: a python example failed: {error}\n{trace}") from None
    shown = f"```python\n{body}```"
    if printed.getvalue():
        shown += f"\n\n```text\n{printed.getvalue().rstrip()}\n```"
    return shown


def _console(body: str, where: str) -> str:
    from smismo.cli import main

    lines = body.rstrip("\n").split("\n")
    shown: list[str] = []
    k = 0
    while k < len(lines):
        line = lines[k]
        if not line.startswith("$ "):
            raise PluginError(f"{where}: a console block line is not a command: {line!r}")
        expected = []
        k += 1
        while k < len(lines) and not lines[k].startswith("$ "):
            expected.append(lines[k])
            k += 1
        command = line[2:].split("  #")[0].strip()
        words = shlex.split(command)
        if words[0] != "smismo":
            raise PluginError(f"{where}: only smismo commands run here: {command!r}")
        out, err = io.StringIO(), io.StringIO()
        start = time.perf_counter()
        with _in_folder(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(words[1:])
            except SystemExit as done:  # --help and --version end through argparse
                status = done.code if isinstance(done.code, int) else 1
        _LOG.debug("%s: %s took %.1f s", where, command, time.perf_counter() - start)
        printed = (out.getvalue() + (err.getvalue() if status else "")).rstrip()
        if expected and printed != "\n".join(expected).rstrip():
            raise PluginError(
                f"{where}: {command!r} printed\n{printed}\nwhere the page says\n"
                + "\n".join(expected)
            )
        if status and not expected:
            raise PluginError(f"{where}: {command!r} failed ({status}): {err.getvalue()}")
        shown += [line, *([printed] if printed else [])]
    return "```console\n" + "\n".join(shown) + "\n```"
