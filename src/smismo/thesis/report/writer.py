"""Writing the thesis report into a folder: documents, figures, data and provenance.

``report.html`` (self-contained), ``report.md``, ``figures/`` (PNG, SVG), ``data/`` (a CSV
per table and time series, all of them in one ``.mat`` file), ``manifest.json`` (what
produced it), ``config.toml`` and ``scenario_*.toml``. Figures are drawn on all cores
where processes can be forked: each child inherits the figure builders (never pickled),
takes the next figure in turn and reports each one it wrote on its pipe.
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import platform
import sys
from collections.abc import Callable, Generator, Sequence
from datetime import UTC, datetime
from importlib.metadata import version
from multiprocessing.connection import wait
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np
from scipy.io import savemat

from smismo._atomic import write_bytes_atomic, write_text_atomic
from smismo._csv import series_text
from smismo.config import Configuration, dumps_config
from smismo.errors import OutputError
from smismo.report.document import Report, to_html, to_markdown
from smismo.report.output import save_figure, write_csv
from smismo.scenario import dumps_scenario
from smismo.thesis.study import ThesisStudy

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    from matplotlib.figure import Figure as MatplotlibFigure

__all__ = ["manifest", "render_figures", "write_data", "write_report_files"]

Progress = Callable[[int, int, str], None]
Builders = dict[str, "Callable[[], MatplotlibFigure]"]


def manifest(study: ThesisStudy, command: str) -> dict[str, Any]:
    """What produced the report: versions, platform, scenarios and seeds, timings."""
    packages = {
        name: version(name)
        for name in ("smismo", "numpy", "scipy", "control", "numba", "matplotlib")
    }
    return {
        "produced": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
        "quick": study.quick,
        "thesis_system": study.is_thesis_system,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": packages,
        "scenarios": {
            name: {"file": f"scenario_{name}.toml", "seed": s.seed, "noise_level": s.noise_level}
            for name, s in study.scenarios.items()
        },
        "timings_s": study.timings,
    }


def write_data(report: Report, folder: Path, stem: str = "smismo_thesis") -> None:
    """Every table and time series of ``report`` as CSV, and all of them in ``stem.mat``."""
    mat: dict[str, Any] = {}
    for table in report.tables:
        cells = (
            [list(column) for column in zip(*table.rows, strict=True)]
            if table.rows
            else [[] for _ in table.header]
        )
        write_csv(folder / f"{table.name}.csv", list(table.header), cells)
        mat[table.name] = {
            "header": np.array(table.header, dtype=object),
            "rows": np.array(table.rows, dtype=object),
        }
    for name, (header, columns) in report.series.items():
        write_text_atomic(folder / f"{name}.csv", series_text(header, columns))
        mat[name] = {"header": np.array(header, dtype=object), "values": np.column_stack(columns)}
    buffer = io.BytesIO()
    savemat(buffer, mat, do_compression=True, long_field_names=True)
    write_bytes_atomic(folder / f"{stem}.mat", buffer.getvalue())


def _render_share(
    builders: Builders, stems: Sequence[str], turn: Any, folder: str, done: Any, parent: int
) -> None:
    """A child's share of the figures: take the next one, draw and save it, say so on ``done``.

    ``turn`` is the index of the next figure, shared by all children (each takes one at a
    time, so a child that drew quick figures draws more). It stops as soon as its parent
    ``parent`` is gone (killed), and leaves quietly if the folder went with it.
    """
    while os.getppid() == parent:
        with turn.get_lock():
            index = turn.value
            turn.value += 1
        if index >= len(stems):
            return
        stem = stems[index]
        try:
            save_figure(builders[stem](), folder, stem)
            done.send(stem)
        except OSError:  # the folder or the parent's end of the pipe went with the parent
            if os.getppid() != parent:
                return
            raise


def _drawn_by_children(
    builders: Builders, stems: list[str], folder: Path, workers: int
) -> Generator[str, None, None]:
    """Draw ``stems`` in ``workers`` forked children; yield each stem as it is saved.

    The parent sleeps in :func:`multiprocessing.connection.wait` on the children's pipes
    (a child's pipe reports end-of-file when it exits), never polling.

    Raises
    ------
    OutputError
        If a child failed, or the children ended without drawing every figure; the
        others are stopped.
    """
    context = multiprocessing.get_context("fork")
    turn = context.Value("i", 0)
    children: dict[Any, Any] = {}
    drawn = 0
    try:
        for _ in range(workers):
            reader, writer = context.Pipe(duplex=False)
            children[reader] = context.Process(
                target=_render_share,
                args=(builders, stems, turn, str(folder), writer, os.getpid()),
            )
            try:
                children[reader].start()
            finally:
                writer.close()
        while children:
            for ready in wait(list(children)):
                pipe = cast("Connection[Any, str]", ready)
                try:
                    stem = pipe.recv()
                except EOFError:
                    child = children.pop(pipe)
                    pipe.close()
                    child.join()
                    if child.exitcode != 0:
                        raise OutputError(f"drawing the figures into {folder} failed") from None
                    continue
                drawn += 1
                yield stem
        if drawn != len(stems):
            raise OutputError(f"{len(stems) - drawn} figures were not drawn into {folder}")
    finally:
        for pipe, child in children.items():
            if child.pid is not None:
                child.kill()
                child.join()
            pipe.close()


def render_figures(
    builders: Builders, folder: Path, progress: Progress | None = None, total: int = 0
) -> dict[str, bytes]:
    """Draw and save every figure, on all cores where processes can be forked.

    Returns
    -------
    dict of str to bytes
        The PNG of each figure, for embedding.

    Raises
    ------
    OutputError
        If a child process drawing figures failed.
    """
    stems = list(builders)
    workers = min(len(stems), os.cpu_count() or 1)
    total = total or len(stems)
    if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
        with contextlib.closing(_drawn_by_children(builders, stems, folder, workers)) as drawn:
            for count, stem in enumerate(drawn):
                if progress is not None:
                    progress(count + 1, total, f"figure {stem}")
    else:
        for count, stem in enumerate(stems):
            if progress is not None:
                progress(count, total, f"figure {stem}")
            save_figure(builders[stem](), folder, stem)
    return {stem: (folder / f"{stem}.png").read_bytes() for stem in stems}


def write_report_files(
    report: Report,
    study: ThesisStudy,
    folder: Path,
    *,
    title: str,
    command: str,
    progress: Progress | None = None,
) -> None:
    """Write ``report`` of ``study`` into ``folder`` (which must exist), every file atomically."""
    figures_dir, data_dir = folder / "figures", folder / "data"
    figures_dir.mkdir(exist_ok=True)
    data_dir.mkdir(exist_ok=True)
    total = len(report.figures) + 2
    images = render_figures(report.figures, figures_dir, progress, total)
    if progress is not None:
        progress(total - 2, total, "tables and data")
    write_data(report, data_dir)
    if progress is not None:
        progress(total - 1, total, "report")
    write_text_atomic(
        folder / "config.toml",
        dumps_config(
            Configuration(
                system=study.system, operating_point=study.condition, identified=study.identified
            )
        ),
    )
    for name, scenario in study.scenarios.items():
        write_text_atomic(folder / f"scenario_{name}.toml", dumps_scenario(scenario))
    write_text_atomic(folder / "manifest.json", json.dumps(manifest(study, command), indent=1))
    write_text_atomic(folder / "report.md", to_markdown(title, report.blocks))
    write_text_atomic(folder / "report.html", to_html(title, report.blocks, images))
