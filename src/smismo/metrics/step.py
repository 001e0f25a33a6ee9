"""Step metrics, RMSE and saturation time of a closed-loop run (thesis 7.1, 7.9).

Step metrics look at one velocity step: from its time ``t_0`` (reference jumping from
``r_0`` to ``r_1``, step ``D = r_1 - r_0``) to the next change of the reference. The
response is normalised, ``y_n(t) = (v(t) - r_0) / D``, so 0 is where it started and 1 where
it should go; all times are measured from ``t_0``.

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

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smismo.errors import ParameterError
from smismo.plant import VALVE_LIMIT

__all__ = ["StepMetrics", "rmse", "saturation_time", "step_metrics"]

SETTLING_BAND = 0.02
"""Settling band: 2 % of the step."""
STEADY_FRACTION = 0.1
"""The steady-state error is the mean over the last 10 % of the step window."""


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """How the velocity answered one reference step.

    Attributes
    ----------
    step_time : float
        t_0 [s].
    step_size : float
        D = r_1 - r_0 [m/s].
    steady_state_error : float
        ``|mean of v over the last 10 % of the window - r_1| / |D|`` x 100 [%].
    overshoot : float
        ``max(0, max y_n - 1)`` x 100 [%]: beyond the new reference.
    undershoot : float
        ``max(0, -min y_n)`` x 100 [%]: first moving the wrong way.
    rise_time : float
        From y_n first reaching 0.1 to first reaching 0.9 [s]; NaN if never.
    settling_time : float
        From t_0 to the last time ``|y_n - 1| > 0.02`` [s]; NaN if it is still outside
        the band at the end of the window (tables show "not settled").
    time_constant : float
        From t_0 to y_n first reaching 1 - 1/e = 0.632 [s]; NaN if never.
    overshoot_stepinfo, undershoot_stepinfo : float
        Overshoot and undershoot [%] in the convention of MATLAB's ``stepinfo`` for
        response data: measured from an initial value of 0 (not from the value before the
        step) towards the last value of the window.
    """

    step_time: float
    step_size: float
    steady_state_error: float
    overshoot: float
    undershoot: float
    rise_time: float
    settling_time: float
    time_constant: float
    overshoot_stepinfo: float = math.nan
    undershoot_stepinfo: float = math.nan

    def as_dict(self) -> dict[str, float]:
        """The metrics by name."""
        return {
            "step_time": self.step_time,
            "step_size": self.step_size,
            "steady_state_error": self.steady_state_error,
            "overshoot": self.overshoot,
            "undershoot": self.undershoot,
            "rise_time": self.rise_time,
            "settling_time": self.settling_time,
            "time_constant": self.time_constant,
            "overshoot_stepinfo": self.overshoot_stepinfo,
            "undershoot_stepinfo": self.undershoot_stepinfo,
        }


def _first(mask: NDArray[np.bool_], times: NDArray[np.float64]) -> float:
    index = np.flatnonzero(mask)
    return float(times[index[0]]) if index.size else math.nan


def step_metrics(
    time: ArrayLike, response: ArrayLike, reference: ArrayLike, *, step_time: float
) -> StepMetrics:
    """Metrics of the response to the reference step at ``step_time``.

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], increasing.
    response : array_like, shape (N,)
        The controlled signal, e.g. the velocity [m/s].
    reference : array_like, shape (N,)
        Its reference.
    step_time : float
        When the reference steps [s]; the window runs to the next change of the reference.

    Returns
    -------
    StepMetrics

    Raises
    ------
    ParameterError
        If no step happens at ``step_time``.
    """
    t = np.asarray(time, dtype=float)
    y = np.asarray(response, dtype=float)
    r = np.asarray(reference, dtype=float)
    start = int(np.searchsorted(t, step_time - 1e-9))
    if start <= 0 or start >= t.size:
        raise ParameterError(f"step_time = {step_time:g} s is outside the run")
    before, after = r[start - 1], r[start]
    size = after - before
    if size == 0.0:
        raise ParameterError(f"the reference does not step at {step_time:g} s")
    changes = np.flatnonzero(r[start + 1 :] != after)
    end = start + 1 + int(changes[0]) if changes.size else t.size
    window_t = t[start:end] - t[start]
    normalised = (y[start:end] - before) / size
    tail = max(1, round(STEADY_FRACTION * normalised.size))
    outside = np.flatnonzero(np.abs(normalised - 1.0) > SETTLING_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == normalised.size - 1:
        settling = math.nan
    else:
        settling = float(window_t[outside[-1] + 1])
    rise_start = _first(normalised >= 0.1, window_t)
    rise_end = _first(normalised >= 0.9, window_t)
    over_stepinfo, under_stepinfo = _stepinfo_excursions(y[start:end])
    return StepMetrics(
        step_time=float(t[start]),
        step_size=float(size),
        steady_state_error=float(abs(np.mean(y[end - tail : end]) - after) / abs(size) * 100.0),
        overshoot=float(max(0.0, np.max(normalised) - 1.0) * 100.0),
        undershoot=float(max(0.0, -np.min(normalised)) * 100.0),
        rise_time=rise_end - rise_start,
        settling_time=settling,
        time_constant=_first(normalised >= 1.0 - math.exp(-1.0), window_t),
        overshoot_stepinfo=over_stepinfo,
        undershoot_stepinfo=under_stepinfo,
    )


def _stepinfo_excursions(window: NDArray[np.float64]) -> tuple[float, float]:
    """Over- and undershoot [%] as ``stepinfo(y, t)`` gives them for response data.

    From its default initial value 0 to the final value, the window's last sample: the
    excursion beyond the final value and the one below the initial value, each as a
    share of ``|final - initial|``; NaN for a final value of 0 (within 1e-6 of the
    window's largest magnitude).
    """
    final = float(window[-1])
    if abs(final) <= 1e-6 * float(np.max(np.abs(window))):
        return math.nan, math.nan  # a final value of 0 (to rounding): stepinfo has no share
    normalised = window / final
    return (
        float(max(0.0, np.max(normalised) - 1.0) * 100.0),
        float(max(0.0, -np.min(normalised)) * 100.0),
    )


def rmse(response: ArrayLike, reference: ArrayLike, where: ArrayLike | None = None) -> float:
    """Root-mean-square error ``sqrt(mean((y - r)^2))`` over a run (units of y).

    ``where`` (booleans, shape like ``response``) restricts it to some samples; NaN if it
    selects none.
    """
    error = np.asarray(response, dtype=float) - np.asarray(reference, dtype=float)
    if where is not None:
        error = error[np.asarray(where, dtype=bool)]
        if error.size == 0:
            return math.nan
    return float(np.sqrt(np.mean(error**2)))


def saturation_time(
    raw_command: ArrayLike, sample_time: float, limit: float = VALVE_LIMIT
) -> float:
    """Time [s] during which at least one valve command is at or beyond its limit.

    Parameters
    ----------
    raw_command : array_like, shape (N, 2)
        Commands before clipping [-].
    sample_time : float
        [s]; each sample counts for one sample time.
    limit : float
        The valve limit [-].
    """
    commands = np.atleast_2d(np.asarray(raw_command, dtype=float))
    return float(np.count_nonzero(np.any(np.abs(commands) >= limit, axis=1)) * sample_time)
