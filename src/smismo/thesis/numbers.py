"""The thesis' printed numbers (its chapters 4-7, typos corrected), to compare results with.

Loaded from the package data file ``smismo/thesis/thesis.json``; the tests and the
report read the same file.

Examples
--------
>>> THESIS["table_4_1"]["p_p"]
36.75
"""

from __future__ import annotations

import json
from importlib.resources import files
from typing import Any, Final

__all__ = ["THESIS"]

THESIS: Final[dict[str, Any]] = json.loads(
    files("smismo.thesis").joinpath("thesis.json").read_text(encoding="utf-8")
)
"""The thesis' numbers: operating points, Table 4.1, poles, coupling, Tables 7.4-7.8."""
