"""How numbers and text are written into CSV cells, for every table smismo writes.

Two forms: :func:`cell`, the shortest text that reads back as the same float (tables of
results, study rows), and :func:`series_text`, time series with nine significant digits
(figures' data, where files would otherwise be several times larger).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["SERIES_FORMAT", "cell", "series_text"]

SERIES_FORMAT = "%.9g"
"""Time series' cells: nine significant digits."""


def cell(value: object) -> str:
    """Integers, booleans and text as they are; floats in their shortest exact form."""
    if isinstance(value, float | np.floating):
        number = float(value)
        return "nan" if math.isnan(number) else repr(number)
    return str(value)


def series_text(header: Sequence[str], columns: Sequence[NDArray[np.float64]]) -> str:
    """A CSV of equally long numeric columns under ``header``, cells as :data:`SERIES_FORMAT`."""
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    np.savetxt(buffer, np.column_stack(columns), fmt=SERIES_FORMAT, delimiter=",")
    return buffer.getvalue()
