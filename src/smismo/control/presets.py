"""The thesis' controller tunings (its Tables 7.1-7.3) and the designs they make.

Each ``thesis_*`` function designs one of the thesis' controllers with its printed tuning;
the LQG-I noise weights, which the thesis does not print, are chosen here and documented
below. :mod:`smismo.control.catalogue` names them.
"""

from __future__ import annotations

from smismo.control._remembered import remembered
from smismo.control.model import DesignModel
from smismo.control.synthesis import (
    DEFAULT_SAMPLE_TIME,
    ControllerDesign,
    Domain,
    design_fsf,
    design_fsf_i,
    design_lqg_i,
    design_lqi,
    design_lqr,
)
from smismo.params import OperatingCondition

__all__ = [
    "FSF_I_POLES",
    "FSF_POLES",
    "LQG_MEASUREMENT_NOISE",
    "LQG_PROCESS_NOISE",
    "LQI_WEIGHTS",
    "LQR_WEIGHTS",
    "THESIS_NOISE_LEVEL",
    "thesis_fsf",
    "thesis_fsf_i",
    "thesis_lqg_i",
    "thesis_lqi",
    "thesis_lqr",
]

FSF_POLES = (-9.23, -15.32 + 52.4j, -15.32 - 52.4j)
"""FSF closed-loop poles [rad/s] (thesis 7.3.2)."""
FSF_I_POLES = (*FSF_POLES, -20.0 + 52.4j, -20.0 - 52.4j)
"""FSF-I closed-loop poles [rad/s] (thesis 7.4)."""
LQR_WEIGHTS = ((1e5, 1e-9, 1e-8), (1e-3, 1e-3))
"""LQR Q on [v, p_p, p_r] and R on [x_vp, x_vr] (thesis Table 7.1)."""
LQI_WEIGHTS = ((0.0, 0.0, 0.0, 3e5, 1e-9), (1.0, 1.0))
"""LQI Q on [v, p_p, p_r, x_i,v, x_i,p] and R (thesis Tables 7.2 and 7.3)."""
THESIS_NOISE_LEVEL = 0.1
"""The sensor noise of the thesis' nonlinear scenarios (its figure 7.30): white, with a
standard deviation of 10 % of each signal's value at the linearisation point [-]."""
_LINEARISATION = OperatingCondition()
"""The thesis' linearisation point (Table 6.11), which the noise level refers to."""
assert _LINEARISATION.rod_pressure is not None
LQG_MEASUREMENT_NOISE = (
    (THESIS_NOISE_LEVEL * _LINEARISATION.velocity) ** 2 * DEFAULT_SAMPLE_TIME,
    (THESIS_NOISE_LEVEL * _LINEARISATION.rod_pressure) ** 2 * DEFAULT_SAMPLE_TIME,
)
"""Measurement noise intensities of v and p_r: the 10 % sensor noise of the thesis
scenarios (3 mm/s and 2 bar per 1 ms sample) as continuous intensities, sigma^2 T."""
LQG_PROCESS_NOISE = (1e-3, 1e9, 1e9)
"""Process noise intensities on [dv/dt, dp_p/dt, dp_r/dt] ((m/s^2)^2 s, (Pa/s)^2 s): large
against the measurement noise, so the filter follows the measurements (thesis 7.8.1) while
its fastest pole stays near 320 rad/s, well inside a 1 kHz controller's reach. p_p, which
is not measured, is estimated with a time constant of about 0.25 s (the thesis' filter
took about 4 s to converge on it)."""


@remembered
def thesis_fsf(
    model: DesignModel, *, domain: Domain = "discrete", sample_time: float = DEFAULT_SAMPLE_TIME
) -> ControllerDesign:
    """The thesis' FSF: pole placement at :data:`FSF_POLES`."""
    return design_fsf(model, FSF_POLES, domain=domain, sample_time=sample_time)


@remembered
def thesis_fsf_i(
    model: DesignModel, *, domain: Domain = "discrete", sample_time: float = DEFAULT_SAMPLE_TIME
) -> ControllerDesign:
    """The thesis' FSF-I: pole placement with integrators at :data:`FSF_I_POLES`."""
    return design_fsf_i(model, FSF_I_POLES, domain=domain, sample_time=sample_time)


@remembered
def thesis_lqr(
    model: DesignModel, *, domain: Domain = "discrete", sample_time: float = DEFAULT_SAMPLE_TIME
) -> ControllerDesign:
    """The thesis' LQR with the weights :data:`LQR_WEIGHTS`."""
    return design_lqr(model, *LQR_WEIGHTS, domain=domain, sample_time=sample_time)


@remembered
def thesis_lqi(
    model: DesignModel, *, domain: Domain = "discrete", sample_time: float = DEFAULT_SAMPLE_TIME
) -> ControllerDesign:
    """The thesis' LQI with the weights :data:`LQI_WEIGHTS`."""
    return design_lqi(model, *LQI_WEIGHTS, domain=domain, sample_time=sample_time)


@remembered
def thesis_lqg_i(
    model: DesignModel, *, domain: Domain = "discrete", sample_time: float = DEFAULT_SAMPLE_TIME
) -> ControllerDesign:
    """The thesis' LQG-I: the LQI on a Kalman filter with the noise weights chosen here."""
    return design_lqg_i(
        model,
        *LQI_WEIGHTS,
        process_noise=LQG_PROCESS_NOISE,
        measurement_noise=LQG_MEASUREMENT_NOISE,
        domain=domain,
        sample_time=sample_time,
    )
