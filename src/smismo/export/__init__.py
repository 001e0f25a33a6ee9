"""From the model to the machine: a realised controller described, generated, checked.

:mod:`~smismo.export.description` is the one description of a realised controller (JSON);
the generators read it: C (:mod:`~smismo.export.c_code`), IEC 61131-3 Structured Text
(:mod:`~smismo.export.structured_text`) and an FMI 2.0 co-simulation FMU
(:mod:`~smismo.export.fmu`). :mod:`~smismo.export.in_the_loop` runs the compiled C as a
controller of smismo's simulator.
"""

from __future__ import annotations

from smismo.export.description import (
    ControllerDescription,
    describe,
    load_description,
    loads_description,
)

__all__ = ["ControllerDescription", "describe", "load_description", "loads_description"]
