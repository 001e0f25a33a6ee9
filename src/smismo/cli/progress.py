"""A quiet progress display: a line on a terminal's stderr, nothing otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]

_WIDTH = 79
"""Characters of the display: every line is padded to it, so no longer one shows through."""


class Progress:
    """Show ``[####----] k/n`` with the time taken and left and a label on stderr, if a terminal.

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
        """Report that ``done`` of ``total`` steps are finished and ``label`` is next.

        ``done`` may be fractional (a step under way); with some done, the time left is
        estimated from the rate so far.
        """
        if not self.enabled:
            return
        width = 24
        share = min(max(done / max(total, 1), 0.0), 1.0)
        filled = int(width * share)
        bar = "#" * filled + "-" * (width - filled)
        elapsed = time.perf_counter() - self.start
        left = f", {elapsed * (1.0 - share) / share:.0f} s left" if 0.0 < share < 1.0 else ""
        line = f"[{bar}] {int(done)}/{total} {elapsed:6.1f} s{left}  {label}"  # label cut last
        self.stream.write("\r" + line[:_WIDTH].ljust(_WIDTH))
        self.stream.flush()

    def close(self) -> None:
        """End the display (clear the line)."""
        if self.enabled:
            self.stream.write("\r" + " " * _WIDTH + "\r")
            self.stream.flush()
