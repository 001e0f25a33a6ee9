"""A quiet progress display: a line on a terminal's stderr, nothing otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Show ``[####----] k/n label`` with the elapsed time on stderr, if it is a terminal.

    Parameters
    ----------
    quiet : bool
        Never show anything.
    stream : text stream, optional
        Where to write (stderr by default).
    """

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = not quiet and self.stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, done: float, total: int, label: str) -> None:
        """Report that ``done`` of ``total`` steps are finished and ``label`` is next."""
        if not self.enabled:
            return
        width = 24
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + "-" * (width - filled)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r[{bar}] {done:.0f}/{total} {label:<30.30} {elapsed:6.1f} s")
        self.stream.flush()

    def close(self) -> None:
        """End the display (clear the line)."""
        if self.enabled:
            self.stream.write("\r" + " " * 79 + "\r")
            self.stream.flush()
