"""Studies: controller comparisons, robustness and metering studies, the thesis study."""

from __future__ import annotations

from smismo.study.comparison import (
    ComparisonRun,
    RunSummary,
    compare_controllers,
    design_point,
    summarise,
)

__all__ = ["ComparisonRun", "RunSummary", "compare_controllers", "design_point", "summarise"]
