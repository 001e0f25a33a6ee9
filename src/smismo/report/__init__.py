"""Tables and figures, written atomically to a folder (matplotlib is imported only here)."""

from __future__ import annotations

from smismo.report.output import prepare_folder, save_figure, write_csv

__all__ = ["prepare_folder", "save_figure", "write_csv"]
