"""Performance metrics of closed-loop runs: pure functions on arrays (thesis 7.1, 7.9).

- :mod:`~smismo.metrics.step`: step metrics, RMSE, saturation time;
- :mod:`~smismo.metrics.energy`: the energy balance from the plant's power flows;
- :mod:`~smismo.metrics.flows`: valve flows, line volumes, energy by metering mode,
  mode switching.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.0, 2.0, 2001)
>>> v = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0) / 0.1))
>>> m = step_metrics(t, v, np.where(t < 1.0, 0.0, 1.0), step_time=1.0)
>>> round(m.time_constant, 3), round(m.rise_time, 3), m.overshoot
(0.1, 0.22, 0.0)
"""

from __future__ import annotations

from smismo.metrics.energy import POWER_FLOWS, EnergyBalance, energy_balance, power_flows
from smismo.metrics.flows import (
    LINE_VOLUMES,
    Switching,
    energy_by_mode,
    line_volumes,
    switching,
    valve_flows,
)
from smismo.metrics.step import StepMetrics, rmse, saturation_time, step_metrics

__all__ = [
    "LINE_VOLUMES",
    "POWER_FLOWS",
    "EnergyBalance",
    "StepMetrics",
    "Switching",
    "energy_balance",
    "energy_by_mode",
    "line_volumes",
    "power_flows",
    "rmse",
    "saturation_time",
    "step_metrics",
    "switching",
    "valve_flows",
]
