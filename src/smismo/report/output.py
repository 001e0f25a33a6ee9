"""Writing results: CSV tables and figures, every file atomically.

A file appears complete or not at all: each is written to a temporary file in its folder
and renamed into place, so an interrupted run never leaves a half-written figure or table.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo._atomic import prepare_folder, write_bytes_atomic, write_text_atomic
from smismo._csv import cell
from smismo.errors import SmismoError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "FIGURE_FORMATS",
    "moving_mean",
    "new_figure",
    "prepare_folder",
    "save_figure",
    "window",
    "write_csv",
]

FIGURE_FORMATS = ("png", "svg")
"""Every figure is written in these formats."""
_DPI = 150


def write_csv(
    path: str | os.PathLike[str], header: Sequence[str], columns: Sequence[ArrayLike]
) -> Path:
    """Write equally long columns as a CSV table; the header names carry the units.

    Parameters
    ----------
    path : path-like
    header : sequence of str
        Column names with units, e.g. ``"x_p [m]"``.
    columns : sequence of array_like, each shape (N,)
        Numbers or strings.

    Returns
    -------
    pathlib.Path
    """
    arrays = [np.asarray(column) for column in columns]
    if len(arrays) != len(header) or len({a.shape for a in arrays}) > 1:
        raise ValueError("write_csv needs one column of equal length per header name")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(zip(*(_cells(array) for array in arrays), strict=True))
    return write_text_atomic(path, buffer.getvalue())


def _cells(column: np.ndarray) -> list[str]:
    """A column's cells as :func:`~smismo._csv.cell` writes them, a float column at once."""
    if column.dtype.kind == "f":  # repr is cell's form of every float, NaN's included
        return list(map(repr, column.astype(np.float64).tolist()))
    return [cell(value) for value in column]


def window(seconds: float, sample_time: float, samples: int) -> int:
    """The samples a moving window of ``seconds`` [s] spans: at least one, at most all."""
    return max(1, min(samples, round(seconds / sample_time)))


def moving_mean(values: NDArray[np.float64], width: int) -> NDArray[np.float64]:
    """The centred moving mean of ``values`` over ``width`` samples (shorter at the ends).

    For signals that swing sample by sample with the noise the valves pass (a power).
    """
    kernel = np.ones(width)
    mean: NDArray[np.float64] = np.convolve(values, kernel, "same") / np.convolve(
        np.ones_like(values), kernel, "same"
    )
    return mean


def new_figure(
    rows: int = 1, columns: int = 1, *, width: float = 7.5, height: float = 5.0
) -> tuple[Figure, np.ndarray]:
    """A matplotlib figure (no global pyplot state) and its axes as a 2-D array."""
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is in the [plot] extra
        raise SmismoError("figures need matplotlib: pip install 'smismo[plot]'") from None
    figure = Figure(figsize=(width, height), layout="constrained")
    axes = np.asarray(figure.subplots(rows, columns, squeeze=False))
    return figure, axes


def save_figure(
    figure: Figure, folder: str | os.PathLike[str], stem: str, caption: str = ""
) -> list[Path]:
    """Save a figure as PNG and SVG atomically, with an optional caption under it.

    The figure's layout is computed once, for the first format; the others keep it (the
    figure's layout engine is turned off: it is saved as laid out from then on).

    Returns
    -------
    list of pathlib.Path
        The written files.
    """
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    if caption:
        engine = figure.get_layout_engine()
        if isinstance(engine, ConstrainedLayoutEngine):  # room for the caption
            engine.set(rect=(0.0, 0.06, 1.0, 0.94))
        figure.text(0.5, 0.01, caption, ha="center", va="bottom", fontsize=8, wrap=True)
    written = []
    for extension in FIGURE_FORMATS:
        buffer = io.BytesIO()
        figure.savefig(buffer, format=extension, dpi=_DPI)
        written.append(write_bytes_atomic(Path(folder) / f"{stem}.{extension}", buffer.getvalue()))
        figure.set_layout_engine("none")  # laid out by the first save
    return written
