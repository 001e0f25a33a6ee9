"""System analysis on the linear model (thesis chapter 6): computation only, no plotting.

- :mod:`~smismo.analysis.stroke`: operating points, poles, damping and natural
  frequencies along the whole stroke; pole-zero maps.
- :mod:`~smismo.analysis.coupling`: frequency responses, the relative gain array, the
  RGA number, singular values and condition numbers, over position and frequency.
- :mod:`~smismo.analysis.structure`: controllability and observability, rank and
  conditioning.
- :mod:`~smismo.analysis.steps`: valve steps on the linear and the nonlinear plant.
"""

from __future__ import annotations

from smismo.analysis.coupling import (
    PAIRINGS,
    CouplingMap,
    coupling_along_stroke,
    default_frequencies,
    frequency_response,
    relative_gain_array,
    rga_number,
    singular_values,
)
from smismo.analysis.steps import StepComparison, step_comparison
from smismo.analysis.stroke import (
    PoleZeroMap,
    StrokeModes,
    default_positions,
    modes_along_stroke,
    operating_points_along_stroke,
    pole_zero_map,
)
from smismo.analysis.structure import StructuralProperties, structural_properties

__all__ = [
    "PAIRINGS",
    "CouplingMap",
    "PoleZeroMap",
    "StepComparison",
    "StrokeModes",
    "StructuralProperties",
    "coupling_along_stroke",
    "default_frequencies",
    "default_positions",
    "frequency_response",
    "modes_along_stroke",
    "operating_points_along_stroke",
    "pole_zero_map",
    "relative_gain_array",
    "rga_number",
    "singular_values",
    "step_comparison",
    "structural_properties",
]
