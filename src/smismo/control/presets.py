"""The thesis' controller tunings (SPEC 5, thesis Tables 7.1-7.3) as named presets.

``design(name, model)`` returns the design of the preset ``name``; the LQG-I noise weights,
which the thesis does not print, are chosen here and documented below. Beyond the thesis,
``"hinf"`` is the mixed-sensitivity H-infinity controller of :mod:`smismo.control.hinf`
with its default weights.
"""

from __future__ import annotations

from collections.abc import Callable

from smismo.control.hinf import design_hinf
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
from smismo.errors import ParameterError

__all__ = [
    "CONTROLLERS",
    "DESIGNS",
    "FSF_I_POLES",
    "FSF_POLES",
    "INTEGRAL_CONTROLLERS",
    "LQG_MEASUREMENT_NOISE",
    "LQG_PROCESS_NOISE",
    "LQI_WEIGHTS",
    "LQR_WEIGHTS",
    "design",
]

FSF_POLES = (-9.23, -15.32 + 52.4j, -15.32 - 52.4j)
"""FSF closed-loop poles [rad/s] (thesis 7.3.2)."""
FSF_I_POLES = (*FSF_POLES, -20.0 + 52.4j, -20.0 - 52.4j)
"""FSF-I closed-loop poles [rad/s] (thesis 7.4)."""
LQR_WEIGHTS = ((1e5, 1e-9, 1e-8), (1e-3, 1e-3))
"""LQR Q on [v, p_p, p_r] and R on [x_vp, x_vr] (thesis Table 7.1)."""
LQI_WEIGHTS = ((0.0, 0.0, 0.0, 3e5, 1e-9), (1.0, 1.0))
"""LQI Q on [v, p_p, p_r, x_i,v, x_i,p] and R (thesis Tables 7.2 and 7.3)."""
_NOISE_FRACTION = 0.1
_LINEARISATION_VELOCITY = 0.03
_LINEARISATION_ROD_PRESSURE = 20e5
LQG_MEASUREMENT_NOISE = (
    (_NOISE_FRACTION * _LINEARISATION_VELOCITY) ** 2 * DEFAULT_SAMPLE_TIME,
    (_NOISE_FRACTION * _LINEARISATION_ROD_PRESSURE) ** 2 * DEFAULT_SAMPLE_TIME,
)
"""Measurement noise intensities of v and p_r: the 10 % sensor noise of the thesis
scenarios (3 mm/s and 2 bar per 1 ms sample) as continuous intensities, sigma^2 T."""
LQG_PROCESS_NOISE = (1e-3, 1e9, 1e9)
"""Process noise intensities on [dv/dt, dp_p/dt, dp_r/dt] ((m/s^2)^2 s, (Pa/s)^2 s): large
against the measurement noise, so the filter follows the measurements (thesis 7.8.1) while
its fastest pole stays near 320 rad/s, well inside a 1 kHz controller's reach. p_p, which
is not measured, is estimated with a time constant of about 0.25 s (the thesis' filter
took about 4 s to converge on it)."""

_Builder = Callable[[DesignModel, Domain, float], ControllerDesign]
_BUILDERS: dict[str, _Builder] = {
    "fsf": lambda m, d, t: design_fsf(m, FSF_POLES, domain=d, sample_time=t),
    "fsf-i": lambda m, d, t: design_fsf_i(m, FSF_I_POLES, domain=d, sample_time=t),
    "lqr": lambda m, d, t: design_lqr(m, *LQR_WEIGHTS, domain=d, sample_time=t),
    "lqi": lambda m, d, t: design_lqi(m, *LQI_WEIGHTS, domain=d, sample_time=t),
    "lqg-i": lambda m, d, t: design_lqg_i(
        m,
        *LQI_WEIGHTS,
        process_noise=LQG_PROCESS_NOISE,
        measurement_noise=LQG_MEASUREMENT_NOISE,
        domain=d,
        sample_time=t,
    ),
}
CONTROLLERS = tuple(_BUILDERS)
"""Names of the thesis' controllers."""
_BUILDERS["hinf"] = lambda m, d, t: design_hinf(m, sample_time=t)
DESIGNS = tuple(_BUILDERS)
"""Every preset: the thesis' controllers and the H-infinity controller."""
INTEGRAL_CONTROLLERS = ("fsf-i", "lqi", "lqg-i")
"""The presets with integral action (and so with anti-windup)."""


def design(
    name: str,
    model: DesignModel,
    *,
    domain: Domain = "discrete",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Design the thesis controller ``name`` on ``model``.

    Parameters
    ----------
    name : str
        One of :data:`DESIGNS`.
    model : DesignModel
    domain : {"discrete", "continuous"}
        Discrete (for the sampled controller, the default) or continuous as in the thesis
        (H-infinity is always synthesised in continuous time and discretised).
    sample_time : float
        Controller sample time [s].
    """
    if name not in _BUILDERS:
        raise ParameterError(f"unknown controller {name!r}: allowed {', '.join(DESIGNS)}")
    return _BUILDERS[name](model, domain, sample_time)
